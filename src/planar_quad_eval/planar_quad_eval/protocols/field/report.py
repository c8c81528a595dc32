"""``field_eval``'s report: report.md (our rows beside ASAP's Table 2; per noise, every method
under every deployment condition with CIs over training seeds and the changes paired by seed; the
per-seed values; the questions answered) and field_pareto.png. No rclpy."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any


def _ci(stat: dict[str, Any] | None, fmt: str = "{:.3f}") -> str:
    if not stat or not math.isfinite(stat.get("mean", math.nan)):
        return "-"
    if stat.get("n", 2) < 2:
        return f"{fmt.format(stat['mean'])} (1 seed)"
    lo, hi = stat["ci"]
    return f"{fmt.format(stat['mean'])} [{fmt.format(lo)}, {fmt.format(hi)}]"


def _pct(stat: dict[str, Any] | None) -> str:
    if not stat or not math.isfinite(stat.get("mean", math.nan)):
        return "-"
    if stat.get("n", 2) < 2:
        return f"{stat['mean']:+.1f} % (1 seed)"
    return f"{stat['mean']:+.1f} % [{stat['ci'][0]:+.1f}, {stat['ci'][1]:+.1f}]"


def _repro_cell(e: dict[str, Any] | None, fmt: str) -> list[str]:
    if not e:
        return ["-", "-", "-"]
    ours = f"{fmt.format(e['mean'])} ({fmt.format(e['std'])})"
    if "published" not in e:
        return [ours, "NF", "-"]
    p = e["published"]
    within = "yes" if e["within_published_spread"] else "no"
    return [
        ours,
        f"{fmt.format(p[0])} ({fmt.format(p[1])})",
        f"{e['difference_in_published_std']:+.2f} ({within})",
    ]


def _answer_lines(noise: str, a: dict[str, Any]) -> list[str]:
    def combo(x: dict[str, Any] | None) -> str:
        if x is None:
            return "none qualifies"
        ret = _ci(x["return"], "{:.1f}")
        return f"{x['method']} + {x['condition']}: Sm {_ci(x['smoothness'])}, return {ret}"

    lines = [
        f"### noise: {noise}",
        "",
        f"- Base (ppo, undeployed) return {a['base_return']:.1f}; the 5 % floor {a['return_floor']:.1f}.",
        f"- Smoothest training-time method undeployed: {combo(a['best_training_method'])}.",
        f"- Smoothest condition on the base policy within the floor: {combo(a['suppressor_on_base'])}.",
        f"- Smoothest deployed combination within the floor: {combo(a['best_deployed'])}.",
    ]
    if "best_published" in a:
        bp = a["best_published"]
        lines.append(
            f"- Best published Sm {bp['smoothness']} ({bp['source']}): "
            f"reached: {'yes' if bp['reached'] else 'no'}."
        )
    for method, c in a["composition"].items():
        lines.append(
            f"- On top of {method}: {c['condition']} (within its own 5 % floor) changes Sm by "
            f"{_pct(c['vs_none_smoothness_pct'])} (paired by seed)."
        )
    return lines


def markdown(rep: dict[str, Any]) -> str:
    plan = rep["plan"]
    methods = list(dict.fromkeys(p["method"] for p in plan["policies"]))
    seeds = {m: sorted(p["seed"] for p in plan["policies"] if p["method"] == m) for m in methods}
    lines = [
        f"# field_eval: {plan['env_id']}",
        "",
        "Policies: " + "; ".join(f"{m} (seeds {', '.join(map(str, s))})" for m, s in seeds.items()) + ".",
        f"Each evaluated on {plan['episodes']} fixed episodes (evaluation seeds {plan['eval_seeds']}, the "
        f"same for every method and condition), horizon {plan['horizon'] or 'of the env'}; "
        f"{rep['graph_runs']} graph runs in {rep['graph_wall_s']} s; every run equal to the in-process "
        f"reference: {rep['all_equal_to_reference']}.",
        "",
        "Metrics on the command the plant applies (clipped to the action space); Sm is ASAP's score. "
        "Means over training seeds with 95 % Student-t CIs (a method of one seed so far: its value, "
        "marked 1 seed); changes paired by training seed.",
        "",
        "## Reproduction: ours beside ASAP's Table 2 (PPO), undeployed, no noise",
        "",
        "Mean (std over every episode of every seed, as ASAP's tables give it); the difference in "
        "published standard deviations (within the published spread: |difference| <= 1).",
        "",
        "| method | return (ours) | return (ASAP) | diff / std | Sm (ours) | Sm (ASAP) | diff / std |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in rep["reproduction"]:
        cells = _repro_cell(row.get("return"), "{:.1f}") + _repro_cell(row.get("smoothness"), "{:.3f}")
        lines.append("| " + " | ".join([row["method"], *cells]) + " |")
    for noise, conds in rep["cells"].items():
        lines += ["", f"## noise: {noise}", ""]
        head = ["method", "condition", "return", "Sm", "mean abs du", "clipped", "Sm vs undeployed",
                "return vs undeployed", "Sm vs ppo"]  # fmt: skip
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for method in methods:
            for cond, per_method in conds.items():
                e = per_method.get(method)
                if e is None:
                    continue
                row = [method, cond, _ci(e.get("return"), "{:.1f}"), _ci(e.get("smoothness")),
                       _ci(e.get("mean_abs_du"), "{:.4f}"), _ci(e.get("clipped_fraction")),
                       _pct(e.get("vs_none_smoothness_pct")), _pct(e.get("vs_none_return_pct")),
                       _pct(e.get("vs_base_smoothness_pct"))]  # fmt: skip
                lines.append("| " + " | ".join(row) + " |")
    lines += ["", "## Per training seed (undeployed, no noise): return / Sm", ""]
    base = rep["cells"].get("none", {}).get("none", {})
    for method in methods:
        e = base.get(method)
        if e:
            per = [f"s{s}: {e['return']['per_seed'][s]:.1f} / {e['smoothness']['per_seed'][s]:.3f}"
                   for s in sorted(e["return"]["per_seed"])]  # fmt: skip
            lines.append(f"- {method}: " + "; ".join(per))
    lines += ["", "## Answers", ""]
    for noise, a in rep["answers"].items():
        lines += [*_answer_lines(noise, a), ""]
    if rep.get("figures"):
        lines += [*(f"![{f}]({f})" for f in rep["figures"])]
    return "\n".join(lines) + "\n"


def pareto_figure(rep: dict[str, Any], out: Path) -> list[str]:
    """field_pareto.png: return against Sm, one line per method through its conditions, one panel
    per noise setting; error bars are the CIs over training seeds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells = rep["cells"]
    fig, axes = plt.subplots(1, len(cells), figsize=(5 * len(cells), 4.2), squeeze=False)
    for ax, (noise, conds) in zip(axes[0], cells.items(), strict=True):
        methods = list(dict.fromkeys(m for per in conds.values() for m in per))
        for method in methods:
            pts = [(c, per[method]) for c, per in conds.items() if method in per]
            xs = [e["smoothness"]["mean"] for _, e in pts]
            ys = [e["return"]["mean"] for _, e in pts]
            line = ax.plot(xs, ys, "-", alpha=0.4)[0]
            for (cond, e), x, y in zip(pts, xs, ys, strict=True):
                sm, ret = e["smoothness"], e["return"]
                ax.errorbar(
                    x,
                    y,
                    xerr=[[x - sm["ci"][0]], [sm["ci"][1] - x]],
                    yerr=[[y - ret["ci"][0]], [ret["ci"][1] - y]],
                    fmt="o" if cond == "none" else ".",
                    color=line.get_color(),
                    capsize=2,
                    label=method if cond == "none" else None,
                )
        ax.set_title(f"{rep['plan']['env_id']}, noise: {noise}")
        ax.set_xlabel("Sm (ASAP), lower is smoother")
        ax.set_ylabel("episode return")
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    name = "field_pareto.png"
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    return [name]
