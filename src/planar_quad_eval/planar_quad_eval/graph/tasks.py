"""One graph run as a task and its report row: run (retried), checked against the in-process
fleet reference, described. No rclpy; shared by every backend (:mod:`planar_quad_eval.graph.backends`)."""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from analyzer_node.graph_bags.episodes import iter_episodes
from planar_quad_eval.graph.contracts import RunRow, RunTask
from planar_quad_eval.graph.spec import GraphRunSpec


def reference_rollouts(spec: GraphRunSpec) -> list[Any]:
    """The run's rollouts by the in-process fleet reference runner (the same cores, no ROS)."""
    from policy_node.policies import policy_from_params
    from quad_sim.reference import rollout_fleet
    from quad_sim.scenarios import get_scenario
    from suppressor_node.core import FleetSuppressor, config_from_params

    sc = get_scenario(spec.scenario)
    return rollout_fleet(
        sc,
        spec.rollouts(),
        spec.horizon,
        policy_from_params(spec.policy_params, sc),
        FleetSuppressor(config_from_params(spec.suppressor or {})),
    )


def reference_check(spec: GraphRunSpec, bag: Path) -> float:
    """Largest |state difference| between the bag and the fleet reference runner (inf if the
    bag lacks a rollout); a Gymnasium plant's: of its observations, commands and rewards."""
    if spec.env_id:
        from planar_quad_eval.graph.gym_reference import gym_reference_check

        return gym_reference_check(spec, bag)
    return largest_difference(bag, reference_rollouts(spec))


def largest_difference(bag: Path | str, ref: list[Any]) -> float:
    """Largest |state difference| between the bag and rollouts ``ref`` (inf if the bag lacks one)."""
    got = {(ep.run["seed"], ep.episode): ep.states for ep in iter_episodes(bag)}
    worst = 0.0
    for r in ref:
        x = got.get((r.seed, r.episode))
        if x is None or x.shape != r.states.shape:
            return float("inf")
        worst = max(worst, float(np.max(np.abs(x - r.states))))
    return worst


#: How often a failed run (a node died, the run did not end, the chain never answered the
#: start-up handshake) is started again, with the same seeds: a graph run is deterministic, so
#: the retry's bag is the one the first attempt should have written.
RUN_RETRIES = 1


def start_up_failure(exit_codes: dict[str, int | None], sim_log: str) -> str | None:
    """Why a graph run failed before its first step (the simulator found no answer to the
    handshake through the command chain, seen as a rare lost DDS match), or None."""
    if exit_codes.get("quad_sim") == 1 and "peers not found within startup_timeout" in sim_log:
        line = next(ln for ln in sim_log.splitlines() if "peers not found" in ln)
        return line.split("]: ", 1)[-1]
    return None


def killed_after_the_run(exit_codes: dict[str, int | None], events: list[dict[str, Any]]) -> list[str]:
    """Chain nodes SIGKILLed at the end of a run that itself went through (the simulator and the
    recorder exited 0, nothing died mid-run)."""
    if events or exit_codes.get("quad_sim") != 0 or exit_codes.get("recorder") != 0:
        return []
    return sorted(n for n, c in exit_codes.items() if c == -9)


def beyond_stop_kills(res: Any) -> tuple[list[str], list[str]]:
    """(the nodes SIGKILLed on stop after a run that went through, the run's other problems): a
    node that hangs in rclpy's teardown after a complete run (docs/RELIABILITY.md, row 17) leaves
    the data standing, which the caller still checks."""
    late = killed_after_the_run(res.exit_codes, res.events)
    # the kills themselves are reported as "<node> was killed by SIGKILL on stop"
    others = [
        p for p in res.problems if not any(p.startswith(f"{n} ") and p.endswith(" on stop") for n in late)
    ]
    return late, others


def run_row(task: RunTask[Any], runner: Callable[..., Any]) -> RunRow[Any]:
    """Run one task with ``runner(spec, out_dir, timeout=...)`` (a graph worker's ``run`` or
    :func:`run_graph`), retried up to :data:`RUN_RETRIES` times, and its report row."""
    spec, name, out = task.spec, task.name, Path(task.out)
    retried: list[str] = []
    while True:
        res = runner(spec, out / name, timeout=120.0 + 0.05 * spec.horizon * spec.n_episodes)
        why = start_up_failure(res.exit_codes, res.logs.get("quad_sim", ""))
        if why is None and not res.ok and not killed_after_the_run(res.exit_codes, res.events):
            why = "; ".join(res.problems) or f"exit codes {res.exit_codes}"
        if why is None or len(retried) >= RUN_RETRIES:
            break
        retried.append(why)  # a deterministic run: the same seeds again give the same bag
        shutil.rmtree(out / name)
    row = RunRow(
        run=task.run,
        name=name,
        bag=str(res.bag),
        exit_codes=res.exit_codes,
        wall_s=round(res.wall_s, 2),
        domain=res.domain,
        ok=res.ok,
        attempts=1 + len(retried),
        retried_because=retried,
    )
    if not row.has_bag:
        row.ok = False
        row.error = f"no bag was written; see {out / name / 'logs'}"
    elif task.check_reference:
        row.max_abs_diff_vs_reference = reference_check(spec, res.bag)
        late, others = beyond_stop_kills(res)
        if late and not row.ok and not others and row.max_abs_diff_vs_reference == 0:
            # the bag is complete and equal to the reference: the data stand, the stop is
            # reported (the node's stack at the SIGKILL is in its log)
            row.ok = True
            row.warnings = [
                f"{n} did not stop within 5 s of SIGINT after the run and was SIGKILLed" for n in late
            ]
    return row
