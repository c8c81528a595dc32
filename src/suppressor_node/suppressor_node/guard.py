"""The suppressor's rule at its boundary, one vehicle, no rclpy: what the node does with a bad
command, shared with every other place the core runs (the Gymnasium wrapper), so both send the
same commands for the same inputs.

A raw command of the wrong length or with a non-finite value is refused: the last valid applied
command (or the safe command) goes out in its place, the filter state is untouched and the noise
stream moves on past the step. An applied command that the stages made non-finite (a huge noise,
an overflowing filter) never goes out either: the last valid one does, and the filter continues
from it.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from suppressor_node.core import StepResult, Suppressor


class CommandGuard:
    """The boundary around one vehicle's :class:`~suppressor_node.core.Suppressor` (its users
    count and log what it refused)."""

    def __init__(self, core: Suppressor, safe: Callable[[], np.ndarray]) -> None:
        self.core = core
        self.safe = safe
        self.last_valid: np.ndarray | None = None

    def start_episode(self, episode: int) -> None:
        """A new episode: the core restarts and nothing valid was sent in it yet."""
        self.core.reset(episode)
        self.last_valid = None

    def held(self) -> np.ndarray:
        """What goes out in place of a refused command: the last valid one, or the safe one."""
        return self.last_valid if self.last_valid is not None else self.safe()

    def bad_vector(self, vec: np.ndarray) -> str | None:
        """Why a raw command is refused (wrong length, non-finite values), or None."""
        if vec.shape != (self.core.config.dim,):
            return f"length {vec.size}, expected {self.core.config.dim}"
        if not all(map(math.isfinite, vec.tolist())):
            return f"non-finite values {vec.tolist()}"
        return None

    def refuse(self, step: int) -> np.ndarray:
        """A refused raw command for ``step``: the held command is what goes out."""
        self.core.next_step = step + 1
        return self.held()

    def apply(self, vec: np.ndarray, step: int) -> tuple[StepResult, np.ndarray, bool]:
        """``(the core's step, the command that goes out, whether it was the core's)`` for a valid
        raw command; a non-finite output is replaced by the held command."""
        res = self.core.step(vec, step)
        u_app = res.u_app
        ok = all(map(math.isfinite, u_app.tolist()))
        if not ok:
            u_app = self.held()
            self.core.sent_instead(u_app)
        self.last_valid = u_app
        return res, u_app, ok
