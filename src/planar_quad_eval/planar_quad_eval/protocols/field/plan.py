"""What ``field_eval`` runs: every trained policy of a Gymnasium task (method x training seed,
the field benchmark's folders) under the deployment conditions of ``gym_eval``, with no noise,
action-side noise and sensor noise, each on the same fixed evaluation episodes. No rclpy.

One graph run per (policy, condition, noise) of :attr:`FieldPlan.episodes` episodes of each
evaluation seed (one by default: 10 fixed episodes): every method, seed and condition meets the
same initial states and, under noise, the same noise (common random numbers), so differences
pair by episode and by seed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from planar_quad_eval.graph.spec import GraphRunSpec
from planar_quad_eval.protocols.gym.plan import NOISES, GymPlan, GymRun, conditions, make_plan
from suppressor_node.conditions import SMOOTHER_BETAS, DeploymentCondition

#: The evaluation seeds of every run: their episodes' reset seeds are ``reset_seed(seed, k)``.
EVAL_SEEDS = (0,)


@dataclass(frozen=True)
class FieldPolicy:
    """One trained policy: its method, training seed and SB3 file."""

    method: str
    seed: int
    file: str
    #: A filter-aware policy: it observes the command applied at the previous step.
    observe_command: bool = False

    @property
    def name(self) -> str:
        return f"{self.method}_s{self.seed}"


@dataclass(frozen=True)
class FieldRun:
    """One graph run: a policy under a deployment condition and a noise setting."""

    method: str
    seed: int
    condition: str
    noise: str

    def to_json(self) -> dict[str, Any]:
        return {"method": self.method, "seed": self.seed, "condition": self.condition, "noise": self.noise}


@dataclass
class FieldPlan:
    """The runs of every policy of one task (see the module docstring)."""

    env_id: str
    policies: list[FieldPolicy]
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    eval_seeds: list[int] = field(default_factory=lambda: list(EVAL_SEEDS))
    episodes: int = 10
    horizon: int = 0
    action_noise: float = 0.1
    sensor_noise: float = 0.05
    betas: tuple[float, ...] = SMOOTHER_BETAS
    noises: tuple[str, ...] = NOISES
    jobs: int = 2
    dt: float = 0.0
    low: tuple[float, ...] = ()
    high: tuple[float, ...] = ()

    def conditions(self) -> dict[str, DeploymentCondition]:
        return conditions(self.dt, self.low, self.high, tuple(self.betas))

    @property
    def methods(self) -> list[str]:
        return list(dict.fromkeys(p.method for p in self.policies))

    def runs(self) -> list[FieldRun]:
        return [
            FieldRun(p.method, p.seed, c, n)
            for n in self.noises
            for c in self.conditions()
            for p in self.policies
        ]

    def name(self, run: FieldRun) -> str:
        return f"{run.method}_s{run.seed}__{run.condition}__{run.noise}"

    @cached_property
    def _gym(self) -> dict[tuple[str, int], GymPlan]:
        """One ``gym_eval`` plan per policy: the run settings are that protocol's own."""
        return {
            (p.method, p.seed): GymPlan(
                env_id=self.env_id,
                policy_file=p.file,
                env_kwargs=dict(self.env_kwargs),
                seeds=list(self.eval_seeds),
                episodes=self.episodes,
                horizon=self.horizon,
                action_noise=self.action_noise,
                sensor_noise=self.sensor_noise,
                betas=tuple(self.betas),
                noises=tuple(self.noises),
                jobs=self.jobs,
                dt=self.dt,
                low=self.low,
                high=self.high,
                observe_command=p.observe_command,
            )
            for p in self.policies
        }

    def gym_plan(self, method: str, seed: int) -> GymPlan:
        return self._gym[(method, seed)]

    def noise_std(self) -> float:
        return self.gym_plan(self.policies[0].method, self.policies[0].seed).noise_std()

    def spec(self, run: FieldRun) -> GraphRunSpec:
        return self.gym_plan(run.method, run.seed).spec(GymRun(run.condition, run.noise))

    def to_json(self) -> dict[str, Any]:
        keys = ("env_id", "env_kwargs", "eval_seeds", "episodes", "horizon", "action_noise", "sensor_noise")
        out: dict[str, Any] = {k: getattr(self, k) for k in keys}
        return out | {
            "policies": [p.__dict__ for p in self.policies],
            "betas": list(self.betas),
            "noises": list(self.noises),
            "dt": self.dt,
            "low": list(self.low),
            "high": list(self.high),
        }


def find_policies(root: Path, methods: list[str] | None, seeds: list[int] | None) -> list[FieldPolicy]:
    """The complete policy folders ``root/<method>_s<seed>/`` (policy.zip and config.json), in
    method then seed order; ``methods``/``seeds`` keep only those (None: all found)."""
    from policy_node.folders import TASK_FILES, incomplete, read_config

    found = []
    for folder in sorted(Path(root).glob("*_s*")):
        method, _, seed = folder.name.rpartition("_s")
        if not seed.isdigit() or incomplete(folder, TASK_FILES):
            continue
        if (methods is None or method in methods) and (seeds is None or int(seed) in seeds):
            observe = bool(read_config(folder).get("policy_params", {}).get("observe_command", False))
            found.append(FieldPolicy(method, int(seed), str((folder / "policy.zip").resolve()), observe))
    order = {m: i for i, m in enumerate(methods or [])}
    return sorted(found, key=lambda p: (order.get(p.method, len(order)), p.method != "ppo", p.method, p.seed))


def make_field_plan(**fields: Any) -> FieldPlan:
    """A :class:`FieldPlan` with the env's period and action bounds read from the env."""
    probe = make_plan(env_id=fields["env_id"], env_kwargs=fields.get("env_kwargs") or {}, policy_file="")
    return FieldPlan(**fields, dt=probe.dt, low=probe.low, high=probe.high)
