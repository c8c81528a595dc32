"""Episode cores of a Gymnasium plant, shared by the simulator node and the reference runner.

One :class:`EnvRollout` is one env stepping one rollout: reset with the seed of its
``(seed, episode)`` (:func:`planar_quad_common.seeding.reset_seed`), the command clipped to the
action space (what the env applies), the env's reward, its termination and truncation, and the
sensor noise on the observation it publishes (seeded per episode, its own stream). A rollout
also ends, aborted, on a non-finite observation or reward, or an observation beyond
``obs_limit``. :class:`GymEpisode` runs one at a time, :class:`GymFleet` a batch together.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gym_sim.envs import EnvSpec, describe, make_plant_env
from planar_quad_common import protocol
from planar_quad_common.seeding import STREAM_SENSOR_NOISE, episode_rng, reset_seed

#: Observation.END_* values.
END_NONE, END_TERMINATED, END_TRUNCATED, END_HORIZON, END_ABORTED = range(5)
END_NAMES = {END_TERMINATED: "terminated", END_TRUNCATED: "truncated", END_HORIZON: "horizon"}


def noise_std(value: Any, obs_dim: int) -> np.ndarray:
    """``obs_noise_std`` as one value per observation dimension: one number for all, or
    ``obs_dim`` numbers; ValueError naming the value otherwise."""
    a = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
    if a.size == 1:
        a = np.full(obs_dim, float(a[0]))
    if a.shape != (obs_dim,) or not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ValueError(
            f"obs_noise_std={np.asarray(value).tolist()!r}: expected one finite value >= 0 or "
            f"{obs_dim} (the env's observation dimension)"
        )
    return a


def _finite(values: list[float]) -> bool:
    return all(map(math.isfinite, values))


def observed_command(obs: np.ndarray, applied: np.ndarray) -> np.ndarray:
    """What a policy that observes its command sees: the env's observation, then the command the
    plant applied at the previous step (clipped to the action space; zeros at an episode start).
    The training env of filter-aware policies builds the same vector (``policy_training.gym_env``)."""
    return np.concatenate(
        [np.asarray(obs, dtype=np.float64).ravel(), np.asarray(applied, dtype=np.float64).ravel()]
    )


class EnvRollout:
    """One env and the rollout it is on: ``reset(seed, episode)``, then ``apply(u)`` per step.
    With ``observe_command`` the policy's observation ends with the last applied command
    (:func:`observed_command`); the sensor noise is on the env's part only."""

    def __init__(
        self,
        env: Any,
        spec: EnvSpec,
        horizon: int,
        std: np.ndarray,
        obs_limit: float = 0.0,
        observe_command: bool = False,
    ) -> None:
        self.env, self.spec = env, spec
        self.observe_command = bool(observe_command)
        self.last_applied = np.zeros(spec.act_dim)
        self.horizon = int(horizon)
        self.std = std
        self.noisy = bool(np.any(std > 0))
        self.obs_limit = float(obs_limit)
        self.seed, self.episode, self.step = 0, -1, 0
        self.end, self.reason = END_NONE, ""
        self.reward = 0.0
        self.ret = 0.0
        self.clipped = 0
        self.env_obs = np.zeros(spec.obs_dim)
        self.true_obs = (
            observed_command(self.env_obs, self.last_applied) if self.observe_command else self.env_obs
        )
        self.noise = np.zeros(len(self.true_obs))
        self.obs = self.true_obs

    def reset(self, seed: int, episode: int) -> np.ndarray:
        """Start ``episode`` of run ``seed``; returns what the policy sees of o_0."""
        self.seed, self.episode, self.step = int(seed), int(episode), 0
        self.end, self.reason, self.reward, self.ret, self.clipped = END_NONE, "", 0.0, 0.0, 0
        self.rng = episode_rng(self.seed, self.episode, STREAM_SENSOR_NOISE) if self.noisy else None
        obs, _ = self.env.reset(seed=reset_seed(self.seed, self.episode))
        self.last_applied = np.zeros(self.spec.act_dim)
        self._observe(obs)
        return self.obs

    def _observe(self, obs: Any) -> None:
        """``env_obs`` the env's observation; ``true_obs``/``noise``/``obs`` what is published (the
        observed command appended, noise-free, when ``observe_command``)."""
        self.env_obs = np.asarray(obs, dtype=np.float64).reshape(self.spec.obs_dim)
        noise = self.std * self.rng.standard_normal(self.spec.obs_dim) if self.rng is not None else None
        if self.observe_command:
            self.true_obs = observed_command(self.env_obs, self.last_applied)
            if noise is not None:
                noise = np.concatenate([noise, np.zeros(self.spec.act_dim)])
        else:
            self.true_obs = self.env_obs
        if noise is not None:
            self.noise = noise
            self.obs = self.true_obs + self.noise
        else:
            self.obs = self.true_obs

    def check_command(self, u: np.ndarray) -> str | None:
        """Reason a command cannot be applied (wrong length, non-finite), or None."""
        u = np.asarray(u, dtype=float)
        if u.shape != (self.spec.act_dim,):
            return (
                f"command has shape {u.shape}, expected ({self.spec.act_dim},) (the env's action dimension)"
            )
        if not _finite(u.tolist()):
            return f"command {u.tolist()} is not finite"
        return None

    def apply(self, u: np.ndarray) -> np.ndarray:
        """One env step with ``u`` clipped to the action space; returns what the policy sees."""
        if self.end != END_NONE:
            raise RuntimeError(f"episode {self.episode} is over (step {self.step})")
        reason = self.check_command(u)
        if reason is not None:
            raise ValueError(reason)
        u = np.asarray(u, dtype=float)
        applied = self.spec.clip(u)
        self.clipped += int(np.any(applied != u))
        obs, reward, terminated, truncated, _ = self.env.step(applied)
        self.last_applied = applied
        self.step += 1
        self.reward = float(reward)
        self._observe(obs)
        if not math.isfinite(self.reward):
            self.end, self.reason = END_ABORTED, f"reward {self.reward} is not finite at step {self.step}"
        elif not _finite(self.env_obs.tolist()):
            self.end, self.reason = (
                END_ABORTED,
                (f"observation became non-finite at step {self.step}: {self.env_obs.tolist()}"),
            )
        elif self.obs_limit > 0 and float(np.max(np.abs(self.env_obs))) > self.obs_limit:
            self.end, self.reason = (
                END_ABORTED,
                (
                    f"observation left the bound |o_i| <= {self.obs_limit:g} at step {self.step}: "
                    f"{np.round(self.env_obs, 4).tolist()}"
                ),
            )
        else:
            self.ret += self.reward
            if terminated:
                self.end = END_TERMINATED
            elif truncated:
                self.end = END_TRUNCATED
            elif self.step >= self.horizon:
                self.end = END_HORIZON
        return self.obs

    def abort(self, reason: str) -> None:
        self.end, self.reason = END_ABORTED, reason

    def outcome(self) -> tuple[int, str] | None:
        """``(status, reason)`` once the rollout has ended, else None."""
        if self.end == END_NONE:
            return None
        if self.end == END_ABORTED:
            return protocol.STATUS_ABORTED, self.reason
        return protocol.STATUS_COMPLETED, END_NAMES[self.end]


