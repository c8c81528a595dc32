"""``ci3``: CI-3 through the node graph, into its report (also ``run_suite --only ci3``).

    ros2 run planar_quad_eval ci3 --out DIR [--quick] [--jobs 2] [--backend local|ray [--address ADDR]]
                                  [--seeds ...] [--modes ...] [--betas ...] [--policy-sets ...]

Writes DIR/ci3.json, DIR/ci3.md and Fig. 4 per policy set; bags under DIR/ci3/. Exit 1 when a
graph run failed or differs from the in-process reference, 2 on a refused command line, 130 on
Ctrl-C.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from analyzer_node.reporting.jsonio import write_json
from planar_quad_eval import paper
from planar_quad_eval.graph.backends import make_backend
from planar_quad_eval.graph.contracts import Backend, RunRow
from planar_quad_eval.graph.execute import execute_with_bar
from planar_quad_eval.protocols import common
from planar_quad_eval.protocols.ci3 import summary
from planar_quad_eval.protocols.ci3.plan import CI3Plan, CI3Run, run_name
from planar_quad_eval.protocols.ci3.report import ci3_figure, ci3_markdown, suite_markdown
from policy_node.policies import POLICY_SETS

#: The quick CI-3 (tests, run_suite --quick): two plants, noise 0 and 0.2, 2 seeds x 8 rollouts x 40 steps.
QUICK = dict(
    scenarios=["nominal_hover", "payload_mismatch"],
    noise_levels=[0.0, 0.2],
    seeds=[0, 1],
    rollouts=8,
    horizon=40,
    betas=list(paper.BETA_READINGS),
)
QUICK_HELP = "2 scenarios, noise 0/0.2, 2 seeds x 8 rollouts x 40 steps, the nominal policies"


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """CI-3's own options (in ``ci3`` and in ``run_suite``)."""
    ap.add_argument("--no-reference-check", action="store_true", help="skip the fleet reference comparison")
    ap.add_argument(
        "--modes",
        nargs="+",
        choices=["injection", "command"],
        default=None,
        help="CI-3 suppressor modes (default both)",
    )
    ap.add_argument(
        "--betas",
        nargs="+",
        choices=list(paper.BETA_READINGS),
        default=None,
        help="CI-3 filtered conditions, one fixed beta per reading of the paper's 0.85: "
        + ", ".join(f"{k} = {v}" for k, v in paper.BETA_READINGS.items())
        + " (default both)",
    )
    ap.add_argument(
        "--policy-sets",
        nargs="+",
        choices=list(POLICY_SETS),
        default=None,
        help="CI-3 raw controllers: nominal (one policy for every plant) and/or matched (each plant "
        "its own; only the plants whose policy differs run again). Default both; --quick: nominal",
    )


def plan_of(args: argparse.Namespace, policy_set: str) -> CI3Plan:
    """One policy set's plan of the command line."""
    plan = CI3Plan(**(QUICK if args.quick else {}), jobs=args.jobs, policy_set=policy_set)
    for key in ("modes", "betas", "seeds"):
        if getattr(args, key, None):
            setattr(plan, key, list(getattr(args, key)))
    return plan


def nominal_twin(nominal: list[RunRow[CI3Run]] | None) -> Any:
    """The reuse rule: a matched plant whose policy is the nominal one takes the nominal run."""
    by_name = {r.name: r for r in nominal or []}

    def twin(run: CI3Run) -> RunRow[CI3Run] | None:
        if not run.same_as_nominal or nominal is None:
            return None
        return by_name.get(run_name(run.scenario, run.noise_level, run.mode, run.beta_tag))

    return twin


def run_set(
    args: argparse.Namespace,
    out: Path,
    policy_set: str,
    nominal: list[RunRow[CI3Run]] | None,
    backend: Backend,
) -> tuple[dict[str, Any], list[RunRow[CI3Run]]]:
    """One policy set's CI-3 through the graph, summarised from its bags; (its section, its rows)."""
    plan = plan_of(args, policy_set)
    twin = nominal_twin(nominal)
    todo = [r for r in plan.runs() if twin(r) is None]
    rows, graph_wall = execute_with_bar(
        plan,
        out / "ci3",
        backend,
        f"CI-3 graph runs ({policy_set})",
        total=len(todo),
        check_reference=not args.no_reference_check,
        reuse=twin,
    )
    print(f"CI-3 ({policy_set}): {len(todo)} graph runs in {graph_wall:.1f} s; analysing the bags ...")
    t4 = time.monotonic()
    c3 = summary.summarise(plan, rows, n_boot=200 if args.quick else 1000)
    c3.update(
        {
            "bag_root": str(out / "ci3"),
            "graph_wall_s": round(graph_wall, 1),
            "analysis_wall_s": round(time.monotonic() - t4, 1),
            "vehicle_steps": len(todo) * len(plan.seeds) * plan.rollouts * plan.horizon,
        }
    )
    return c3, rows


def run(args: argparse.Namespace, out: Path, backend: Backend) -> common.Outcome:
    """CI-3 of every policy set (``ci3``: nominal; ``ci3_matched``) with Fig. 4 each; status 1
    when a run failed or differs from the reference."""
    sets = args.policy_sets or (["nominal"] if args.quick else list(POLICY_SETS))
    result = common.Outcome()
    nominal: list[RunRow[CI3Run]] | None = None
    rows: list[RunRow[CI3Run]] = []
    for ps in sets:
        c3, own = run_set(args, out, ps, nominal, backend)
        result.sections["ci3" if ps == "nominal" else f"ci3_{ps}"] = c3
        result.figures.append(ci3_figure(c3, out, ps) + f" (Fig. 4, {ps} policies)")
        rows += own
        if ps == "nominal":
            nominal = own
    for r in rows:
        for w in r.warnings if r.reused_from is None else []:
            print(f"{args.prog}: warning: {r.name}: {w} (stack in its log)", file=sys.stderr)
    failed = [r.name for r in rows if not r.ok]
    mism = [r.name for r in rows if r.differs]
    if failed or mism:
        print(
            f"{args.prog}: FAILED graph runs {failed}; differing from the reference {mism}", file=sys.stderr
        )
        result.status = 1
    return result


PROTOCOL = common.SuiteProtocol(
    keys=("ci3",), graph=True, run=run, markdown=suite_markdown, add_arguments=add_arguments
)


def main(argv: list[str] | None = None) -> int:
    args = common.parse("ci3", __doc__, QUICK_HELP, argv, add_arguments)
    refused = common.refusals(args)
    if refused:
        return common.error("ci3", *refused)

    def body(backend: Backend) -> int:
        result = run(args, args.out, backend)
        write_json(args.out / "ci3.json", result.sections)
        md = [line for sec in result.sections.values() for line in ci3_markdown(sec)]
        (args.out / "ci3.md").write_text("\n".join(md) + "\n")
        print(f"wrote {args.out / 'ci3.md'} and {args.out / 'ci3.json'}")
        return result.status

    return common.on_backend("ci3", args, make_backend, body)


if __name__ == "__main__":
    sys.exit(main())
