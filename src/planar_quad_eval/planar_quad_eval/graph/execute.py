"""Every graph run of a plan on a backend, into ``out/<run name>``: the one executor of the
graph protocols. No rclpy.

    rows = execute(plan, out, backend)          # a RunRow per run, sorted by name
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from planar_quad_eval.graph.contracts import Backend, Plan, RunRow, RunT, RunTask

#: A run's row taken from elsewhere (the same graph already run), or None to run it.
Reuse = Callable[[RunT], "RunRow[RunT] | None"]


def execute(
    plan: Plan[RunT],
    out: Path,
    backend: Backend,
    progress: Callable[[RunRow[Any]], None] | None = None,
    check_reference: bool = True,
    reuse: Reuse[RunT] | None = None,
) -> list[RunRow[RunT]]:
    """Run every run of ``plan`` on ``backend`` (each into ``out/<plan.name(run)>``, checked
    against the in-process reference unless ``check_reference`` is false); a run for which
    ``reuse`` gives a row takes that row under its own name instead of running the same graph
    again. The rows, sorted by name."""
    out = Path(out)
    tasks: list[RunTask[Any]] = []
    results: list[RunRow[Any]] = []
    for run in plan.runs():
        twin = reuse(run) if reuse is not None else None
        if twin is None:
            tasks.append(RunTask(run, plan.spec(run), plan.name(run), str(out), check_reference))
        else:
            results.append(twin.reused_as(run, plan.name(run)))
    results += backend.run_all(tasks, progress)
    return sorted(results, key=lambda r: r.name)


def execute_with_bar(
    plan: Plan[RunT], out: Path, backend: Backend, desc: str, total: int | None = None, **kwargs: Any
) -> tuple[list[RunRow[RunT]], float]:
    """:func:`execute` (``kwargs``: its keywords) with a progress bar named ``desc`` (``total``:
    the runs to expect, default all of the plan's); (the rows, the graph runs' wall seconds)."""
    from tqdm import tqdm

    bar = tqdm(total=len(plan.runs()) if total is None else total, desc=desc, unit="run")

    def progress(row: RunRow[Any]) -> None:
        bar.set_postfix_str(f"{row.name} {'ok' if row.ok else 'FAILED'}")
        bar.update(1)

    t0 = time.monotonic()
    try:
        rows = execute(plan, out, backend, progress, **kwargs)
    finally:
        bar.close()
    return rows, time.monotonic() - t0
