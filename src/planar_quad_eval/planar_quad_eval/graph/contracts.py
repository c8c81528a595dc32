"""The contracts between a protocol and the graph wing: what a plan gives (its runs, each run's
spec and name), what a backend does with them, and the row each graph run comes back as. No
rclpy.

Every protocol's plan (:mod:`planar_quad_eval.protocols`) is a :class:`Plan` over its own
frozen run record (a :class:`Run`); :func:`planar_quad_eval.graph.execute.execute` turns the
plan into :class:`RunTask` objects for a :class:`Backend` and returns one :class:`RunRow` per
run. Reports keep rows in their JSON form (:meth:`RunRow.to_json`): the run's own fields, then
how the graph run went.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Generic, Protocol, TypeVar

from planar_quad_eval.graph.spec import GraphRunSpec

#: Where graph runs can execute (:mod:`planar_quad_eval.graph.backends`): ``--backend``'s choices.
BACKENDS = ("local", "ray")

#: The largest state difference from the in-process reference a run may show and still count
#: as equal (the graph is exact: every run so far differs by 0).
REFERENCE_TOLERANCE = 1e-12


class Run(Protocol):
    """One run of a plan, as the plan's frozen dataclass: its fields are what the run varies."""

    def to_json(self) -> dict[str, Any]: ...


RunT = TypeVar("RunT", bound=Run)


class Plan(Protocol[RunT]):
    """What a graph protocol runs: every run, each run's graph spec and folder name, and how many
    graph workers it asks for."""

    jobs: int

    def runs(self) -> list[RunT]: ...

    def spec(self, run: RunT) -> GraphRunSpec: ...

    def name(self, run: RunT) -> str: ...


@dataclass(frozen=True)
class RunTask(Generic[RunT]):
    """One graph run to execute: the plan's run, its spec, its name and where its folder goes."""

    run: RunT
    spec: GraphRunSpec
    name: str
    out: str
    check_reference: bool = True


@dataclass
class RunRow(Generic[RunT]):
    """How one graph run went: its bag, each node's exit code, whether it is complete and equal to
    the in-process reference (``max_abs_diff_vs_reference``, None when not checked)."""

    run: RunT
    name: str
    bag: str
    exit_codes: dict[str, int | None]
    wall_s: float
    domain: int
    ok: bool
    attempts: int = 1
    retried_because: list[str] = field(default_factory=list)
    error: str | None = None
    max_abs_diff_vs_reference: float | None = None
    warnings: list[str] = field(default_factory=list)
    #: The run whose graph run this row took (the same graph: a matched plant whose policy is
    #: the nominal one), None for a run of its own.
    reused_from: str | None = None

    @property
    def has_bag(self) -> bool:
        return Path(self.bag).joinpath("metadata.yaml").exists()

    @property
    def differs(self) -> bool:
        """The bag differs from the in-process reference beyond :data:`REFERENCE_TOLERANCE`."""
        return (self.max_abs_diff_vs_reference or 0.0) > REFERENCE_TOLERANCE

    def reused_as(self, run: RunT, name: str) -> RunRow[RunT]:
        """This row standing for another run of the same graph (its fields, this result)."""
        return replace(self, run=run, name=name, reused_from=self.name)

    def to_json(self) -> dict[str, Any]:
        """The run's fields, then the result's; the optional ones only when they are set."""
        out: dict[str, Any] = {
            **self.run.to_json(),
            "name": self.name,
            "bag": self.bag,
            "exit_codes": self.exit_codes,
            "wall_s": self.wall_s,
            "domain": self.domain,
            "ok": self.ok,
            "attempts": self.attempts,
        }
        optional = {
            "retried_because": self.retried_because or None,
            "error": self.error,
            "max_abs_diff_vs_reference": self.max_abs_diff_vs_reference,
            "warnings": self.warnings or None,
            "reused_from": self.reused_from,
        }
        return out | {k: v for k, v in optional.items() if v is not None}


Progress = Callable[[RunRow[Any]], None] | None


class Backend(Protocol):
    """Where graph runs execute (:mod:`planar_quad_eval.graph.backends`): every task run through
    :func:`planar_quad_eval.graph.tasks.run_row`, a row per task, in any order."""

    def run_all(self, tasks: list[RunTask[Any]], progress: Progress = None) -> list[RunRow[Any]]: ...

    def close(self) -> None: ...


def failed_or_differing(rows: list[RunRow[Any]]) -> list[str]:
    """The runs that failed or whose bag differs from the in-process reference."""
    return [r.name for r in rows if not r.ok or r.differs]
