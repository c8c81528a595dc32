"""``analyze``: offline analysis of bags into report.json, report.md and PNG figures.

    ros2 run analyzer_node analyze BAG [BAG ...] --out DIR [--bootstrap 2000] [--seed 0]
    ros2 run analyzer_node analyze BAG ... --out DIR --state /odom:pose.pose.position.x --command /cmd_vel

Writes report.json (schema ``planar_quad.analysis/1``, documented in docs/analysis.md),
report.md and the figures. Metric definitions are in analyzer_node.metrics (paper Sec. II-A).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from analyzer_node.foreign import cli as foreign_cli
from analyzer_node.graph_bags.analysis import analyze
from analyzer_node.graph_bags.episodes import READ_TOPICS
from analyzer_node.graph_bags.results import BagRecord, Group, MetricStats, Reduction
from analyzer_node.reporting.jsonio import write_json
from analyzer_node.reporting.markdown import table_section
from planar_quad_common.outputs import output_folder_refusal

SCHEMA = "planar_quad.analysis/1"


@dataclass
class Report:
    """What ``analyze`` writes to report.json (the schema in the module docstring)."""

    bags: list[BagRecord]
    groups: list[Group]
    reductions: list[Reduction]
    structure: dict[str, dict[str, Any]] = field(default_factory=dict)
    figures: list[str] = field(default_factory=list)
    schema: str = SCHEMA


def _policy(kind: str, scenario):
    from policy_node.policies import load_policy

    return load_policy(kind, scenario)


def add_structure(report: Report) -> None:
    """Linearised structure per (policy, scenario) seen, and each group's Lyapunov prediction."""
    from analyzer_node.loop.structure import (
        eigvec_condition,
        kreiss_constant,
        peak_gain,
        predicted_state_covariance,
    )
    from policy_node.linearise import closed_loop, command_mode_closed_loop
    from quad_sim.scenarios import get_scenario

    loops: dict[str, Any] = {}
    for g in report.groups:
        key = f"{g.policy}/{g.scenario}"
        if key not in loops:
            try:
                s = get_scenario(g.scenario)
                loops[key] = closed_loop(s, _policy(g.policy, s))
            except (ValueError, TypeError) as exc:
                report.structure[key] = {"error": str(exc)}
                loops[key] = None
                continue
            loop = loops[key]
            pk, kr = peak_gain(loop.a_cl), kreiss_constant(loop.a_cl)
            report.structure[key] = {
                "a_cl": loop.a_cl.tolist(),
                "rho": loop.rho,
                "g_peak": pk.value,
                "k_peak": pk.k_peak,
                "certified_at": pk.certified_at,
                "kappa_v": eigvec_condition(loop.a_cl),
                "kreiss": kr.constant,
                "kreiss_upper": kr.upper,
            }
        loop = loops[key]
        if loop is None or g.noise_kind in ("none", "") or g.noise_level == 0:
            g.lyapunov = {
                "trace_sigma_x": 0.0 if loop is not None else None,
                "note": "no source noise: the stationary covariance is 0",
            }
            continue
        mode = g.suppressor_mode or "injection"
        aug = command_mode_closed_loop(loop, g.beta) if mode == "command" else None
        sig = predicted_state_covariance(loop.a_cl, loop.b, g.noise_level, g.beta, mode, aug)
        g.lyapunov = {
            "trace_sigma_x": float(np.trace(sig)),
            "note": "stationary dlyap prediction for white source noise (ou noise is treated as white)",
        }


def _ci(s: MetricStats) -> str:
    return f"{s.mean:.4g} [{s.ci95[0]:.4g}, {s.ci95[1]:.4g}]"


def _group_row(g: Group) -> str:
    lyap = (g.lyapunov or {}).get("trace_sigma_x")
    m = g.metrics
    return (
        f"| {g.scenario} | {g.policy} | {g.noise_kind} {g.noise_level} | {g.beta} | "
        f"{g.suppressor_mode or '-'} | {g.condition} | {g.seed} | {g.n_episodes} | "
        f"{_ci(m['trace_sigma_x'])} | "
        f"{lyap if lyap is None else f'{lyap:.4g}'} | {_ci(m['peak_state_norm'])} | {_ci(m['action_var'])} | "
        f"{_ci(m['perturbation_var'])} |"
    )


