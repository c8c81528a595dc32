"""CI-3 (paper Sec. IV): white vs filtered source noise on the planar quadrotor, through the node
graph. No rclpy: graph runs are processes started with ``ros2 run`` (:mod:`graph_run`).

One graph run per (scenario, noise level, condition), each in its own ``ROS_DOMAIN_ID``, in
fleet mode (all seeds x rollouts of the run in one batch per message), its bag kept. The
conditions share the raw controller (the trained policy) and, through the seeding convention,
the initial states and the source-noise realisation of every (seed, episode):

- ``white``: beta = 1 (the unsuppressed path; identical in both suppressor modes);
- ``injection`` at one fixed beta per reading of the paper's 0.85 (``paper.BETA_READINGS``:
  ``stated`` 0.85, ``retention`` 0.15), the same at every noise level;
- ``command`` at the same betas (the deployable layer, a filter state inside the loop).

A plan runs one policy set (``policy_node.policies.POLICY_SETS``): ``nominal`` (the policy
trained on nominal hover drives every plant) or ``matched`` (each plant its own policy, payload
mismatch the nominal one).

Everything reported is computed from the bags alone (:mod:`planar_quad_eval.ci3_summary`);
every run is also checked against the in-process fleet reference runner (same cores, no ROS).
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from analyzer_node.episodes import iter_episodes
from planar_quad_eval import paper
from planar_quad_eval.graph_run import GraphRunSpec, run_graph


@dataclass
class CI3Plan:
    """What CI-3 runs (the defaults are the paper's protocol)."""

    scenarios: list[str] = field(
        default_factory=lambda: ["nominal_hover", "heavy_payload", "agile_pitch", "payload_mismatch"]
    )
    noise_levels: list[float] = field(default_factory=lambda: [0.0, 0.05, 0.10, 0.20])
    seeds: list[int] = field(default_factory=lambda: [0, 1, 2])
    rollouts: int = 48
    horizon: int = 80
    policy: str = "torchscript"
    modes: list[str] = field(default_factory=lambda: ["injection", "command"])
    betas: list[str] = field(default_factory=lambda: list(paper.BETA_READINGS))  # 0.85, 0.15
    noise_kind: str = "white"
    jobs: int = 2
    policy_set: str = "nominal"

    def beta(self, tag: str, noise_level: float = 0.0) -> float:
        """The beta of a reading (``noise_level`` kept for callers: one beta at every level)."""
        if tag not in paper.BETA_READINGS:
            raise ValueError(
                f"beta reading {tag!r} unknown; expected one of {', '.join(paper.BETA_READINGS)}"
            )
        return paper.BETA_READINGS[tag]

    def policy_file(self, scenario: str) -> str | None:
        """The policy file a scenario runs (None: the node's default, the nominal policy)."""
        if self.policy != "torchscript" or self.policy_set == "nominal":
            return None
        from policy_node.policies import policy_file_for

        return str(policy_file_for(self.policy_set, scenario))

    def load_policy(self, scenario: str):
        """The raw controller of a scenario under this plan (for structure and reference)."""
        from policy_node.policies import load_policy
        from quad_sim.scenarios import get_scenario

        return load_policy(self.policy, get_scenario(scenario), self.policy_file(scenario))

    def runs(self) -> list[dict[str, Any]]:
        """Every graph run: one white run and one per (mode, beta) for each (scenario, noise).
        Under the matched set, a scenario whose matched policy is the nominal one is marked
        ``same_as_nominal`` (its nominal-set run is the same graph run)."""
        out = []
        for sc in self.scenarios:
            same = self.policy_set != "nominal" and self._same_as_nominal(sc)
            base = {"scenario": sc, "policy_set": self.policy_set, "same_as_nominal": same}
            for nl in self.noise_levels:
                out.append({**base, "noise_level": nl, "mode": "injection", "beta_tag": "white", "beta": 1.0})
                for mode in self.modes:
                    for tag in self.betas:
                        out.append(
                            {**base, "noise_level": nl, "mode": mode, "beta_tag": tag, "beta": self.beta(tag)}
                        )
        return out

    def _same_as_nominal(self, scenario: str) -> bool:
        from policy_node.policies import policy_file_for

        return self.policy != "torchscript" or policy_file_for(self.policy_set, scenario) == policy_file_for(
            "nominal", scenario
        )

    def spec(self, run: dict[str, Any]) -> GraphRunSpec:
        white = run["beta_tag"] == "white"
        sup = {
            "mode": run["mode"],
            "beta": float(run["beta"]),
            "noise_kind": self.noise_kind,
            "noise_std": float(run["noise_level"]),
        }
        return GraphRunSpec(
            scenario=run["scenario"],
            seed=self.seeds[0],
            seeds=list(self.seeds),
            n_episodes=self.rollouts,
            horizon=self.horizon,
            fleet_size=len(self.seeds) * self.rollouts,
            policy_params={"policy": self.policy}
            | ({"policy_file": pf} if (pf := self.policy_file(run["scenario"])) else {}),
            suppressor=sup,
            condition="white" if white else "filtered",
        )


def run_name(run: dict[str, Any]) -> str:
    from quad_sim.scenarios import get_scenario

    matched = "_matched" if run.get("policy_set", "nominal") != "nominal" else ""
    return (
        f"{get_scenario(run['scenario']).abbrev}_n{run['noise_level']:.2f}_{run['mode']}_{run['beta_tag']}"
        + matched
    )


def reference_check(spec: GraphRunSpec, bag: Path) -> float:
    """Largest |state difference| between the bag and the fleet reference runner (inf if the
    bag lacks a rollout)."""
    from policy_node.policies import load_policy
    from quad_sim.reference import rollout_fleet
    from quad_sim.scenarios import get_scenario
    from suppressor_node.core import FleetSuppressor, config_from_params

    sc = get_scenario(spec.scenario)
    ref = rollout_fleet(
        sc,
        spec.rollouts(),
        spec.horizon,
        load_policy(spec.policy_params.get("policy", "lqr"), sc, spec.policy_params.get("policy_file")),
        FleetSuppressor(config_from_params(spec.suppressor or {})),
    )
    got = {(ep.run["seed"], ep.episode): ep.states for ep in iter_episodes(bag)}
    worst = 0.0
    for r in ref:
        x = got.get((r.seed, r.episode))
        if x is None or x.shape != r.states.shape:
            return float("inf")
        worst = max(worst, float(np.max(np.abs(x - r.states))))
    return worst


#: How often a run whose chain never answered the start-up handshake is started again.
START_UP_RETRIES = 1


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


def execute(
    plan: Any,
    out: Path,
    progress: Callable[[dict], None] | None = None,
    check_reference: bool = True,
    nominal_rows: list[dict[str, Any]] | None = None,
    name_of: Callable[[dict[str, Any]], str] | None = None,
) -> list[dict[str, Any]]:
    """Run every graph run of the plan (``plan.jobs`` at a time; a :class:`CI3Plan` or anything
    with its ``runs``/``spec``/``jobs``, named by ``name_of``), each into ``out/<name>``; a
    ``same_as_nominal`` run takes its row from ``nominal_rows`` (the nominal set's execution)
    when given, instead of running the same graph again."""
    out = Path(out)
    name_of = name_of or run_name
    reused = {r["name"]: r for r in nominal_rows or []}
    runs, results = [], []
    for r in plan.runs():
        twin = reused.get(run_name({**r, "policy_set": "nominal"})) if r["same_as_nominal"] else None
        if twin is None:
            runs.append(r)
        else:
            results.append({**twin, **r, "name": name_of(r), "reused_from": twin["name"]})

    def one(run: dict[str, Any]) -> dict[str, Any]:
        spec, name = plan.spec(run), name_of(run)
        retried: list[str] = []
        while True:
            res = run_graph(spec, out / name, timeout=120.0 + 0.05 * spec.horizon * spec.n_episodes)
            why = start_up_failure(res.exit_codes, res.logs.get("quad_sim", ""))
            if why is None or len(retried) >= START_UP_RETRIES:
                break
            retried.append(why)  # nothing was run yet: the same seeds again give the same run
            shutil.rmtree(out / name)
        row = {
            **run,
            "name": name,
            "bag": str(res.bag),
            "exit_codes": res.exit_codes,
            "wall_s": round(res.wall_s, 2),
            "domain": res.domain,
            "ok": res.ok,
            "attempts": 1 + len(retried),
        }
        if retried:
            row["retried_because"] = retried
        if not res.bag.joinpath("metadata.yaml").exists():
            row["ok"] = False
            row["error"] = f"no bag was written; see {out / name / 'logs'}"
        elif check_reference:
            row["max_abs_diff_vs_reference"] = reference_check(spec, res.bag)
            late = killed_after_the_run(res.exit_codes, res.events)
            # the kills themselves are reported as "<node> was killed by SIGKILL on stop"
            others = [
                p
                for p in res.problems
                if not any(p.startswith(f"{n} ") and p.endswith(" on stop") for n in late)
            ]
            if late and not row["ok"] and not others and row["max_abs_diff_vs_reference"] == 0:
                # the bag is complete and equal to the reference: the data stand, the stop is
                # reported (the node's stack at the SIGKILL is in its log)
                row["ok"] = True
                row["warnings"] = [
                    f"{n} did not stop within 5 s of SIGINT after the run and was SIGKILLed" for n in late
                ]
        return row

    with ThreadPoolExecutor(max_workers=max(1, plan.jobs)) as pool:
        futures = [pool.submit(one, r) for r in runs]
        for fut in as_completed(futures):
            row = fut.result()
            results.append(row)
            if progress is not None:
                progress(row)
    return sorted(results, key=lambda r: r["name"])
