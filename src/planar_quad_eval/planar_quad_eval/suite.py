"""``run_suite``: the paper's three protocols, CI-1, CI-2 and CI-3 (and on request the filter
sweep and the head-to-head), into one report.

    ./ros2_ws/run_suite.sh [--quick] [--out DIR] [--only ci1 ci2 ci3 sweep h2h] [--jobs 2]
                           [--backend local|ray [--address ADDR]] [--seeds ...] [--seed 0]

The suite runs every protocol of :data:`PROTOCOLS` that ``--only`` names, in that order, each by
its own ``run`` (``planar_quad_eval.protocols.<name>.cli``): CI-1 and CI-2 as batched Monte Carlo
on the synthetic family, the graph protocols on one set of graph workers that keep their node
processes and ROS domain from run to run (on this machine or on a Ray cluster), bags kept under
``DIR/<protocol>/``, analysis from the bags. Writes ``DIR/report.json``, ``DIR/report.md`` and
figures mirroring the paper's Fig. 2-4 and Tables II and IV, with the paper's published figure
beside each of ours.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from datetime import datetime
from pathlib import Path
from typing import Any

from analyzer_node.reporting.jsonio import write_json
from planar_quad_eval.graph.backends import make_backend
from planar_quad_eval.protocols import common
from planar_quad_eval.protocols.ci3 import cli as ci3_cli
from planar_quad_eval.protocols.h2h import cli as h2h_cli
from planar_quad_eval.protocols.sweep import cli as sweep_cli
from planar_quad_eval.protocols.synthetic import cli as synthetic_cli

SCHEMA = "planar_quad.suite/1"
#: Every protocol the suite runs, in the order it runs them (a new protocol joins here).
PROTOCOLS: tuple[common.SuiteProtocol, ...] = (
    synthetic_cli.PROTOCOL,
    ci3_cli.PROTOCOL,
    sweep_cli.PROTOCOL,
    h2h_cli.PROTOCOL,
)
KEYS = [k for p in PROTOCOLS for k in p.keys]


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="run_suite", description=__doc__.splitlines()[0])
    common.add_arguments(
        ap,
        "small version for tests (2 scenarios, noise 0/0.2, 2 seeds x 8 rollouts x 40 steps; 64 "
        "synthetic rollouts)",
        out_default="runs/suite-<date-time>",
    )
    ap.add_argument(
        "--only",
        nargs="+",
        choices=KEYS,
        default=["ci1", "ci2", "ci3"],
        help="protocols to run (default ci1 ci2 ci3; sweep, the filter sweep of `sweep`, about 9 min in "
        "full, into DIR/sweep/; h2h, the head-to-head against training-time smoothing of `h2h`, "
        "1512 graph runs in full, into DIR/h2h/)",
    )
    for p in PROTOCOLS:
        p.add_arguments(ap)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    wanted = [p for p in PROTOCOLS if p.wanted(args.only)]
    out = args.out or Path("runs") / datetime.now().strftime("suite-%Y%m%d-%H%M%S")
    # every protocol's own checks (e.g. a trained policy of the head-to-head) before any starts
    refused = common.refusals(
        args, lambda a: [f"{'/'.join(p.keys)}: {why}" for p in wanted for why in p.problems(a)], out
    )
    if refused:
        return common.error("run_suite", *refused)
    return common.guarded("run_suite", out, lambda: _run(args, out, wanted))


def _run(args: argparse.Namespace, out: Path, wanted: list[common.SuiteProtocol]) -> int:
    t0 = time.monotonic()
    report: dict[str, Any] = {
        "schema": SCHEMA,
        "quick": args.quick,
        "started": datetime.now().isoformat(timespec="seconds"),
        "machine": f"{platform.node()} {platform.machine()} {platform.python_version()}",
        "figures": [],
    }
    status = 0
    backend = None
    if any(p.graph for p in wanted):  # one set of graph workers for every graph protocol, made
        # before any protocol runs: an unreachable cluster is refused at once, not after CI-1/CI-2
        backend = make_backend(args.backend, args.jobs, out / "workers", args.address)
        report["backend"] = args.backend
    try:
        for p in wanted:
            result = p.run(args, out, backend)
            report.update(result.sections)
            report["figures"] += result.figures
            status = status or result.status
    finally:
        if backend is not None:
            backend.close()  # every graph worker stopped, also on Ctrl-C
    report["wall_s"] = round(time.monotonic() - t0, 1)
    write_json(out / "report.json", report)
    (out / "report.md").write_text(markdown(report))
    print(f"wrote {out / 'report.md'} and {out / 'report.json'} in {report['wall_s']} s")
    return status


def markdown(report: dict[str, Any]) -> str:
    """The report as Markdown: each protocol's part (the paper's figure beside ours), then the
    figures."""
    lines = [
        f"# Evaluation suite ({'quick' if report['quick'] else 'full'})",
        "",
        f"Run {report['started']} on {report['machine']}; wall time {report['wall_s']:.1f} s.",
        "",
    ]
    for p in PROTOCOLS:
        lines += p.markdown(report)
    if report.get("figures"):
        lines += ["## Figures", ""] + [f"- `{f}`" for f in report["figures"]]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
