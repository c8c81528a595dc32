"""``sweep``: the smoother over beta and the other filter families through the graph, with the
linear prediction beside each measurement and a Pareto figure per scenario.

    ros2 run planar_quad_eval sweep --out DIR [--quick] [--jobs 2] [--mode injection]

Writes DIR/sweep.json, DIR/sweep.md and DIR/sweep_pareto_<scenario>.png; bags under DIR/bags.
Exit 1 when a graph run failed or differs from the in-process reference.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from analyzer_node.jsonio import write_json
from planar_quad_eval import ci3
from planar_quad_eval.sweep import SweepPlan, sweep_run_name
from planar_quad_eval.sweep_report import markdown, pareto_figures
from planar_quad_eval.sweep_summary import summarise

#: The quick sweep (tests): one scenario, both noise kinds, the CI-3 betas and one family pair.
QUICK = dict(
    scenarios=["nominal_hover"], seeds=[0, 1], rollouts=8, horizon=40, betas=[0.15, 0.85], family_betas=[0.15]
)


def run_sweep(plan: SweepPlan, out: Path, quick: bool, backend: Any = None) -> tuple[dict[str, Any], int]:
    """Run (on ``backend``, default local graph workers), summarise and write the sweep into
    ``out``; (the report, exit status)."""
    out.mkdir(parents=True, exist_ok=True)
    rows, wall = ci3.execute_with_bar(
        plan, out / "bags", "sweep graph runs", name_of=sweep_run_name, backend=backend
    )
    rep = summarise(plan, rows, n_boot=100 if quick else 500)
    from dataclasses import asdict

    rep.update({"plan": asdict(plan), "runs": rows, "graph_wall_s": round(wall, 1), "quick": quick})
    rep["figures"] = pareto_figures(rep, out)
    write_json(out / "sweep.json", rep)
    (out / "sweep.md").write_text(markdown(rep))
    failed = ci3.failed_or_differing(rows)
    if failed:
        print(f"sweep: FAILED or differing from the reference: {failed}", file=sys.stderr)
    return rep, 1 if failed else 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="sweep", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument(
        "--quick", action="store_true", help="NH only, 2 seeds x 8 rollouts x 40 steps, betas 0.15 and 0.85"
    )
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--mode", choices=["injection", "command"], default="injection")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error(f"--jobs must be >= 1, got {args.jobs}")
    if args.out.exists() and any(args.out.iterdir()):
        ap.error(f"output folder {str(args.out)!r} exists and is not empty")
    plan = SweepPlan(**(QUICK if args.quick else {}), jobs=args.jobs, mode=args.mode)
    rep, status = run_sweep(plan, args.out, args.quick)
    print(
        f"wrote {args.out / 'sweep.md'}: {len(rep['points'])} points from {len(rep['runs'])} graph runs "
        f"in {rep['graph_wall_s']} s"
    )
    return status


if __name__ == "__main__":
    sys.exit(main())