def _check_run(horizon: int, obs_limit: float) -> None:
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1 step, got {horizon!r}")
    if not obs_limit >= 0:
        raise ValueError(f"obs_limit must be >= 0 (0 disables the check), got {obs_limit!r}")


class GymPlantConfig:
    """What makes the plant's envs: the id, the ``gymnasium.make`` arguments, the run's horizon
    (0: the env's own time limit), the sensor noise, the observation bound and whether the policy
    observes the last applied command (a filter-aware policy's input)."""

    def __init__(
        self,
        env_id: str,
        env_kwargs: dict[str, Any] | None = None,
        horizon: int = 0,
        obs_noise_std: Any = 0.0,
        obs_limit: float = 0.0,
        observe_command: bool = False,
    ) -> None:
        self.env_id, self.env_kwargs = env_id, dict(env_kwargs or {})
        self.observe_command = bool(observe_command)
        env = make_plant_env(env_id, self.env_kwargs)
        self.spec = describe(env, env_id)
        env.close()
        limit = self.spec.max_episode_steps
        self.horizon = int(horizon) if horizon else limit
        if not self.horizon:
            raise ValueError(
                f"env_id {env_id!r} has no time limit of its own: set horizon (steps per episode)"
            )
        _check_run(self.horizon, obs_limit)
        self.std = noise_std(obs_noise_std, self.spec.obs_dim)
        self.obs_limit = float(obs_limit)

    def rollout(self) -> EnvRollout:
        """A fresh env for one rollout at a time."""
        return EnvRollout(
            make_plant_env(self.env_id, self.env_kwargs),
            self.spec,
            self.horizon,
            self.std,
            self.obs_limit,
            self.observe_command,
        )


