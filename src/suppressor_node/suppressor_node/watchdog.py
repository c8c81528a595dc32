"""The suppressor's watchdog: whether a raw command is due, and since when it is missing. No rclpy.

A command is due from the last raw command, or from an episode's start once one command was
answered (so a policy that dies between episodes is caught too); none is due between episodes
or after the start-up probe (the watchdog rests). Past ``timeout`` seconds without one, a safe
command is due every period until raw commands come back.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol


class Log(Protocol):
    def info(self, message: str) -> object: ...

    def warning(self, message: str) -> object: ...


class Watchdog:
    """Raw-command bookkeeping of one suppressor; says each change of state in ``log``."""

    def __init__(self, log: Log, clock: Callable[[], float] = time.monotonic) -> None:
        self.log = log
        self.clock = clock
        self.t_due: float | None = None  # since when a command is due; None: the watchdog rests
        self.active = False

    def raw_arrived(self) -> None:
        """A raw command came: one is due again from now, and an active watchdog releases."""
        self.t_due = self.clock()
        if self.active:
            self.active = False
            self.log.info("raw commands are back: watchdog released")

    def episode_started(self, answered_before: bool) -> None:
        """A command is due from now, if one was answered before (the safe command then has
        counters to carry) and the watchdog was resting."""
        if self.t_due is None and answered_before:
            self.t_due = self.clock()

    def rest(self) -> None:
        """No command is due (between episodes, after the start-up probe)."""
        self.t_due = None

    def safe_command_due(self, timeout: float, safe: object) -> bool:
        """True once a due raw command has been missing for ``timeout`` s (0 = off); the first
        time, the watchdog becomes active and says it sends ``safe``."""
        if timeout <= 0 or self.t_due is None or self.clock() - self.t_due <= timeout:
            return False
        if not self.active:
            self.active = True
            self.log.warning(f"no raw command for {timeout} s: publishing safe_command {safe}")
        return True
