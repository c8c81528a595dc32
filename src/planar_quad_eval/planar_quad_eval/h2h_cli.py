"""``h2h``: the suppressor against training-time smoothing through the graph, into a report.

    ros2 run planar_quad_eval h2h --out DIR [--quick] [--jobs 2] [--backend local|ray]
                                  [--methods ...] [--conditions ...] [--policy-root DIR]

Writes DIR/report.json, DIR/report.md and DIR/h2h_pareto.png; bags under DIR/bags. Exit 1
when a graph run failed or differs from the in-process reference, 2 on bad arguments or a
missing trained policy (named, with the command that trains it).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from analyzer_node.jsonio import write_json
from planar_quad_common.outputs import output_folder_refusal
from planar_quad_eval import ci3
from planar_quad_eval.h2h import (
    CONDITIONS,
    QUICK,
    H2HPlan,
    conditions,
    h2h_run_name,
    policy_folder,
)
from policy_node.folders import read_config

COLUMNS = {
    "tracking_cost": "tracking cost",
    "caps_smoothness": "Sm (CAPS)",
    "action_var": "action var",
    "trace_sigma_x": "tr Sigma_x",
}


def run_h2h(plan: H2HPlan, out: Path, quick: bool, backend: Any = None) -> tuple[dict[str, Any], int]:
    """Run (on ``backend``, default local graph workers), summarise and write the head-to-head
    into ``out``; (the report, exit status)."""
    from planar_quad_eval.h2h_summary import summarise

    out.mkdir(parents=True, exist_ok=True)
    rows, wall = ci3.execute_with_bar(
        plan, out / "bags", "h2h graph runs", name_of=h2h_run_name, backend=backend
    )
    print(f"h2h: {len(rows)} graph runs in {wall:.1f} s; analysing the bags ...")
    t1 = time.monotonic()
    rep = summarise(plan, rows, n_boot=200 if quick else 1000)
    rep.update(
        {
            "plan": asdict(plan),
            "conditions": conditions(),
            "training": training_table(plan),
            "runs": rows,
            "graph_runs": len(rows),
            "graph_wall_s": round(wall, 1),
            "analysis_wall_s": round(time.monotonic() - t1, 1),
            "vehicle_steps": len(rows) * len(plan.seeds) * plan.rollouts * plan.horizon,
            "quick": quick,
        }
    )
    rep["figures"], rep["figure_problems"] = drawn(
        (pareto_figure, (rep, out)), (learning_curves_figure, (plan, out))
    )
    write_json(out / "report.json", rep)
    (out / "report.md").write_text(markdown(rep))
    failed = ci3.failed_or_differing(rows)
    if failed:
        print(f"h2h: FAILED or differing from the reference: {failed}", file=sys.stderr)
    return rep, 1 if failed else 0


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
    root = Path(plan.policy_root) if plan.policy_root else None
    out = []
    for m in plan.methods:
        for ts in plan.train_seeds:
            cfg = read_config(policy_folder(m, ts, root))
            hp = cfg.get("hyperparameters", {})
            out.append(
                {
                    "method": m,
                    "train_seed": ts,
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

    root = Path(plan.policy_root) if plan.policy_root else None
    cols = min(4, len(plan.methods))
    rows = -(-len(plan.methods) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 2.8 * rows), squeeze=False, sharey=True)
    for ax, m in zip(axes.flat, plan.methods, strict=False):
        for ts in plan.train_seeds:
            csv = policy_folder(m, ts, root) / "learning_curve.csv"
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


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="h2h", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument(
        "--quick", action="store_true", help="2 methods, 1 training seed, 3 conditions, NH, noise 0.2: 6 runs"
    )
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--backend", choices=["local", "ray"], default="local")
    ap.add_argument("--address", default=None, help="--backend ray: the cluster to join")
    ap.add_argument("--methods", nargs="+", default=None, help="training methods (default all)")
    ap.add_argument("--conditions", nargs="+", choices=list(CONDITIONS), default=None)
    ap.add_argument("--policy-root", default=None, help="folder of <method>_s<seed>/ (default: the shipped)")
    return ap


def plan_of(args: argparse.Namespace) -> H2HPlan:
    """The plan of the command line (ValueError naming a bad method or condition)."""
    kw: dict[str, Any] = dict(QUICK) if args.quick else {}
    if args.methods:
        kw["methods"] = list(args.methods)
    if args.conditions:
        kw["conditions"] = list(args.conditions)
    return H2HPlan(**kw, jobs=args.jobs, policy_root=args.policy_root)


def main(argv: list[str] | None = None) -> int:
    from planar_quad_eval.backends import make_backend

    ap = _parser()
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error(f"--jobs must be >= 1, got {args.jobs}")
    if args.address is not None and args.backend != "ray":
        ap.error(f"--address {args.address!r} is for --backend ray")
    try:
        plan = plan_of(args)
    except ValueError as exc:
        ap.error(str(exc))
    missing = plan.missing_policies()
    if missing:
        print(
            f"h2h: error: trained policies missing: {', '.join(missing)}; train them with "
            "`ros2 run policy_node train_methods`",
            file=sys.stderr,
        )
        return 2
    problems = plan.policy_problems()  # every policy loaded before the first run
    refused = output_folder_refusal(args.out)
    if problems or refused:
        print("h2h: error: " + "\nh2h: error: ".join(problems + [refused] * bool(refused)), file=sys.stderr)
        return 2
    try:
        backend = make_backend(args.backend, args.jobs, args.out / "workers", args.address)
        try:
            rep, status = run_h2h(plan, args.out, args.quick, backend)
        finally:
            backend.close()  # every graph worker stopped, also on Ctrl-C
    except KeyboardInterrupt:
        print(f"h2h: interrupted; no report written (runs done so far: {args.out})", file=sys.stderr)
        return 130
    except ConnectionError as exc:
        print(f"h2h: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {args.out / 'report.md'}: {rep['graph_runs']} graph runs in {rep['graph_wall_s']} s")
    return status


if __name__ == "__main__":
    sys.exit(main())
