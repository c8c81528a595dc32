"""The head-to-head's report: report.md (how it was run, the leaderboard, the composition
table, the linearised loops, the policies), the Pareto figure and the learning curves; a figure
that cannot be drawn is named in the report, never costs it."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from planar_quad_eval.protocols.h2h.plan import CONDITIONS, H2HPlan

COLUMNS = {
    "tracking_cost": "tracking cost",
    "caps_smoothness": "Sm (CAPS)",
    "action_var": "action var",
    "trace_sigma_x": "tr Sigma_x",
}


def drawn(*makers: tuple[Any, tuple[Any, ...]]) -> tuple[list[str], list[str]]:
    """``(figures drawn, why the others were not)``: a figure that cannot be drawn (a learning
    curve with no episode, say) is named in the report and never costs the report itself."""
    names: list[str] = []
    problems: list[str] = []
    for make, args in makers:
        try:
            names += make(*args)
        except Exception as exc:  # matplotlib and numpy raise many types; the report goes on
            problems.append(f"{make.__name__} not drawn: {type(exc).__name__}: {exc}")
            print(f"h2h: warning: {problems[-1]}", file=sys.stderr)
    return names, problems


def training_table(plan: H2HPlan) -> list[dict[str, Any]]:
    """Each policy's training budget and wall time (its config.json, read by
    :func:`~policy_node.folders.read_config` before the first run)."""
    out = []
    for p in plan.policies():
        cfg = p.config()
        hp = cfg.get("hyperparameters", {})
        out.append(
            {
                "method": p.method,
                "train_seed": p.seed,
                "algorithm": hp.get("algorithm", "PPO"),
                "timesteps": cfg["timesteps"],
                "wall_s": cfg["wall_s"],
            }
        )
    return out


def _ci(v: dict[str, Any], fmt: str = "{:.4g}") -> str:
    return f"{fmt.format(v['mean'])} [{fmt.format(v['ci'][0])}, {fmt.format(v['ci'][1])}]"


def markdown(rep: dict[str, Any]) -> str:
    """report.md: how it was run, the leaderboard, the composition table, structure, training."""
    plan = rep["plan"]
    lines = [
        "# Head-to-head: the suppressor against training-time smoothing",
        "",
        f"{rep['graph_runs']} graph runs ({rep['vehicle_steps']:,} vehicle-steps) in "
        f"{rep['graph_wall_s']} s, "
        f"analysis {rep['analysis_wall_s']} s{' (quick)' if rep['quick'] else ''}. Methods "
        f"{', '.join(plan['methods'])}; training seeds {plan['train_seeds']}; plants "
        f"{', '.join(plan['scenarios'])}; noise {plan['noise_levels']}; {len(plan['seeds'])} seeds x "
        f"{plan['rollouts']} rollouts x {plan['horizon']} steps per run; suppressor in command mode.",
        "",
        f"Pooling: {rep['pooling']}.",
        "",
    ]
    for nl in plan["noise_levels"]:
        lines += [f"## Leaderboard, noise {nl:g}", ""]
        lines += ["| method | condition | " + " | ".join(COLUMNS.values()) + " | aborted |"]
        lines += ["|---|---|" + "---|" * (len(COLUMNS) + 1)]
        rows = sorted(
            (r for r in rep["leaderboard"] if r["noise_level"] == nl),
            key=lambda r: r["tracking_cost"]["mean"],
        )
        for r in rows:
            cells = " | ".join(_ci(r[k]) for k in COLUMNS)
            lines.append(f"| {r['method']} | {r['condition']} | {cells} | {r['aborted']} |")
        lines.append("")
    lines += [
        "## Composition: what each deployment filter removes on top of each training method",
        "",
        "Reduction against the same policy without a filter, paired rollout by rollout (common random "
        "numbers), in %: positive is lower. A negative tracking-cost reduction is the cost of the lag.",
        "",
        "| method | condition | noise | action var | tr Sigma_x | Sm | tracking cost |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rep["composition"]:
        cells = " | ".join(
            _ci(r[f"{k}_reduction_pct"], "{:.1f}")
            for k in ("action_var", "trace_sigma_x", "caps_smoothness", "tracking_cost")
        )
        lines.append(f"| {r['method']} | {r['condition']} | {r['noise_level']:g} | {cells} |")
    lines += ["", "## Linearised loops (command mode, at each plant's operating point)", ""]
    lines += ["| method | condition | plant | rho (mean over seeds) | G_peak (stable ones) | unstable |"]
    lines += ["|---|---|---|---|---|---|"]
    groups: dict[tuple, list] = {}
    for s in rep["structure"]:
        groups.setdefault((s["method"], s["condition"], s["scenario"]), []).append(s)
    for (m, c, sc), ss in groups.items():
        rho = sum(s["rho"] for s in ss) / len(ss)
        gp = [s["g_peak"] for s in ss if s["stable"]]
        g = f"{sum(gp) / len(gp):.3f}" if gp else "-"
        lines.append(
            f"| {m} | {c} | {sc} | {rho:.4f} | {g} | {sum(not s['stable'] for s in ss)} of {len(ss)} |"
        )
    lines += [
        "",
        "## Policies",
        "",
        "| policy | algorithm | env steps | training wall [s] | spatial smoothness |",
    ]
    lines += ["|---|---|---|---|---|"]
    spatial = {(s["method"], s["train_seed"]): s["value"] for s in rep["spatial_smoothness"]}
    for t in rep["training"]:
        sp = spatial.get((t["method"], t["train_seed"]))
        lines.append(
            f"| {t['method']}_s{t['train_seed']} | {t['algorithm']} | {t['timesteps']} | {t['wall_s']} | "
            f"{'-' if sp is None else f'{sp:.4f}'} |"
        )
    lines += ["", "Figures: " + (", ".join(rep.get("figures", [])) or "none"), ""]
    lines += [f"- {p}" for p in rep.get("figure_problems", [])]
    return "\n".join(lines)


def pareto_figure(rep: dict[str, Any], out: Path) -> list[str]:
    """Tracking cost against Sm and against tr Sigma_x (log axes), every method (colour) and
    condition (marker), one row per noise level, each point with its CI bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plan = rep["plan"]
    levels = plan["noise_levels"]
    fig, axes = plt.subplots(len(levels), 2, figsize=(11, 3.6 * len(levels)), squeeze=False)
    colours = {m: f"C{i}" for i, m in enumerate(plan["methods"])}
    markers = dict(zip(CONDITIONS, "osD^v*", strict=False))
    for row, nl in zip(axes, levels, strict=True):
        pts = [r for r in rep["leaderboard"] if r["noise_level"] == nl]
        for ax, key in zip(row, ("caps_smoothness", "trace_sigma_x"), strict=True):
            for r in pts:
                x, y = r[key], r["tracking_cost"]
                ax.errorbar(
                    x["mean"],
                    y["mean"],
                    xerr=[[x["mean"] - x["ci"][0]], [x["ci"][1] - x["mean"]]],
                    yerr=[[y["mean"] - y["ci"][0]], [y["ci"][1] - y["mean"]]],
                    fmt=markers.get(r["condition"], "o"),
                    color=colours[r["method"]],
                    ms=5,
                    lw=0.8,
                )
            ax.set_xscale("log")
            ax.set_yscale("log")  # a destabilised loop costs 100x: log axes keep the front readable
            ax.set_xlabel(COLUMNS[key])
            ax.set_ylabel("tracking cost")
            ax.set_title(f"noise {nl:g}")
    handles = [plt.Line2D([], [], color=c, marker="o", ls="", label=m) for m, c in colours.items()]
    handles += [
        plt.Line2D([], [], color="k", marker=markers[c], ls="", label=c)
        for c in plan["conditions"]
        if c in markers
    ]
    fig.legend(handles=handles, loc="upper center", ncol=7, fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(out / "h2h_pareto.png", dpi=110)
    plt.close(fig)
    return ["h2h_pareto.png"]


def learning_curves_figure(plan: H2HPlan, out: Path) -> list[str]:
    """Every policy's learning curve (its learning_curve.csv), one panel per method, the
    episode return against environment steps (a moving mean over 20 episodes)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    cols = min(4, len(plan.methods))
    rows = -(-len(plan.methods) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 2.8 * rows), squeeze=False, sharey=True)
    for ax, m in zip(axes.flat, plan.methods, strict=False):
        for ts in plan.train_seeds:
            csv = plan.policy(m, ts).folder / "learning_curve.csv"
            if not csv.is_file() or len(csv.read_text().splitlines()) < 2:
                continue  # no curve, or a training too short to end an episode: its header only
            data = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
            k = max(1, min(20, len(data)))
            ax.plot(
                data[k - 1 :, 0], np.convolve(data[:, 1], np.ones(k) / k, mode="valid"), label=f"seed {ts}"
            )
        ax.set_title(m, fontsize=9)
        ax.set_xlabel("environment steps")
    for ax in axes.flat[len(plan.methods) :]:
        ax.axis("off")
    axes[0, 0].set_ylabel("return (max 200)")
    if axes[0, 0].get_legend_handles_labels()[0]:
        axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "h2h_learning_curves.png", dpi=100)
    plt.close(fig)
    return ["h2h_learning_curves.png"]


def suite_markdown(report: dict[str, Any]) -> list[str]:
    """run_suite's head-to-head part: a pointer to the protocol's own report."""
    if "h2h" not in report:
        return []
    h = report["h2h"]
    return [
        "## Head-to-head against training-time smoothing",
        "",
        f"{h['graph_runs']} graph runs in {h['graph_wall_s']} s; the leaderboard, the composition table, "
        "the linearised loops and the policies: `h2h/report.md` and `h2h/report.json`.",
        "",
    ]
