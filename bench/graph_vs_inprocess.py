"""The paper's CI-3 comparison through the graph (graph workers) and the same rollouts in-process.

    python bench/graph_vs_inprocess.py [--jobs 2] [--repeat 3] [--quick]

The comparison: white and injection beta 0.85 on the nominal policy, 4 scenarios x 4 noise
levels x 3 seeds x 48 rollouts x 80 steps (32 graph runs, 368,640 vehicle-steps). In-process:
the fleet reference runner (the same cores, no ROS) over every run, one after the other, timed
twice: *cold*, a new Python process from its start to its end (interpreter, imports, torch
included: what the graph's processes pay too), and *warm*, in this process with everything
imported. Graph: ``--jobs`` local graph workers from their start (processes, imports,
discovery) to the last bag closed, as ``run_suite`` runs them; then every bag is compared with
the in-process rollouts (largest |state difference|, which must be 0). ``--repeat`` alternates
the measurements; the medians and their ratios are printed.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

from planar_quad_eval.graph import tasks as runs  # noqa: E402
from planar_quad_eval.graph.backends import LocalBackend  # noqa: E402
from planar_quad_eval.graph.contracts import RunRow  # noqa: E402
from planar_quad_eval.graph.execute import execute  # noqa: E402
from planar_quad_eval.protocols.ci3 import plan as ci3  # noqa: E402


def _plan(quick: bool, jobs: int) -> ci3.CI3Plan:
    if quick:
        return ci3.CI3Plan(
            scenarios=["nominal_hover"],
            noise_levels=[0.0, 0.2],
            seeds=[0],
            rollouts=8,
            horizon=40,
            modes=["injection"],
            betas=["stated"],
            jobs=jobs,
        )
    return ci3.CI3Plan(modes=["injection"], betas=["stated"], jobs=jobs)


def in_process(plan: ci3.CI3Plan) -> tuple[float, dict[str, list]]:
    """Every run's rollouts by the fleet reference runner; (seconds, rollouts per run name)."""
    t0 = time.perf_counter()
    out = {plan.name(run): runs.reference_rollouts(plan.spec(run)) for run in plan.runs()}
    return time.perf_counter() - t0, out


def through_graph(plan: ci3.CI3Plan, out: Path) -> tuple[float, float, list[RunRow]]:
    """(seconds from the workers' start to the last bag, seconds of the first run, rows)."""
    t0 = time.perf_counter()
    first: list[float] = []
    backend = LocalBackend(plan.jobs, out / "workers")
    try:
        rows = execute(
            plan, out, backend, lambda row: first.append(time.perf_counter() - t0), check_reference=False
        )
    finally:
        backend.close()
    return time.perf_counter() - t0, first[0], rows


def largest_difference(rows: list[RunRow], ref: dict[str, list]) -> float:
    return max(runs.largest_difference(row.bag, ref[row.name]) for row in rows)


def _cold(quick: bool, jobs: int) -> float:
    """Wall seconds of the in-process rollouts in a new Python process, start to end."""
    t0 = time.perf_counter()
    argv = [sys.executable, __file__, "--in-process-only", "--jobs", str(jobs)] + (
        ["--quick"] if quick else []
    )
    subprocess.run(argv, check=True)
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2, help="graph workers (default 2)")
    ap.add_argument("--repeat", type=int, default=3, help="alternating measurements of each (default 3)")
    ap.add_argument("--quick", action="store_true", help="2 runs of 8 rollouts x 40 steps (a smoke run)")
    ap.add_argument("--in-process-only", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    plan = _plan(args.quick, args.jobs)
    if args.in_process_only:
        in_process(plan)
        return 0
    n_runs = len(plan.runs())
    steps = n_runs * len(plan.seeds) * plan.rollouts * plan.horizon
    print(f"{n_runs} runs, {steps} vehicle-steps, {args.jobs} graph workers")
    in_process(plan)  # warm-up: imports, policy files in the page cache
    cold, warm, graph, diffs = [], [], [], []
    for i in range(args.repeat):
        cold.append(_cold(args.quick, args.jobs))
        t, ref = in_process(plan)
        warm.append(t)
        out = Path(tempfile.mkdtemp(prefix="graph_vs_inprocess_"))
        try:
            tg, tf, rows = through_graph(plan, out)
            failed = [r["name"] for r in rows if not r["ok"]]
            diffs.append(largest_difference(rows, ref))
        finally:
            shutil.rmtree(out, ignore_errors=True)
        graph.append(tg)
        print(
            f"[{i + 1}] in-process cold {cold[-1]:.2f} s, warm {t:.2f} s ({steps / t:.0f} vehicle-steps/s); "
            f"graph {tg:.2f} s (first run done at {tf:.2f} s) = {tg / cold[-1]:.2f}x cold, "
            f"{tg / t:.2f}x warm; "
            f"largest |state difference| {diffs[-1]:.3g}" + (f"; FAILED runs {failed}" if failed else "")
        )
    mc, mw, mg = (statistics.median(x) for x in (cold, warm, graph))
    print(
        f"median: in-process cold {mc:.2f} s, warm {mw:.2f} s; graph {mg:.2f} s (workers' start to last "
        f"bag) = {mg / mc:.2f}x cold, {mg / mw:.2f}x warm (target <= 4x); largest |state difference| "
        f"{max(diffs):.3g}"
    )
    return 0 if max(diffs) == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
