"""The graph wing's contracts: a plan's typed runs become tasks, a backend's rows come back in
their JSON form (the report's), a reused run stands under its own name."""

from __future__ import annotations

from planar_quad_eval.graph.contracts import RunRow, RunTask, failed_or_differing
from planar_quad_eval.graph.execute import execute
from planar_quad_eval.protocols.ci3.plan import CI3Plan, CI3Run
from planar_quad_eval.protocols.h2h.plan import H2HRun


def _row(run: CI3Run, name: str, **kw) -> RunRow[CI3Run]:
    return RunRow(run, name, f"/bags/{name}/bag", {"quad_sim": 0}, 1.0, 7, True, **kw)


class Recording:
    """A backend that runs nothing: each task's row, bag-less, in reverse order."""

    def __init__(self) -> None:
        self.tasks: list[RunTask] = []

    def run_all(self, tasks, progress=None):
        self.tasks += tasks
        rows = [_row(t.run, t.name, max_abs_diff_vs_reference=0.0) for t in reversed(tasks)]
        for r in rows:
            if progress:
                progress(r)
        return rows

    def close(self) -> None:
        pass


def _plan() -> CI3Plan:
    return CI3Plan(scenarios=["nominal_hover"], noise_levels=[0.0], modes=["injection"], betas=["stated"])


def test_a_row_json_is_the_runs_fields_then_the_results_the_optional_ones_only_when_set():
    run = _plan().runs()[1]
    row = _row(run, "NH_n0.00_injection_stated")
    assert list(row.to_json()) == [
        *run.to_json(),
        "name", "bag", "exit_codes", "wall_s", "domain", "ok", "attempts",
    ]  # fmt: skip
    row.max_abs_diff_vs_reference, row.warnings = 2e-12, ["late stop"]
    assert row.to_json()["warnings"] == ["late stop"] and row.differs
    assert failed_or_differing([row]) == ["NH_n0.00_injection_stated"]
    assert H2HRun("ppo", 0, "none", "nominal_hover", 0.1).to_json()["same_as_nominal"] is False


def test_execute_runs_every_run_by_its_plans_name_and_spec_and_sorts_the_rows(tmp_path):
    plan, backend, seen = _plan(), Recording(), []
    rows = execute(plan, tmp_path, backend, progress=seen.append)
    assert [t.name for t in backend.tasks] == [plan.name(r) for r in plan.runs()]
    assert all(t.spec == plan.spec(t.run) and t.out == str(tmp_path) for t in backend.tasks)
    assert [r.name for r in rows] == sorted(r.name for r in rows) and len(seen) == 2


def test_a_reused_run_takes_the_rows_result_under_its_own_name(tmp_path):
    plan, backend = _plan(), Recording()
    first = plan.runs()[0]
    twin = _row(first, "elsewhere", warnings=["kept"])
    rows = execute(plan, tmp_path, backend, reuse=lambda r: twin if r == first else None)
    assert len(backend.tasks) == 1
    reused = next(r for r in rows if r.reused_from)
    assert (reused.name, reused.run, reused.bag, reused.reused_from) == (
        plan.name(first),
        first,
        twin.bag,
        "elsewhere",
    )
    assert reused.to_json()["reused_from"] == "elsewhere" and reused.warnings == ["kept"]
