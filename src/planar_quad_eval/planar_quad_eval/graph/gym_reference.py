"""A Gymnasium plant's graph run against its in-process reference (:mod:`gym_sim.reference`):
the same observations, commands and rewards, compared rollout by rollout. No rclpy."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from planar_quad_eval.graph.spec import GraphRunSpec


def plant_config(spec: GraphRunSpec):
    """The :class:`gym_sim.core.GymPlantConfig` of a run (its simulator's parameters)."""
    from gym_sim.core import GymPlantConfig

    p = spec.sim_params
    return GymPlantConfig(
        spec.env_id,
        spec.env_kwargs,
        spec.horizon,
        list(p.get("obs_noise_std") or [0.0]),
        float(p.get("state_limit", 0.0)),
        bool(p.get("observe_command", False)),
    )


def gym_reference_rollouts(spec: GraphRunSpec) -> list[Any]:
    """The run's rollouts by the in-process reference runner, in the run's timing form."""
    from gym_sim.reference import run_reference
    from planar_quad_common.rollouts import fleet_slots
    from policy_node.gym_node import gym_policy_from_params
    from suppressor_node.core import FleetSuppressor, Suppressor, config_from_params

    config = plant_config(spec)
    kwargs = json.dumps(spec.env_kwargs)
    policy = gym_policy_from_params({**spec.policy_params, "env_id": spec.env_id, "env_kwargs": kwargs})
    first = int(spec.sim_params.get("first_episode", 0))
    episodes = range(first, first + spec.n_episodes)
    cfg = None if spec.suppressor is None else config_from_params(spec.suppressor, config.spec.act_dim)
    if spec.fleet_size == 0:
        path = None if cfg is None else Suppressor(cfg)
        return run_reference(config, [(spec.seed, e) for e in episodes], policy.batch, path, fleet=False)
    out = []
    for batch in fleet_slots(list(spec.seeds or [spec.seed]), episodes, spec.fleet_size):
        path = None if cfg is None else FleetSuppressor(cfg)
        out += run_reference(config, batch, policy.batch, path, fleet=True)
    return out


#: What a graph run and its reference are compared on.
COMPARED = ("observations", "u_pi", "u_app", "rewards")


def gym_differences(bag: Path | str, ref: list[Any]) -> dict[str, float]:
    """Largest |difference| per compared array between the bag and rollouts ``ref`` (inf where
    the bag lacks a rollout or a step of one)."""
    from analyzer_node.gym_bags import read_gym_bag

    got = {(e.seed, e.episode): e for e in read_gym_bag(bag)[0]}
    worst = dict.fromkeys(COMPARED, 0.0)
    for r in ref:
        e = got.get((r.seed, r.episode))
        for what in COMPARED:
            a, b = (None if e is None else getattr(e, what)), getattr(r, what)
            if a is None or a.shape != b.shape:
                worst[what] = float("inf")
            elif a.size:
                d = np.abs(a - b)
                d[np.isnan(a) & np.isnan(b)] = 0.0  # the same NaN (an env's) on both sides
                worst[what] = max(worst[what], float(np.max(np.where(np.isnan(d), np.inf, d))))
    return worst


def gym_reference_check(spec: GraphRunSpec, bag: Path) -> float:
    """Largest |difference| of any compared array between the bag and the reference runner."""
    return max(gym_differences(bag, gym_reference_rollouts(spec)).values())
