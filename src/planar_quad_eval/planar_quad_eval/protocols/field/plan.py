"""What ``field_eval`` runs: every trained policy of a Gymnasium task (method x training seed,
the field benchmark's folders) under the deployment conditions of ``gym_eval``, with no noise,
action-side noise and sensor noise, each on the same fixed evaluation episodes. No rclpy.

One graph run per (policy, condition, noise) of :attr:`FieldPlan.episodes` episodes of each
evaluation seed (one by default: 10 fixed episodes): every method, seed and condition meets the
same initial states and, under noise, the same noise (common random numbers), so differences
pair by episode and by seed.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from functools import cached_property
from pathlib import Path
from typing import Any

from planar_quad_eval.graph.spec import GraphRunSpec
from planar_quad_eval.protocols.gym.plan import GymPlan, GymRun, make_plan
from suppressor_node.conditions import DeploymentCondition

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
    """The runs of every policy of one task (see the module docstring): ``settings`` is every
    run's ``gym_eval`` plan (its env, episodes, noise, conditions), each policy's file and
    ``observe_command`` put in per policy."""

    policies: list[FieldPolicy]
    settings: GymPlan

    @property
    def env_id(self) -> str:
        return self.settings.env_id

    @property
    def noises(self) -> tuple[str, ...]:
        return tuple(self.settings.noises)

    @property
    def low(self) -> tuple[float, ...]:
        return self.settings.low

    @property
    def high(self) -> tuple[float, ...]:
        return self.settings.high

    @property
    def jobs(self) -> int:
        return self.settings.jobs

    @property
    def methods(self) -> list[str]:
        return list(dict.fromkeys(p.method for p in self.policies))

    def conditions(self) -> dict[str, DeploymentCondition]:
        return self.settings.conditions()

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
        return {
            (p.method, p.seed): replace(self.settings, policy_file=p.file, observe_command=p.observe_command)
            for p in self.policies
        }

    def gym_plan(self, method: str, seed: int) -> GymPlan:
        return self._gym[(method, seed)]

    def noise_std(self) -> float:
        return self.settings.noise_std()

    def spec(self, run: FieldRun) -> GraphRunSpec:
        return self.gym_plan(run.method, run.seed).spec(GymRun(run.condition, run.noise))

    def to_json(self) -> dict[str, Any]:
        out = asdict(self.settings)
        for k in ("policy_file", "policy_format", "obs_norm_file", "observe_command"):
            out.pop(k)
        return {**out, "eval_seeds": out.pop("seeds"), "policies": [asdict(p) for p in self.policies]}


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


def make_field_plan(policies: list[FieldPolicy], **settings: Any) -> FieldPlan:
    """A :class:`FieldPlan` of ``policies``; ``settings`` are a :class:`GymPlan`'s (``eval_seeds``
    its ``seeds``), the env's period and action bounds read from the env."""
    if "eval_seeds" in settings:
        settings["seeds"] = list(settings.pop("eval_seeds"))
    settings.setdefault("seeds", list(EVAL_SEEDS))
    return FieldPlan(policies, make_plan(policy_file="", **settings))