def _reduction_cell(r: Reduction, m: str) -> str:
    s = r.metrics.get(m)
    if s is None:
        return "-"
    ci = s.per_episode_ci95
    return f"{s.pooled_pct:.2f} ({s.per_episode_pct:.2f} [{ci[0]:.2f}, {ci[1]:.2f}])"


def _reduction_row(r: Reduction) -> str:
    cells = " | ".join(_reduction_cell(r, m) for m in ("action_var", "trace_sigma_x", "peak_state_norm"))
    return (
        f"| {r.scenario} | {r.noise_kind} {r.noise_level} | {r.seed} | {r.beta} | {r.suppressor_mode} | "
        f"{r.paired_episodes} | {cells} |"
    )


def _structure_row(key: str, s: dict[str, Any]) -> str:
    if "error" in s:
        return f"| {key} | error: {s['error']} ||||"
    return (
        f"| {key} | {s['rho']:.4f} | {s['g_peak']:.3f} ({s['k_peak']}) | {s['kappa_v']:.1f} | "
        f"{s['kreiss']:.3f} ({s['kreiss_upper']:.1f}) |"
    )


def _koopman_row(g: Group) -> str:
    k = g.koopman
    return (
        f"| {g.scenario} | {g.condition} | {g.noise_level} | {k['rho']:.4f} | "
        f"{k.get('g_peak', float('nan')):.3f} | {k.get('lyapunov_trace', float('nan')):.4g} | "
        f"{k['projected']['rho']:.4f} | {k['projected']['lyapunov_trace']:.4g} | "
        f"{g.metrics['trace_sigma_x'].mean:.4g} |"
    )


def _tables_md(report: Report) -> list[str]:
    """The report's four tables: conditions, reductions (when any), structure, surrogate."""
    lines = table_section(
        "## Conditions (mean over episodes, 95% bootstrap CI)",
        "scenario | policy | noise | beta | mode | condition | seed | n | tr Sigma_x | Lyapunov tr | J_peak "
        "| action var | perturbation var",
    ) + [_group_row(g) for g in report.groups]
    if report.reductions:
        lines += table_section(
            "## Reductions, filtered vs white (pooled over paired episodes; per-episode mean [95% CI])",
            "scenario | noise | seed | beta | mode | pairs | action var % | tr Sigma_x % | J_peak %",
        ) + [_reduction_row(r) for r in report.reductions]
    lines += table_section(
        "## Linearised structure at the operating point",
        "policy/scenario | rho(A_cl) | G_peak (k) | kappa(V) | Kreiss K (e n K)",
    ) + [_structure_row(key, s) for key, s in report.structure.items()]
    return (
        lines
        + table_section(
            "## Koopman/ALE surrogate (analysis only; beside, never instead of, the measurements)",
            "scenario | condition | noise | rho(K) | G_peak(K) | ALE tr Sigma | projected rho "
            "| projected ALE tr "
            "| measured tr Sigma_x",
        )
        + [_koopman_row(g) for g in report.groups if "error" not in g.koopman]
    )


def write_markdown(report: Report, path: Path) -> None:
    """report.md: damaged bags, conditions, reductions, structure and the surrogate, as tables."""
    lines = [f"# Analysis ({len(report.bags)} bags)", ""]
    for b in report.bags:
        if b.error or b.recovered:
            lines.append(
                f"- **{b.bag}**: {'recovered from the raw stream; ' if b.recovered else ''}{b.error}"
            )
    lines += _tables_md(report)
    path.write_text("\n".join(lines) + "\n")


