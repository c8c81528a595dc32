"""``h2h``: the suppressor against training-time smoothing through the graph, into a report.

    ros2 run planar_quad_eval h2h --out DIR [--quick] [--jobs 2] [--backend local|ray [--address ADDR]]
                                  [--seeds ...] [--methods ...] [--conditions ...] [--policy-root DIR]

Writes DIR/report.json, DIR/report.md and DIR/h2h_pareto.png; bags under DIR/bags. Exit 1
when a graph run failed or differs from the in-process reference, 2 on bad arguments or a
missing trained policy (named, with the command that trains it), 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from analyzer_node.reporting.jsonio import write_json
from planar_quad_eval.graph.backends import make_backend
from planar_quad_eval.graph.contracts import Backend
from planar_quad_eval.graph.execute import execute_with_bar
from planar_quad_eval.protocols import common
from planar_quad_eval.protocols.h2h.plan import CONDITIONS, QUICK, H2HPlan, conditions_json
from planar_quad_eval.protocols.h2h.report import (
    drawn,
    learning_curves_figure,
    markdown,
    pareto_figure,
    suite_markdown,
    training_table,
)

QUICK_HELP = "2 methods, 1 training seed, 3 conditions, NH, noise 0.2: 6 runs"


def run_h2h(plan: H2HPlan, out: Path, quick: bool, backend: Backend) -> tuple[dict[str, Any], int]:
    """Run on ``backend``, summarise and write the head-to-head into ``out``; (the report, exit
    status)."""
    from planar_quad_eval.protocols.h2h.summary import summarise

    out.mkdir(parents=True, exist_ok=True)
    rows, wall = execute_with_bar(plan, out / "bags", backend, "h2h graph runs")
    print(f"h2h: {len(rows)} graph runs in {wall:.1f} s; analysing the bags ...")
    t1 = time.monotonic()
    rep = summarise(plan, rows, n_boot=200 if quick else 1000)
    rep.update(
        {
            "plan": asdict(plan),
            "conditions": conditions_json(),
            "training": training_table(plan),
            "runs": [r.to_json() for r in rows],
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
    return rep, common.status_of("h2h", rows)


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The head-to-head's own options."""
    ap.add_argument("--methods", nargs="+", default=None, help="training methods (default all)")
    ap.add_argument("--conditions", nargs="+", choices=list(CONDITIONS), default=None)
    ap.add_argument("--policy-root", default=None, help="folder of <method>_s<seed>/ (default: the shipped)")


def plan_of(args: argparse.Namespace) -> H2HPlan:
    """The plan of the command line (ValueError naming a bad method or condition)."""
    kw: dict[str, Any] = dict(QUICK) if args.quick else {}
    if getattr(args, "methods", None):
        kw["methods"] = list(args.methods)
    if getattr(args, "conditions", None):
        kw["conditions"] = list(args.conditions)
    kw |= common.seeds_of(args)
    return H2HPlan(**kw, jobs=args.jobs, policy_root=getattr(args, "policy_root", None))


def problems(args: argparse.Namespace) -> list[str]:
    """Why the head-to-head cannot run, found before anything runs: a bad method or condition,
    a trained policy missing or refused (every one loaded now)."""
    try:
        plan = plan_of(args)
    except ValueError as exc:
        return [str(exc)]
    missing = plan.missing_policies()
    if missing:
        return [
            f"trained policies missing: {', '.join(missing)}; train them with "
            "`ros2 run policy_training train_methods`"
        ]
    return plan.policy_problems()


def run(args: argparse.Namespace, out: Path, backend: Backend) -> common.Outcome:
    """The head-to-head into ``out/h2h`` for ``run_suite``."""
    h2h, status = run_h2h(plan_of(args), out / "h2h", args.quick, backend)
    keys = ("leaderboard", "composition", "structure", "graph_runs", "graph_wall_s", "pooling")
    return common.Outcome({"h2h": {k: h2h[k] for k in keys}}, [f"h2h/{f}" for f in h2h["figures"]], status)


PROTOCOL = common.SuiteProtocol(
    keys=("h2h",), graph=True, run=run, markdown=suite_markdown, problems=problems
)


def main(argv: list[str] | None = None) -> int:
    args = common.parse("h2h", __doc__, QUICK_HELP, argv, add_arguments)
    refused = common.refusals(args, problems)
    if refused:
        return common.error("h2h", *refused)

    def body(backend: Backend) -> int:
        rep, status = run_h2h(plan_of(args), args.out, args.quick, backend)
        print(f"wrote {args.out / 'report.md'}: {rep['graph_runs']} graph runs in {rep['graph_wall_s']} s")
        return status

    return common.on_backend("h2h", args, make_backend, body)


if __name__ == "__main__":
    sys.exit(main())
