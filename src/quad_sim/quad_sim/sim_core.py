"""Episode core of the simulator, shared by the ROS node and the in-process reference runner.

Holds one vehicle's state through an episode: reset to the seeded initial state, apply one
command per step (RK4 over the control period), and say when the episode is over.
"""

from __future__ import annotations

import math

import numpy as np

from planar_quad_common import protocol
from planar_quad_common.rollouts import fleet_slots, sim_time  # noqa: F401  (this core's names too)
from quad_sim.model import ACTION_DIM, rk4_step, rk4_step_single
from quad_sim.scenarios import Scenario


def _check_run(horizon: int, state_limit: float) -> None:
    """ValueError naming the value unless ``horizon >= 1`` and ``state_limit >= 0``."""
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1 step, got {horizon!r}")
    if not state_limit >= 0:
        raise ValueError(f"state_limit must be >= 0 (0 disables the check), got {state_limit!r}")


class EpisodeSimulator:
    """One vehicle, one episode at a time: ``reset(episode)``, then ``apply(u)`` per step."""

    def __init__(self, scenario: Scenario, seed: int, horizon: int, state_limit: float = 100.0) -> None:
        _check_run(horizon, state_limit)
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
        vals = u.tolist()
        if not all(map(math.isfinite, vals)):
            return f"command {vals} is not finite"
        return None

    def apply(self, u: np.ndarray) -> np.ndarray:
        """Integrate one control period with ``u`` held; returns a copy of x_{k+1}."""
        if self.done:
            raise RuntimeError(f"episode {self.episode} is over (step {self.step} of {self.horizon})")
        reason = self.check_command(u)
        if reason is not None:
            raise ValueError(reason)
        self.state = rk4_step_single(self.state, u, self.scenario.plant, self.scenario.dt)
        self.step += 1
        return self.state.copy()

    @property
    def done(self) -> bool:
        """True once ``horizon`` commands have been applied."""
        return self.step >= self.horizon

    def outcome(self) -> tuple[int, str] | None:
        """After a step: ``(STATUS_ABORTED, why)`` out of bounds, ``(STATUS_COMPLETED, "")`` at the
        horizon, else None (the episode goes on)."""
        bad = self.out_of_bounds()
        if bad is not None:
            return protocol.STATUS_ABORTED, bad
        return (protocol.STATUS_COMPLETED, "") if self.done else None

    def out_of_bounds(self) -> str | None:
        """Reason the state is unusable (non-finite, or beyond ``state_limit``), or None."""
        vals = self.state.tolist()
        if not all(map(math.isfinite, vals)):
            return f"state became non-finite at step {self.step}: {vals}"
        if self.state_limit > 0 and max(map(abs, vals)) > self.state_limit:
            return (
                f"state left the bound |x_i| <= {self.state_limit:g} at step {self.step}: "
                f"{np.round(self.state, 4).tolist()}"
            )
        return None


class FleetSimulator:
    """Several rollouts ``(seed, episode)`` advanced together, one RK4 step for all per call.

    Each slot is the same vehicle as :class:`EpisodeSimulator` (same initial state, same
    integrator); a slot whose command is unusable or whose state leaves the bound ends early
    (``active`` False, ``reasons`` says why) while the others go on.
    """

    def __init__(self, scenario: Scenario, horizon: int, state_limit: float = 100.0) -> None:
        _check_run(horizon, state_limit)
        self.scenario = scenario
        self.horizon = int(horizon)
        self.state_limit = float(state_limit)
        self.slots: list[tuple[int, int]] = []
        self.step = 0
        self.states = np.zeros((0, 6))
        self.active = np.zeros(0, dtype=bool)
        self.ended_at = np.zeros(0, dtype=int)
        self.reasons: dict[int, str] = {}

    def reset(self, slots: list[tuple[int, int]]) -> np.ndarray:
        """Start the rollouts ``[(seed, episode), ...]`` from their seeded initial states."""
        if not slots:
            raise ValueError("a fleet needs at least one (seed, episode) slot")
        self.slots = [(int(s), int(e)) for s, e in slots]
        self.step = 0
        self.states = np.stack([self.scenario.initial_state(s, e) for s, e in self.slots])
        self.x0 = self.states.copy()
        self.active = np.ones(len(self.slots), dtype=bool)
        self.ended_at = np.full(len(self.slots), -1)
        self.reasons = {}
        return self.states.copy()

    def apply(self, u: np.ndarray) -> np.ndarray:
        """One control period for every active slot with ``u`` ``(n, 2)`` held; slots with a
        non-finite command end (aborted) with their state frozen. Returns x_{k+1} ``(n, 6)``."""
        if self.done:
            raise RuntimeError(f"the fleet's rollouts are over (step {self.step} of {self.horizon})")
        u = np.asarray(u, dtype=float)
        n = len(self.slots)
        if u.shape != (n, ACTION_DIM):
            raise ValueError(f"fleet command has shape {u.shape}, expected ({n}, {ACTION_DIM})")
        bad = self.active & ~np.all(np.isfinite(u), axis=1)
        for i in np.flatnonzero(bad):
            self._end(i, f"refused command for step {self.step}: command {u[i].tolist()} is not finite")
        nxt = rk4_step(
            self.states, np.where(self.active[:, None], u, 0.0), self.scenario.plant, self.scenario.dt
        )
        self.states = np.where(self.active[:, None], nxt, self.states)
        self.step += 1
        finite = np.all(np.isfinite(self.states), axis=1)
        big = np.max(np.abs(np.where(finite[:, None], self.states, 0.0)), axis=1)
        for i in np.flatnonzero(self.active & ~finite):
            self._end(i, f"state became non-finite at step {self.step}: {self.states[i].tolist()}")
        if self.state_limit > 0:
            for i in np.flatnonzero(self.active & (big > self.state_limit)):
                self._end(
                    i,
                    f"state left the bound |x_i| <= {self.state_limit:g} at step {self.step}: "
                    f"{np.round(self.states[i], 4).tolist()}",
                )
        return self.states.copy()

    def _end(self, i: int | np.integer, reason: str) -> None:
        self.active[i] = False
        self.ended_at[i] = self.step
        self.reasons[int(i)] = reason

    def abort(self, i: int, reason: str) -> None:
        """End slot ``i`` now (its command never came), aborted for ``reason``."""
        self._end(i, reason)

    def finish(self) -> None:
        """The batch is done: the slots still active completed at the horizon (nothing to mark)."""

    def outcome(self, i: int) -> tuple[int, str]:
        """``(status, reason)`` of slot ``i``'s ended rollout."""
        reason = self.reasons.get(int(i), "")
        return (protocol.STATUS_ABORTED if reason else protocol.STATUS_COMPLETED), reason

    def initial_state(self, i: int) -> np.ndarray:
        """Slot ``i``'s x_0 (drawn at the batch's reset)."""
        return self.x0[i].copy()

    def steps_completed(self, i: int) -> int:
        """Commands applied to slot ``i`` (the horizon unless it ended early)."""
        return int(self.ended_at[i]) if self.ended_at[i] >= 0 else self.step

    @property
    def done(self) -> bool:
        """True once ``horizon`` steps were taken or no slot is active."""
        return self.step >= self.horizon or not self.active.any()
