"""Gymnasium environment over the project's simulator core (no second model of the physics).

Each ``reset`` starts the next training episode from the scenario's seeded initial-state box
(``quad_sim.sim_core.EpisodeSimulator``, the code the simulator node runs); ``step`` applies
one normalised rotor command for one control period. Training seeds start at
``TRAIN_SEED_BASE`` so the evaluation seeds 0, 1, 2 (those of CI-3) are never trained on.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from quad_sim import model
from quad_sim.scenarios import get_scenario
from quad_sim.sim_core import EpisodeSimulator

TRAIN_SEED_BASE = 10_000
#: Quadratic state cost weights [x, z, theta, vx, vz, omega] of the reward (quad_sim.model).
STATE_COST = np.array(model.STATE_COST)
ACTION_COST = model.ACTION_COST
#: Episodes end (terminated) when the vehicle leaves this box: |x|,|z| > 3 m or |theta| > 1.2 rad.
BOUNDS = np.array([3.0, 3.0, 1.2, 10.0, 10.0, 30.0])


class PlanarQuadHoverEnv(gym.Env):
    """Recover and hold hover at the origin; reward ``1 - dt (x'Qx + r u'u)`` per step."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self, scenario: str = "nominal_hover", horizon: int = 200, seed: int = TRAIN_SEED_BASE
    ) -> None:
        self.scenario = get_scenario(scenario)
        self.horizon = int(horizon)
        self.base_seed = int(seed)
        self.sim = EpisodeSimulator(self.scenario, self.base_seed, self.horizon, state_limit=0.0)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(6,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.episode = -1

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.sim.seed = int(seed)
            self.episode = -1
        self.episode += 1
        x = self.sim.reset(self.episode)
        return x.astype(np.float32), {}

    def step(self, action):
        u = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
        x = self.sim.apply(u)
        cost = float(STATE_COST @ (x * x) + ACTION_COST * (u @ u))
        reward = 1.0 - self.scenario.dt * cost
        terminated = bool(np.any(np.abs(x) > BOUNDS))
        truncated = self.sim.done and not terminated
        return x.astype(np.float32), reward, terminated, truncated, {}


class ObservedCommand(gym.ObservationWrapper):
    """The observation ``[x (6), y_{t-1} (2)]``: the state and the command the wrapped
    suppressor applied at the previous step (0 at an episode start), for ``ppo_filtered``;
    deployed by :class:`policy_node.memory.CommandMemoryPolicy`."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(8,), dtype=np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        last = getattr(self.env, "last", None)
        y = np.zeros(2) if last is None else last.u_app
        return np.concatenate([np.asarray(observation, dtype=float), y]).astype(np.float32)


class ObservedAppliedCommand(gym.ObservationWrapper):
    """Any Box env's observation followed by the command applied at the previous step, clipped to
    ``[low, high]`` (zeros at an episode start): what gym_sim publishes with ``observe_command``
    (:func:`gym_sim.core.observed_command`, one definition for both). The wrapped env is a
    :class:`suppressor_node.gym_wrapper.SuppressorWrapper` (its ``last.u_app``)."""

    def __init__(self, env: gym.Env, low: np.ndarray, high: np.ndarray) -> None:
        super().__init__(env)
        self.low, self.high = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
        obs = env.observation_space
        o_low = np.concatenate([np.asarray(obs.low, dtype=np.float64).ravel(), self.low])
        o_high = np.concatenate([np.asarray(obs.high, dtype=np.float64).ravel(), self.high])
        self.observation_space = gym.spaces.Box(o_low, o_high, dtype=np.float64)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        from gym_sim.core import observed_command

        last = getattr(self.env, "last", None)
        applied = np.zeros(self.low.shape) if last is None else np.clip(last.u_app, self.low, self.high)
        return observed_command(observation, applied)


class _ClipToSpace(gym.ActionWrapper):
    """Clip the action to the env's own space, the space unchanged (gymnasium's ClipAction
    declares an unbounded one): what the plant does to the command it receives."""

    def action(self, action: Any) -> np.ndarray:
        return np.clip(np.asarray(action, dtype=np.float64), self.action_space.low, self.action_space.high)


def wide_action_space(low: np.ndarray, high: np.ndarray) -> gym.spaces.Box:
    """An action space :data:`WIDE_ACTIONS` times ``[low, high]``'s half range around its centre:
    declared where SB3's clip of the agent's action to the declared space must not act."""
    centre, half = (high + low) / 2, (high - low) / 2
    lo, hi = centre - WIDE_ACTIONS * half, centre + WIDE_ACTIONS * half
    return gym.spaces.Box(lo.astype(np.float32), hi.astype(np.float32), dtype=np.float32)


class _WideActions(gym.ActionWrapper):
    """Declares :func:`wide_action_space`, so SB3's clip of the agent's action (before the env)
    does not act: the smoother then sees the policy's own output, as the deployed suppressor does."""

    def __init__(self, env: gym.Env, low: np.ndarray, high: np.ndarray) -> None:
        super().__init__(env)
        self.action_space = wide_action_space(low, high)

    def action(self, action: Any) -> np.ndarray:
        return np.asarray(action, dtype=np.float64)


#: How much wider than the env's the filter-aware training env's declared action space is.
WIDE_ACTIONS = 100.0


def filter_aware_env(env: gym.Env, beta: float) -> gym.Env:
    """A Gymnasium task with the suppressor's smoother at ``beta`` between the agent and the env
    (its output clipped to the action space, as the plant applies it) and that applied command
    observed: the training env of a filter-aware policy, deployed behind the same smoother. The
    policy's output reaches the smoother unclipped (:class:`_WideActions`), as in the graph."""
    from suppressor_node.gym_wrapper import SuppressorWrapper

    low = np.asarray(env.action_space.low, dtype=np.float64)
    high = np.asarray(env.action_space.high, dtype=np.float64)
    smoothed = SuppressorWrapper(_ClipToSpace(env), beta=beta)
    return _WideActions(ObservedAppliedCommand(smoothed, low, high), low, high)
