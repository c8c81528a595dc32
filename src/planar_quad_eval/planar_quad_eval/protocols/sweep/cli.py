"""``sweep``: the smoother over beta and the other filter families through the graph, with the
linear prediction beside each measurement and a Pareto figure per scenario.

    ros2 run planar_quad_eval sweep --out DIR [--quick] [--jobs 2] [--backend local|ray [--address ADDR]]
                                    [--seeds ...] [--mode injection|command]

Writes DIR/sweep.json, DIR/sweep.md and DIR/sweep_pareto_<scenario>.png; bags under DIR/bags.
Exit 1 when a graph run failed or differs from the in-process reference, 2 on a refused command
line, 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

from analyzer_node.reporting.jsonio import write_json
from planar_quad_eval.graph.backends import make_backend
from planar_quad_eval.graph.contracts import Backend
from planar_quad_eval.graph.execute import execute_with_bar
from planar_quad_eval.protocols import common
from planar_quad_eval.protocols.sweep.plan import SweepPlan
from planar_quad_eval.protocols.sweep.report import markdown, pareto_figures, suite_markdown
from planar_quad_eval.protocols.sweep.summary import summarise

#: The quick sweep (tests): one scenario, both noise kinds, the CI-3 betas and one family pair.
QUICK = dict(
    scenarios=["nominal_hover"], seeds=[0, 1], rollouts=8, horizon=40, betas=[0.15, 0.85], family_betas=[0.15]
)
QUICK_HELP = "NH only, 2 seeds x 8 rollouts x 40 steps, betas 0.15 and 0.85"


def run_sweep(plan: SweepPlan, out: Path, quick: bool, backend: Backend) -> tuple[dict[str, Any], int]:
    """Run on ``backend``, summarise and write the sweep into ``out``; (the report, exit status)."""
    out.mkdir(parents=True, exist_ok=True)
    rows, wall = execute_with_bar(plan, out / "bags", backend, "sweep graph runs")
    rep = summarise(plan, rows, n_boot=100 if quick else 500)
    rep.update(
        {
            "plan": asdict(plan),
            "runs": [r.to_json() for r in rows],
            "graph_wall_s": round(wall, 1),
            "quick": quick,
        }
    )
    rep["figures"] = pareto_figures(rep, out)
    write_json(out / "sweep.json", rep)
    (out / "sweep.md").write_text(markdown(rep))
    return rep, common.status_of("sweep", rows)


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The sweep's own option."""
    ap.add_argument("--mode", choices=["injection", "command"], default="injection")


def plan_of(args: argparse.Namespace) -> SweepPlan:
    kw: dict[str, Any] = dict(QUICK) if args.quick else {}
    kw |= common.seeds_of(args)
    return SweepPlan(**kw, jobs=args.jobs, mode=getattr(args, "mode", "injection"))


def run(args: argparse.Namespace, out: Path, backend: Backend) -> common.Outcome:
    """The sweep into ``out/sweep`` for ``run_suite``."""
    sweep, status = run_sweep(plan_of(args), out / "sweep", args.quick, backend)
    keys = ("points", "pareto", "graph_wall_s", "figures")
    return common.Outcome(
        {"sweep": {k: sweep[k] for k in keys}}, [f"sweep/{f}" for f in sweep["figures"]], status
    )


PROTOCOL = common.SuiteProtocol(keys=("sweep",), graph=True, run=run, markdown=suite_markdown)


def main(argv: list[str] | None = None) -> int:
    args = common.parse("sweep", __doc__, QUICK_HELP, argv, add_arguments)
    refused = common.refusals(args)
    if refused:
        return common.error("sweep", *refused)

    def body(backend: Backend) -> int:
        rep, status = run_sweep(plan_of(args), args.out, args.quick, backend)
        print(
            f"wrote {args.out / 'sweep.md'}: {len(rep['points'])} points from {len(rep['runs'])} graph runs "
            f"in {rep['graph_wall_s']} s"
        )
        return status

    return common.on_backend("sweep", args, make_backend, body)


if __name__ == "__main__":
    sys.exit(main())
