"""A plan's graph runs on local graph workers, for tests: the executor with a backend made and
closed around it (the command lines make theirs from ``--backend``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from planar_quad_eval.graph.backends import LocalBackend
from planar_quad_eval.graph.contracts import Plan, RunRow
from planar_quad_eval.graph.execute import execute


def execute_locally(plan: Plan[Any], out: Path, **kwargs: Any) -> list[RunRow[Any]]:
    """:func:`execute` on ``plan.jobs`` local graph workers (their logs in ``out/workers``)."""
    backend = LocalBackend(max(1, plan.jobs), Path(out) / "workers")
    try:
        return execute(plan, Path(out), backend, **kwargs)
    finally:
        backend.close()