def write_figures(report: Report, out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    groups = report.groups
    if groups:
        fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
        labels = [f"{g.scenario[:6]} {g.condition[:1]} {g.noise_level}" for g in groups]
        for ax, m in zip(axes, ("trace_sigma_x", "peak_state_norm", "action_var"), strict=True):
            mean = np.array([g.metrics[m].mean for g in groups])
            lo = np.array([g.metrics[m].ci95[0] for g in groups])
            hi = np.array([g.metrics[m].ci95[1] for g in groups])
            ax.bar(
                range(len(groups)),
                mean,
                yerr=[mean - lo, hi - mean],
                capsize=2,
                color=["tab:red" if g.condition == "white" else "tab:blue" for g in groups],
            )
            ax.set_xticks(range(len(groups)), labels, rotation=70, fontsize=6)
            ax.set_title(m)
        fig.tight_layout()
        fig.savefig(out / "metrics.png", dpi=110)
        plt.close(fig)
        files.append("metrics.png")
    if report.reductions:
        fig, ax = plt.subplots(figsize=(6, 3.8))
        for m, c in (("action_var", "tab:orange"), ("trace_sigma_x", "tab:green")):
            xs = [r.noise_level for r in report.reductions if m in r.metrics]
            ys = [r.metrics[m].pooled_pct for r in report.reductions if m in r.metrics]
            ax.plot(xs, ys, "o", color=c, label=m, alpha=0.7)
        ax.set_xlabel("noise level (std)")
        ax.set_ylabel("reduction %")
        ax.legend()
        fig.tight_layout()
        fig.savefig(out / "reductions.png", dpi=110)
        plt.close(fig)
        files.append("reductions.png")
    return files


def build_report(bags: list[str], n_boot: int = 2000, seed: int = 0, jobs: int | None = None) -> Report:
    data = analyze(bags, n_boot, seed, jobs)
    report = Report(data.bags, data.groups, data.reductions)
    add_structure(report)
    return report


def _at_least_one(what: str) -> Callable[[str], int]:
    """An argparse type: an integer >= 1, refused naming ``what`` it counts."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = 0
        if value < 1:
            raise argparse.ArgumentTypeError(f"{text!r}: expected a {what} >= 1")
        return value

    return parse


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="analyze", description=__doc__.splitlines()[0])
    ap.add_argument(
        "bags", nargs="+", help="rosbag2 directories (any robot's: with --state, also MCAP files)"
    )
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument(
        "--bootstrap",
        type=_at_least_one("number of bootstrap resamples"),
        default=2000,
        help="bootstrap resamples for the CIs (>= 1)",
    )
    ap.add_argument("--seed", type=int, default=0, help="bootstrap seed")
    ap.add_argument(
        "--jobs",
        type=_at_least_one("number of processes"),
        default=None,
        help="worker processes reading the bags (default: every core this process may use; "
        "the report is the same for any number)",
    )
    ap.add_argument("--no-figures", action="store_true")
    foreign_cli.add_arguments(ap)
    args = ap.parse_args(argv)
    if args.command and not args.state:
        ap.error("--command needs --state (the state topic and its fields)")
    refused = output_folder_refusal(args.out, must_be_empty=False)  # before the analysis, not after
    if refused:
        ap.error(refused)
    try:
        if args.state:
            return foreign_cli.run(args)
        report = build_report(args.bags, args.bootstrap, args.seed, args.jobs)
    except KeyboardInterrupt:
        print("analyze: interrupted; no report written", file=sys.stderr)
        return 130
    args.out.mkdir(parents=True, exist_ok=True)
    report.figures = [] if args.no_figures else write_figures(report, args.out)
    write_json(args.out / "report.json", report)
    write_markdown(report, args.out / "report.md")
    failed = [b for b in report.bags if b.error and not b.episodes]
    for b in report.bags:
        if b.error:
            print(f"analyze: {'error' if b in failed else 'warning'}: {b.bag}: {b.error}", file=sys.stderr)
    if not any(b.episodes for b in report.bags):
        print(
            f"analyze: error: no complete episode in {len(report.bags)} bag(s): the analysis reads the "
            f"graph's state and command topics ({', '.join(READ_TOPICS)}) with its EpisodeInfo; a replay or "
            "another stack's bag lacks them",
            file=sys.stderr,
        )
        return 1
    print(
        f"analyze: {sum(g.n_episodes for g in report.groups)} episodes in {len(report.groups)} conditions "
        f"from {len(report.bags)} bags -> {args.out / 'report.json'}"
    )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
