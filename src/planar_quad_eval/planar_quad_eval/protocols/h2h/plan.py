"""The head-to-head: the suppressor against training-time smoothing, through the node graph.
No rclpy, no torch.

    ros2 run planar_quad_eval h2h --out DIR [--quick]          (or run_suite --only h2h)

Every training method (``policy_training.method_table.METHODS``) x training seed x deployment
condition x scenario x injected noise level is one fleet graph run with the CI-3 rollout
protocol (3 seeds x 48 rollouts x 80 steps): the suppressor in ``command`` mode (the deployable
layer) adds white noise to the policy command and applies the condition's filter. Common random
numbers: every (seed, episode) has the same initial state and the same noise realisation under
every method and condition. Conditions (:func:`conditions`): ``none`` (beta 1, the noise passes
unfiltered), the smoother at beta 0.85, 0.5, 0.3, 0.15, and a second-order Butterworth low-pass
at the -3 dB bandwidth of beta 0.3 (:func:`suppressor_node.filters.smoother_cutoff_hz`).
Policies are the shipped ``policy_node/policies/<method>_s<seed>/`` (``train_methods``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from planar_quad_eval.graph.spec import GraphRunSpec
from policy_node.folders import TrainedPolicy, trained_root
from policy_training.method_table import METHODS
from quad_sim.scenarios import SCENARIO_KEYS
from suppressor_node.conditions import LOWPASS_BETA, SMOOTHER_BETAS, DeploymentCondition, standard_conditions

DT = 0.02


def conditions(dt: float = DT) -> dict[str, DeploymentCondition]:
    """The deployment conditions by name: unfiltered, the smoother at each of
    :data:`SMOOTHER_BETAS`, the Butterworth low-pass at the bandwidth of :data:`LOWPASS_BETA`."""
    return standard_conditions(dt, SMOOTHER_BETAS, LOWPASS_BETA)


def conditions_json(dt: float = DT) -> dict[str, dict[str, Any]]:
    """The report's form of :func:`conditions`: each one's ``beta``, ``chain`` (None: the
    smoother at beta), ``family`` and a low-pass's ``cutoff_hz``."""
    out: dict[str, dict[str, Any]] = {}
    for name, c in conditions(dt).items():
        out[name] = {"beta": c.beta, "chain": c.stages(), "family": c.family}
        if c.chain:
            out[name]["cutoff_hz"] = c.cutoff_hz(dt)
    return out


CONDITIONS = tuple(conditions())


@dataclass(frozen=True)
class H2HRun:
    """One head-to-head graph run: the policy (method, training seed), the deployment condition,
    the plant and the injected noise level."""

    method: str
    train_seed: int
    condition: str
    scenario: str
    noise_level: float

    def to_json(self) -> dict[str, Any]:
        return asdict(self) | {"same_as_nominal": False}


@dataclass
class H2HPlan:
    """What the head-to-head runs (defaults: the full protocol)."""

    methods: list[str] = field(default_factory=lambda: list(METHODS))
    train_seeds: list[int] = field(default_factory=lambda: [0, 1, 2])
    conditions: list[str] = field(default_factory=lambda: list(CONDITIONS))
    scenarios: list[str] = field(default_factory=lambda: list(SCENARIO_KEYS))
    noise_levels: list[float] = field(default_factory=lambda: [0.0, 0.1, 0.2])
    seeds: list[int] = field(default_factory=lambda: [0, 1, 2])
    rollouts: int = 48
    horizon: int = 80
    jobs: int = 2
    policy_root: str | None = None

    def __post_init__(self) -> None:
        unknown = [c for c in self.conditions if c not in CONDITIONS]
        if unknown:
            raise ValueError(f"condition(s) {unknown} unknown; expected among {', '.join(CONDITIONS)}")
        bad = [m for m in self.methods if m not in METHODS]
        if bad:
            raise ValueError(f"method(s) {bad} unknown; expected among {', '.join(METHODS)}")

    @property
    def root(self) -> Path:
        """The folder of the ``<method>_s<seed>/`` policies (default: the shipped ones)."""
        return Path(self.policy_root) if self.policy_root else trained_root()

    def policy(self, method: str, train_seed: int) -> TrainedPolicy:
        return TrainedPolicy(method, train_seed, self.root)

    def policies(self) -> list[TrainedPolicy]:
        """Every trained policy the plan runs, method by method."""
        return [self.policy(m, ts) for m in self.methods for ts in self.train_seeds]

    def runs(self) -> list[H2HRun]:
        """Every graph run, one per (method, training seed, condition, scenario, noise level)."""
        return [
            H2HRun(m, ts, c, sc, nl)
            for m in self.methods
            for ts in self.train_seeds
            for c in self.conditions
            for sc in self.scenarios
            for nl in self.noise_levels
        ]

    def spec(self, run: H2HRun) -> GraphRunSpec:
        sup = conditions()[run.condition].run_params("command", "white", run.noise_level)
        return GraphRunSpec.fleet_run(
            run.scenario,
            self.seeds,
            self.rollouts,
            self.horizon,
            policy_params=self.policy(run.method, run.train_seed).node_params(),
            suppressor=sup,
            condition=f"h2h:{run.method}_s{run.train_seed}:{run.condition}",
        )

    def name(self, run: H2HRun) -> str:
        """``<method>_s<seed>_<scen>_n<level>_<condition>``."""
        from quad_sim.scenarios import get_scenario

        return (
            f"{run.method}_s{run.train_seed}_"
            f"{get_scenario(run.scenario).abbrev}_n{run.noise_level:.2f}_{run.condition}"
        )

    def policy_problems(self) -> list[str]:
        """Why each trained policy the plan needs cannot run: each one's folder, config and
        policy file loaded now, before the first graph run (a bad one found later cost every run
        before it)."""
        from policy_node.policies import policy_from_params
        from quad_sim.scenarios import get_scenario

        problems = []
        for p in self.policies():
            try:
                policy_from_params(p.node_params(), get_scenario("nominal_hover"))
            except (OSError, ValueError) as exc:  # missing, unreadable config, refused policy file
                problems.append(str(exc))
        return problems

    def missing_policies(self) -> list[str]:
        """The trained policies the plan needs that are not there."""
        return [p.name for p in self.policies() if not p.present]


#: The quick head-to-head (tests, run_suite --quick): two methods, one training seed, three
#: conditions, one plant, noise 0.2, 2 seeds x 4 rollouts x 40 steps: 6 graph runs.
QUICK = dict(
    methods=["ppo", "ppo_filtered"],
    train_seeds=[0],
    conditions=["none", "smoother_0.3", "butterworth"],
    scenarios=["nominal_hover"],
    noise_levels=[0.2],
    seeds=[0, 1],
    rollouts=4,
    horizon=40,
)
