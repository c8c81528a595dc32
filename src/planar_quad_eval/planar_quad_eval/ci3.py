"""CI-3 (paper Sec. IV): white vs filtered source noise on the planar quadrotor, through the node
graph. No rclpy: graph runs are processes started with ``ros2 run`` (:mod:`graph_run`).

One graph run per (scenario, noise level, condition), on graph workers that each keep their
node processes and ``ROS_DOMAIN_ID`` from run to run (:mod:`backends`), in fleet mode (all
seeds x rollouts of the run in one batch per message), its bag kept. The conditions share
the raw controller (the trained policy) and, through the seeding convention, the initial
states and the source-noise realisation of every (seed, episode):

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

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from planar_quad_eval import paper
from planar_quad_eval.backends import LocalBackend
from planar_quad_eval.graph_run import GraphRunSpec
from planar_quad_eval.runs import RunTask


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
        return GraphRunSpec.fleet_run(
            run["scenario"],
            self.seeds,
            self.rollouts,
            self.horizon,
            policy_params={"policy": self.policy}
            | ({"policy_file": pf} if (pf := self.policy_file(run["scenario"])) else {}),
            suppressor=sup,
            condition="white" if white else "filtered",
        )


def execute_with_bar(
    plan: Any, out: Path, desc: str, total: int | None = None, **kwargs: Any
) -> tuple[list[dict[str, Any]], float]:
    """:func:`execute` (``kwargs``: its keywords) with a progress bar named ``desc`` (``total``:
    the runs to expect, default all of the plan's); (the rows, the graph runs' wall seconds)."""
    from tqdm import tqdm

    bar = tqdm(total=len(plan.runs()) if total is None else total, desc=desc, unit="run")

    def progress(row: dict) -> None:
        bar.set_postfix_str(f"{row['name']} {'ok' if row['ok'] else 'FAILED'}")
        bar.update(1)

    t0 = time.monotonic()
    try:
        rows = execute(plan, out, progress, **kwargs)
    finally:
        bar.close()
    return rows, time.monotonic() - t0


def failed_or_differing(rows: list[dict[str, Any]]) -> list[str]:
    """The runs that failed or whose bag differs from the in-process reference (> 1e-12)."""
    return [r["name"] for r in rows if not r["ok"] or (r.get("max_abs_diff_vs_reference") or 0) > 1e-12]


def run_name(run: dict[str, Any]) -> str:
    from quad_sim.scenarios import get_scenario

    matched = "_matched" if run.get("policy_set", "nominal") != "nominal" else ""
    return (
        f"{get_scenario(run['scenario']).abbrev}_n{run['noise_level']:.2f}_{run['mode']}_{run['beta_tag']}"
        + matched
    )


def execute(
    plan: Any,
    out: Path,
    progress: Callable[[dict], None] | None = None,
    check_reference: bool = True,
    nominal_rows: list[dict[str, Any]] | None = None,
    name_of: Callable[[dict[str, Any]], str] | None = None,
    backend: Any = None,
) -> list[dict[str, Any]]:
    """Run every graph run of the plan (a :class:`CI3Plan` or anything with its
    ``runs``/``spec``/``jobs``, named by ``name_of``), each into ``out/<name>``, on ``backend``
    (default: ``plan.jobs`` graph workers on this machine); a ``same_as_nominal`` run takes its
    row from ``nominal_rows`` (the nominal set's execution) when given, instead of running the
    same graph again."""
    out = Path(out)
    name_of = name_of or run_name
    reused = {r["name"]: r for r in nominal_rows or []}
    tasks, results = [], []
    for r in plan.runs():
        twin = reused.get(run_name({**r, "policy_set": "nominal"})) if r["same_as_nominal"] else None
        if twin is None:
            tasks.append(RunTask(r, plan.spec(r), name_of(r), str(out), check_reference))
        else:
            results.append({**twin, **r, "name": name_of(r), "reused_from": twin["name"]})
    own = backend is None
    backend = backend or LocalBackend(max(1, plan.jobs), out / "workers")
    try:
        results += backend.run_all(tasks, progress)
    finally:
        if own:
            backend.close()
    return sorted(results, key=lambda r: r["name"])
