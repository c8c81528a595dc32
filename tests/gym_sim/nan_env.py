"""A test env that turns its observation or its reward into NaN at a chosen step, registered as
``NanEnv-v0`` on import (``gymnasium.make("nan_env:NanEnv-v0", nan_at=..., what=...)``)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class NanEnv(gym.Env):
    """x_{t+1} = 0.9 x_t + u; reward -x^2; NaN in ``what`` (observation or reward) at ``nan_at``."""

    def __init__(self, nan_at: int = 5, what: str = "observation") -> None:
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float64)
        self.nan_at, self.what = int(nan_at), what
        self.dt = 0.1

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        self.x = self.np_random.uniform(-1, 1, size=2)
        return self.x.copy(), {}

    def step(self, action):
        self.t += 1
        self.x = 0.9 * self.x + float(np.asarray(action)[0])
        obs, reward = self.x.copy(), float(-(self.x @ self.x))
        if self.t == self.nan_at:
            if self.what == "observation":
                obs[1] = np.nan
            else:
                reward = float("nan")
        return obs, reward, False, False, {}


if "NanEnv-v0" not in gym.registry:
    gym.register("NanEnv-v0", entry_point=NanEnv, max_episode_steps=20)
