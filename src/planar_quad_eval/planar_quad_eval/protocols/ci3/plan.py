"""CI-3 (paper Sec. IV): white vs filtered source noise on the planar quadrotor, through the node
graph. No rclpy: graph runs are processes started with ``ros2 run`` (:mod:`planar_quad_eval.graph`).

One graph run per (scenario, noise level, condition), on graph workers that each keep their
node processes and ``ROS_DOMAIN_ID`` from run to run (:mod:`planar_quad_eval.graph.backends`),
in fleet mode (all seeds x rollouts of the run in one batch per message), its bag kept. The conditions share
the raw controller (the trained policy) and, through the seeding convention, the initial
states and the source-noise realisation of every (seed, episode):

- ``white``: beta = 1 (the unsuppressed path; identical in both suppressor modes);
- ``injection`` at one fixed beta per reading of the paper's 0.85 (``paper.BETA_READINGS``:
  ``stated`` 0.85, ``retention`` 0.15), the same at every noise level;
- ``command`` at the same betas (the deployable layer, a filter state inside the loop).

A plan runs one policy set (``policy_node.policies.POLICY_SETS``): ``nominal`` (the policy
trained on nominal hover drives every plant) or ``matched`` (each plant its own policy, payload
mismatch the nominal one).

Everything reported is computed from the bags alone (:mod:`planar_quad_eval.protocols.ci3.summary`);
every run is also checked against the in-process fleet reference runner (same cores, no ROS).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from planar_quad_eval import paper
from planar_quad_eval.graph.spec import GraphRunSpec
from quad_sim.scenarios import SCENARIO_KEYS
from suppressor_node.conditions import DeploymentCondition


@dataclass(frozen=True)
class CI3Run:
    """One CI-3 graph run: the plant, the policy set, the noise level and the condition (``mode``
    and the beta reading ``beta_tag``, ``white`` for the unsuppressed path)."""

    scenario: str
    policy_set: str
    same_as_nominal: bool
    noise_level: float
    mode: str
    beta_tag: str
    beta: float

    @property
    def condition(self) -> DeploymentCondition:
        if self.beta_tag == "white":
            return DeploymentCondition.unfiltered("white", "white")
        return DeploymentCondition.smoother(self.beta, self.beta_tag)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class CI3Plan:
    """What CI-3 runs (the defaults are the paper's protocol)."""

    scenarios: list[str] = field(default_factory=lambda: list(SCENARIO_KEYS))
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

    def runs(self) -> list[CI3Run]:
        """Every graph run: one white run and one per (mode, beta) for each (scenario, noise).
        Under the matched set, a scenario whose matched policy is the nominal one is marked
        ``same_as_nominal`` (its nominal-set run is the same graph run)."""
        out = []
        for sc in self.scenarios:
            same = self.policy_set != "nominal" and self._same_as_nominal(sc)
            for nl in self.noise_levels:
                out.append(CI3Run(sc, self.policy_set, same, nl, "injection", "white", 1.0))
                for mode in self.modes:
                    for tag in self.betas:
                        out.append(CI3Run(sc, self.policy_set, same, nl, mode, tag, self.beta(tag)))
        return out

    def _same_as_nominal(self, scenario: str) -> bool:
        from policy_node.policies import policy_file_for

        return self.policy != "torchscript" or policy_file_for(self.policy_set, scenario) == policy_file_for(
            "nominal", scenario
        )

    def spec(self, run: CI3Run) -> GraphRunSpec:
        sup = run.condition.run_params(run.mode, self.noise_kind, run.noise_level)
        return GraphRunSpec.fleet_run(
            run.scenario,
            self.seeds,
            self.rollouts,
            self.horizon,
            policy_params={"policy": self.policy}
            | ({"policy_file": pf} if (pf := self.policy_file(run.scenario)) else {}),
            suppressor=sup,
            condition="white" if run.beta_tag == "white" else "filtered",
        )

    def name(self, run: CI3Run) -> str:
        """``<scen>_n<level>_<mode>_<beta tag>`` (``_matched`` under the matched set)."""
        return run_name(run.scenario, run.noise_level, run.mode, run.beta_tag, run.policy_set)


def run_name(scenario: str, noise_level: float, mode: str, tag: str, policy_set: str = "nominal") -> str:
    """A CI-3 run's folder name."""
    from quad_sim.scenarios import get_scenario

    matched = "_matched" if policy_set != "nominal" else ""
    return f"{get_scenario(scenario).abbrev}_n{noise_level:.2f}_{mode}_{tag}" + matched
