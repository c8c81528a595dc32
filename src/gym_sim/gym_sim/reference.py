"""Reference runner of a Gymnasium plant: the graph's rollouts computed in one process with the
same cores, no ROS. Every graph run of the plant must equal it (the same observations, actions
and rewards, bit for bit: MuJoCo and Box2D steps are deterministic).

The policy is any ``batch(obs (N, obs_dim)) -> (N, act_dim)`` (the policy node's
:class:`policy_node.gym_policy.GymPolicy`); what sits between it and the plant is the
suppressor's core, exactly where the suppressor node sits: one rollout at a time
(:func:`rollout`, the graph's vehicle form) or a batch (:func:`rollout_fleet`, its fleet form:
one batched policy evaluation of the active slots and one step of every env per step).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gym_sim.core import END_NAMES, GymEpisode, GymFleet, GymPlantConfig
from planar_quad_common.rollouts import FleetInputPath, InputPath

Batch = Callable[[np.ndarray], np.ndarray]


@dataclass
class GymRollout:
    """One episode: observations o_0..o_n as the policy saw them (n+1, obs_dim), the env's own
    (without sensor noise), the policy's and the applied commands (n, act_dim), the rewards (n,)."""

    env_id: str
    seed: int
    episode: int
    observations: np.ndarray
    true_observations: np.ndarray
    u_pi: np.ndarray
    u_app: np.ndarray
    rewards: np.ndarray
    status: str = "completed"
    #: terminated, truncated or horizon; the abort's reason otherwise.
    reason: str = ""
    extra: dict = field(default_factory=dict)

    @property
    def episode_return(self) -> float:
        return float(np.sum(self.rewards))


def _status(out: tuple[int, str] | None) -> tuple[str, str]:
    from planar_quad_common import protocol

    if out is None:
        return "completed", END_NAMES[3]
    return protocol.STATUS_NAMES[out[0]], out[1]


def rollout(
    config: GymPlantConfig, seed: int, episode: int, policy: Batch, input_path: InputPath | None = None
) -> GymRollout:
    """One episode in process, exactly as the lockstep graph runs it."""
    sim = GymEpisode(config, seed)
    obs = [sim.reset(episode).copy()]
    true = [sim.r.true_obs.copy()]
    if input_path is not None:
        input_path.reset(episode)
    u_pis, u_apps, rewards = [], [], []
    while sim.outcome() is None:
        u_pi = np.asarray(policy(obs[-1][None, :]), dtype=float)[0]
        u_app = u_pi if input_path is None else np.asarray(input_path(u_pi, episode, sim.step), dtype=float)
        if sim.check_command(u_app) is not None:
            sim.r.abort(f"refused command for step {sim.step}: {sim.check_command(u_app)}")
            break
        u_pis.append(u_pi)
        u_apps.append(u_app)
        obs.append(sim.apply(u_app).copy())
        true.append(sim.r.true_obs.copy())
        rewards.append(sim.r.reward)
    status, reason = _status(sim.outcome())
    return _record(config, seed, episode, obs, true, u_pis, u_apps, rewards, status, reason)


def _record(
    config: GymPlantConfig, seed: int, episode: int, obs, true, u_pis, u_apps, rewards, status, reason
):
    d = config.spec.act_dim
    return GymRollout(
        env_id=config.env_id,
        seed=int(seed),
        episode=int(episode),
        observations=np.asarray(obs),
        true_observations=np.asarray(true),
        u_pi=np.asarray(u_pis).reshape(-1, d),
        u_app=np.asarray(u_apps).reshape(-1, d),
        rewards=np.asarray(rewards, dtype=float),
        status=status,
        reason=reason,
    )


def rollout_fleet(
    config: GymPlantConfig,
    slots: list[tuple[int, int]],
    policy: Batch,
    input_path: FleetInputPath | None = None,
) -> list[GymRollout]:
    """One batch of rollouts ``[(seed, episode), ...]`` in process, exactly as the graph's fleet
    mode runs them (the policy on the active slots, 0 for the ended ones)."""
    sim = GymFleet(config)
    obs = [sim.reset(slots)]
    true = [np.stack([r.true_obs for r in sim.rs])]
    if input_path is not None:
        input_path.reset(sim.slots)
    d = config.spec.act_dim
    u_pis, u_apps, rewards = [], [], []
    while not sim.done:
        u_pi = np.zeros((len(sim.slots), d))
        active = sim.active.copy()
        u_pi[active] = np.asarray(policy(obs[-1][active]), dtype=float).reshape(-1, d)
        u_app = u_pi if input_path is None else np.asarray(input_path(u_pi, sim.step), dtype=float)
        u_pis.append(u_pi)
        u_apps.append(u_app)
        obs.append(sim.apply(u_app))
        true.append(np.stack([r.true_obs for r in sim.rs]))
        rewards.append(sim.rewards.copy())
    o, t, up, ua, rw = (np.asarray(a) for a in (obs, true, u_pis, u_apps, rewards))
    out = []
    for i, (seed, episode) in enumerate(sim.slots):
        n = sim.steps_completed(i)
        status, reason = _status(sim.outcome(i))
        out.append(
            _record(
                config,
                seed,
                episode,
                o[: n + 1, i],
                t[: n + 1, i],
                up[:n, i],
                ua[:n, i],
                rw[:n, i],
                status,
                reason,
            )
        )
    return out


def run_reference(
    config: GymPlantConfig,
    slots: list[tuple[int, int]],
    policy: Batch,
    input_path: Any = None,
    fleet: bool = True,
) -> list[GymRollout]:
    """Every rollout of ``slots``: as one fleet batch, or one at a time (``input_path`` of the
    matching form: a FleetSuppressor or a Suppressor)."""
    if fleet:
        return rollout_fleet(config, slots, policy, input_path)
    return [rollout(config, s, e, policy, input_path) for s, e in slots]
