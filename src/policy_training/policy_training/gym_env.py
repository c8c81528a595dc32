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