class GymEpisode:
    """One rollout at a time on one env (the vehicle form of the node)."""

    def __init__(self, config: GymPlantConfig, seed: int) -> None:
        self.config = config
        self.seed = int(seed)
        self.horizon = config.horizon
        self.r = config.rollout()

    @property
    def episode(self) -> int:
        return self.r.episode

    @property
    def step(self) -> int:
        return self.r.step

    @property
    def state_limit(self) -> float:
        return self.r.obs_limit

    @state_limit.setter
    def state_limit(self, value: float) -> None:
        self.r.obs_limit = float(value)

    def reset(self, episode: int) -> np.ndarray:
        return self.r.reset(self.seed, episode)

    def check_command(self, u: np.ndarray) -> str | None:
        return self.r.check_command(u)

    def apply(self, u: np.ndarray) -> np.ndarray:
        return self.r.apply(u)

    def outcome(self) -> tuple[int, str] | None:
        return self.r.outcome()


class GymFleet:
    """A batch of rollouts ``(seed, episode)``, one env each, stepped together; a slot that ends
    (its env's end, a bad command, bounds) is frozen, inactive, while the others go on."""

    def __init__(self, config: GymPlantConfig) -> None:
        self.config = config
        self.horizon = config.horizon
        self.pool: list[EnvRollout] = []
        self.rs: list[EnvRollout] = []
        self.slots: list[tuple[int, int]] = []
        self.step = 0
        self.active = np.zeros(0, dtype=bool)
        #: The reward of each slot's last step (0 for a slot that did not step).
        self.rewards = np.zeros(0)
        self.obs_limit = config.obs_limit

    @property
    def state_limit(self) -> float:
        return self.obs_limit

    @state_limit.setter
    def state_limit(self, value: float) -> None:
        self.obs_limit = float(value)
        for r in self.pool:
            r.obs_limit = self.obs_limit

    def reset(self, slots: list[tuple[int, int]]) -> np.ndarray:
        """Start the rollouts ``[(seed, episode), ...]``; returns the observations ``(n, obs_dim)``."""
        if not slots:
            raise ValueError("a fleet needs at least one (seed, episode) slot")
        while len(self.pool) < len(slots):
            self.pool.append(self.config.rollout())
        self.rs = self.pool[: len(slots)]
        self.slots = [(int(s), int(e)) for s, e in slots]
        self.step = 0
        for r, (s, e) in zip(self.rs, self.slots, strict=True):
            r.obs_limit = self.obs_limit
            r.reset(s, e)
        self.active = np.ones(len(slots), dtype=bool)
        self.rewards = np.zeros(len(slots))
        return self.observations()

    def observations(self) -> np.ndarray:
        return np.stack([r.obs for r in self.rs])

    def apply(self, u: np.ndarray) -> np.ndarray:
        """One step of every active slot with its row of ``u`` ``(n, act_dim)``; a slot with an
        unusable command ends (aborted), frozen."""
        u = np.asarray(u, dtype=float)
        n, d = len(self.rs), self.config.spec.act_dim
        if u.shape != (n, d):
            raise ValueError(f"fleet command has shape {u.shape}, expected ({n}, {d})")
        self.rewards = np.zeros(n)
        for i in np.flatnonzero(self.active):
            r = self.rs[i]
            bad = r.check_command(u[i])
            if bad is not None:
                r.abort(f"refused command for step {r.step}: {bad}")
            else:
                r.apply(u[i])
                self.rewards[i] = r.reward
            if r.end != END_NONE:
                self.active[i] = False
        self.step += 1
        return self.observations()

    def abort(self, i: int, reason: str) -> None:
        self.rs[i].abort(reason)
        self.active[i] = False

    def finish(self) -> None:
        """The batch is over: every slot has ended (its env or the horizon ended it)."""

    def outcome(self, i: int) -> tuple[int, str]:
        out = self.rs[i].outcome()
        return out if out is not None else (protocol.STATUS_COMPLETED, END_NAMES[END_HORIZON])

    def initial_state(self, i: int) -> np.ndarray:
        """EpisodeInfo's initial_state: zeros (a Gymnasium plant's o_0 is its step-0 observation)."""
        return np.zeros(6)

    def steps_completed(self, i: int) -> int:
        return self.rs[i].step

    @property
    def done(self) -> bool:
        """True once no slot is active (every rollout reached its end or the horizon)."""
        return not self.active.any()
