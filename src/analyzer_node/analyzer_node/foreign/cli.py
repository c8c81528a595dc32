"""``analyze --state TOPIC[:FIELDS] --command TOPIC[:FIELDS]``: any robot's bags into report.json
(schema ``planar_quad.generic/1``) and report.md. See :mod:`analyzer_node.foreign.analysis` for the
alignment and episode rules."""

from __future__ import annotations

import argparse
import sys
import traceback
from pathlib import Path
from typing import Any

from analyzer_node.bag.errors import BagError
from analyzer_node.foreign.analysis import GENERIC_METRICS, GenericSpec, analyze_bag
from analyzer_node.foreign.read import TopicSpec
from analyzer_node.reporting.jsonio import write_json

SCHEMA = "planar_quad.generic/1"


def add_arguments(ap: argparse.ArgumentParser) -> None:
    g = ap.add_argument_group("any robot's bag (no EpisodeInfo needed)")
    g.add_argument(
        "--state", help="state topic and field paths, e.g. /odom:pose.pose.position.x,twist.twist.linear.x"
    )
    g.add_argument("--command", help="command topic and field paths, e.g. /cmd_vel:linear.x,angular.z")
    g.add_argument(
        "--raw-command", help="the command before a smoother, same form: its reduction is reported"
    )
    g.add_argument(
        "--episodes", default="gap:1.0", help="gap:SECONDS (default 1.0), window:STEPS or topic:/NAME"
    )


def _markdown(rep: dict[str, Any]) -> str:
    lines = ["# Analysis of any bag", ""]
    for b in rep["bags"]:
        lines += [f"## `{b['bag']}`", ""]
        if "error" in b:
            lines += [f"Error: {b['error']}", ""]
            continue
        for key, f in b["fields"].items():
            lines.append(f"- {key}: `{f['topic']}` fields {', '.join(f['fields'])}")
        lines += [
            f"- {b['episodes']} episodes, {b['steps']} steps "
            f"({b['short_episodes_dropped']} too short, dropped)",
            "",
            "| metric | mean | 95 % CI (episodes) |",
            "|---|---|---|",
        ]
        for m in GENERIC_METRICS:
            s = b["metrics"][m]
            lines.append(f"| {m} | {s['mean']:.5g} | [{s['ci95'][0]:.5g}, {s['ci95'][1]:.5g}] |")
        for m, v in b.get("reduction_pct", {}).items():
            lines.append(f"| {m} reduction vs the raw command | {v:.2f} % | |")
        amp = b["amplifier"]
        lines.append("")
        if "error" in amp:
            lines += [f"Measured amplifier: cannot identify A: {amp['error']}", ""]
        else:
            ci = amp["ci95"]
            parts = [
                f"{k} {amp[k]:.4g}" + (f" [{ci[k][0]:.4g}, {ci[k][1]:.4g}]" if k in ci else "")
                for k in ("rho", "kappa_v", "g_peak", "kreiss", "lyapunov_trace")
                if k in amp
            ]
            lines += [
                "Measured amplifier (least squares x+ = A x + B u + c over "
                f"{amp['transitions']} transitions, "
                f"R^2 {amp['r2']:.4f}, residual covariance trace {amp['residual_cov_trace']:.3g}): "
                + "; ".join(parts),
                "",
            ]
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    """The generic analysis of ``args.bags`` into ``args.out``; 1 when no bag could be analysed,
    2 for a bad argument."""
    if not args.command:
        print("analyze: error: --state needs --command (the command topic and its fields)", file=sys.stderr)
        return 2
    try:
        spec = GenericSpec(
            TopicSpec.parse(args.state),
            TopicSpec.parse(args.command),
            TopicSpec.parse(args.raw_command) if args.raw_command else None,
            args.episodes,
        )
    except BagError as exc:
        print(f"analyze: error: {exc}", file=sys.stderr)
        return 2
    bags = []
    for b in args.bags:
        try:
            bags.append(analyze_bag(b, spec, args.bootstrap, args.seed))
        except BagError as exc:
            print(f"analyze: error: {exc}", file=sys.stderr)
            bags.append({"bag": str(b), "error": str(exc)})
        except Exception as exc:  # noqa: BLE001 - one bad bag never costs the others their report
            traceback.print_exc(file=sys.stderr)
            msg = f"{type(exc).__name__}: {exc} (an unexpected failure; the traceback is on stderr)"
            print(f"analyze: error: {b}: {msg}", file=sys.stderr)
            bags.append({"bag": str(b), "error": msg})
    args.out.mkdir(parents=True, exist_ok=True)
    rep = {"schema": SCHEMA, "bags": bags}
    write_json(Path(args.out) / "report.json", rep)
    (Path(args.out) / "report.md").write_text(_markdown(rep))
    ok = [b for b in bags if "error" not in b]
    print(f"analyze: {len(ok)} of {len(bags)} bag(s) analysed -> {Path(args.out) / 'report.json'}")
    return 0 if len(ok) == len(bags) else 1
