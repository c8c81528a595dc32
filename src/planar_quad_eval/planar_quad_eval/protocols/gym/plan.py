"""What ``gym_eval`` runs: a user's policy for a Gymnasium env through the graph, without a
suppressor's filter and under each deployment condition, with no noise, action-side noise (the
suppressor's, white) and sensor noise (the simulator's). No rclpy.

Every (condition, noise) is one fleet graph run of every (seed, episode): common random numbers,
so every condition meets the same initial states and the same noise. Conditions
(:func:`conditions`): ``none`` (beta 1), the smoother at each beta, a second-order Butterworth
at the -3 dB bandwidth of :data:`LOWPASS_BETA`'s smoother, and a rate limit of
:data:`RATE_LIMIT_SHARE` of the action range per step.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

from planar_quad_eval.graph.spec import GraphRunSpec
from suppressor_node.conditions import LOWPASS_BETA, SMOOTHER_BETAS, DeploymentCondition, standard_conditions

#: The rate limit's largest change per step, as a share of each axis's action range.
RATE_LIMIT_SHARE = 0.1
#: The noise settings of every condition: none, action-side (the suppressor's) and sensor-side.
NOISES = ("none", "action", "sensor")


def rate_limit(low: tuple[float, ...], high: tuple[float, ...], dt: float, share: float = RATE_LIMIT_SHARE):
    """A rate limit of ``share`` of each axis's range per step of ``dt``."""
    rates = [round(share * (h - lo) / dt, 9) for lo, h in zip(low, high, strict=True)]
    stages = [{"type": "rate_limit", "max_increase": rates, "max_decrease": rates}]
    return DeploymentCondition("rate_limit", "rate_limit", 1.0, json.dumps(stages))


def conditions(
    dt: float, low: tuple[float, ...], high: tuple[float, ...], betas: tuple[float, ...] = SMOOTHER_BETAS
) -> dict[str, DeploymentCondition]:
    """The deployment conditions by name for an env of control period ``dt`` and action bounds:
    the protocols' standard ones and the rate limit."""
    return {**standard_conditions(dt, betas, LOWPASS_BETA), "rate_limit": rate_limit(low, high, dt)}


@dataclass(frozen=True)
class GymRun:
    """One graph run: a deployment condition under one noise setting."""

    condition: str
    noise: str

    def to_json(self) -> dict[str, Any]:
        return {"condition": self.condition, "noise": self.noise}


@dataclass
class GymPlan:
    """The runs of one policy on one env (see the module docstring)."""

    env_id: str
    policy_file: str
    policy_format: str = "sb3"
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    obs_norm_file: str = ""
    seeds: list[int] = field(default_factory=lambda: [0, 1, 2])
    episodes: int = 10
    #: Steps per episode at most (0: the env's own time limit).
    horizon: int = 0
    #: Std of the action-side white noise, as a share of each axis's half range (the env's units).
    action_noise: float = 0.1
    #: Std of the sensor noise on every observation value.
    sensor_noise: float = 0.05
    betas: tuple[float, ...] = SMOOTHER_BETAS
    noises: tuple[str, ...] = NOISES
    jobs: int = 2
    #: The policy observes the command applied at the previous step (a filter-aware policy): the
    #: plant appends it and the policy node expects it.
    observe_command: bool = False
    #: The env's control period and action bounds (filled from the env by :func:`make_plan`).
    dt: float = 0.0
    low: tuple[float, ...] = ()
    high: tuple[float, ...] = ()

    def conditions(self) -> dict[str, DeploymentCondition]:
        return conditions(self.dt, self.low, self.high, tuple(self.betas))

    def runs(self) -> list[GymRun]:
        return [GymRun(c, n) for n in self.noises for c in self.conditions()]

    def name(self, run: GymRun) -> str:
        return f"{run.condition}__{run.noise}"

    def policy_params(self) -> dict[str, Any]:
        params: dict[str, Any] = {"policy": self.policy_format, "policy_file": self.policy_file}
        params |= {"observe_command": True} if self.observe_command else {}
        return params | ({"obs_norm_file": self.obs_norm_file} if self.obs_norm_file else {})

    def noise_std(self) -> float:
        """The action noise's std in the env's units: :attr:`action_noise` of the mean half range
        (the suppressor draws one std for every axis)."""
        half = [(h - lo) / 2 for lo, h in zip(self.low, self.high, strict=True)]
        return float(self.action_noise * sum(half) / len(half))

    def spec(self, run: GymRun) -> GraphRunSpec:
        cond = self.conditions()[run.condition]
        std = self.noise_std() if run.noise == "action" else 0.0
        sup = cond.run_params("command", "white" if std else "none", std)
        sim: dict[str, Any] = {"obs_noise_std": [float(self.sensor_noise)]} if run.noise == "sensor" else {}
        sim |= {"observe_command": True} if self.observe_command else {}
        return GraphRunSpec.fleet_run(
            self.env_id,
            list(self.seeds),
            self.episodes,
            self.horizon,
            env_id=self.env_id,
            env_kwargs=dict(self.env_kwargs),
            policy_params=self.policy_params(),
            suppressor=sup,
            sim_params=sim,
            condition=f"{run.condition}/{run.noise}",
            cmd_timeout=10.0,
        )


def make_plan(**fields: Any) -> GymPlan:
    """A :class:`GymPlan` with the env's period and action bounds read from the env (ValueError
    naming an env that cannot be a plant)."""
    from gym_sim.envs import describe, make_plant_env

    env_id, kwargs = fields["env_id"], fields.get("env_kwargs") or {}
    env = make_plant_env(env_id, kwargs)
    spec = describe(env, env_id)
    env.close()
    return GymPlan(**fields, dt=spec.dt, low=spec.action_low, high=spec.action_high)
