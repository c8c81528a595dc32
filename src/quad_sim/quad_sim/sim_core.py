"""Episode core of the simulator, shared by the ROS node and the in-process reference runner.

Holds one vehicle's state through an episode: reset to the seeded initial state, apply one
command per step (RK4 over the control period), and say when the episode is over.
"""

from __future__ import annotations

import numpy as np

from quad_sim.model import ACTION_DIM, rk4_step
from quad_sim.scenarios import Scenario


class EpisodeSimulator:
    """One vehicle, one episode at a time: ``reset(episode)``, then ``apply(u)`` per step."""

    def __init__(self, scenario: Scenario, seed: int, horizon: int, state_limit: float = 100.0) -> None:
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1 step, got {horizon!r}")
        if not state_limit >= 0:
            raise ValueError(f"state_limit must be >= 0 (0 disables the check), got {state_limit!r}")
        self.scenario = scenario
        self.seed = int(seed)
        self.horizon = int(horizon)
        self.state_limit = float(state_limit)
        self.episode = -1
        self.step = 0
        self.state = np.zeros(6)

    def reset(self, episode: int) -> np.ndarray:
        """Start ``episode`` from its seeded initial state; returns a copy of x_0."""
        self.episode = int(episode)
        self.step = 0
        self.state = self.scenario.initial_state(self.seed, self.episode)
        return self.state.copy()

    @staticmethod
    def check_command(u: np.ndarray) -> str | None:
        """Reason a command cannot be applied (wrong length, non-finite), or None."""
        u = np.asarray(u, dtype=float)
        if u.shape != (ACTION_DIM,):
            return f"command has shape {u.shape}, expected ({ACTION_DIM},)"
        if not np.all(np.isfinite(u)):
            return f"command {u.tolist()} is not finite"
        return None

    def apply(self, u: np.ndarray) -> np.ndarray:
        """Integrate one control period with ``u`` held; returns a copy of x_{k+1}."""
        if self.done:
            raise RuntimeError(f"episode {self.episode} is over (step {self.step} of {self.horizon})")
        reason = self.check_command(u)
        if reason is not None:
            raise ValueError(reason)
        self.state = rk4_step(self.state, np.asarray(u, dtype=float), self.scenario.plant, self.scenario.dt)
        self.step += 1
        return self.state.copy()

    @property
    def done(self) -> bool:
        """True once ``horizon`` commands have been applied."""
        return self.step >= self.horizon

    def out_of_bounds(self) -> str | None:
        """Reason the state is unusable (non-finite, or beyond ``state_limit``), or None."""
        if not np.all(np.isfinite(self.state)):
            return f"state became non-finite at step {self.step}: {self.state.tolist()}"
        if self.state_limit > 0 and np.max(np.abs(self.state)) > self.state_limit:
            return (
                f"state left the bound |x_i| <= {self.state_limit:g} at step {self.step}: "
                f"{np.round(self.state, 4).tolist()}"
            )
        return None


def sim_time(episode: int, step: int, horizon: int, dt: float) -> float:
    """Simulation time [s] of state ``step`` of ``episode``: episodes follow each other, one
    period apart, so every (episode, step) has its own stamp."""
    return (episode * (horizon + 1) + step) * dt
