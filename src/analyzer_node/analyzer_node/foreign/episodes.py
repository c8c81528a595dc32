"""A foreign bag's streams as episodes, no rclpy.

Alignment rule: the state samples define the steps t_0 < t_1 < ... (receive times); the command
of step k is the last command received at or before t_{k+1}, the one a zero-order-hold plant ran
on while it went from x_k to x_{k+1} (the raw command's likewise). Steps before the first command
(and before the first raw command, when one is read) are dropped. Episodes come from a topic
(each of its messages starts one), fixed windows of N steps, or gaps: a state stream pause
longer than S seconds starts a new episode (default ``gap:1.0``). Episodes shorter than 3 states
are dropped and counted. :class:`Episodes` applies these rules streamed, chunk by chunk.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from analyzer_node.bag.errors import BagError


class _Buffer:
    """Times and values of one stream not yet used, in arrays grown by chunk."""

    def __init__(self) -> None:
        self.t = np.zeros(0, dtype=np.int64)
        self.v = np.zeros((0, 0))

    def add(self, t: np.ndarray, v: np.ndarray) -> None:
        self.t = np.concatenate([self.t, t])
        self.v = v if not len(self.v) else np.concatenate([self.v, v])

    def drop(self, k: int) -> None:
        self.t, self.v = self.t[k:], self.v[k:]


class Episodes:
    """The module docstring's alignment and episode rules, streamed: states, commands (and raw
    commands) and episode starts go in by chunk in the order written; each episode comes out as
    ``(states, commands, raw commands or None)`` once it is complete, that is once the stream
    shows where it ends and the command streams have passed its last state (so memory holds
    about one episode, whatever the bag's length). The same episodes as aligning whole streams:
    step k's command is the last at or before ``t_{k+1}``; steps before the first command (and
    the first raw command) are dropped; episodes under 3 states are dropped and counted."""

    def __init__(self, rule: str, raw: bool) -> None:
        self.kind, _, arg = rule.partition(":")
        self.gap_ns = float(arg) * 1e9 if self.kind == "gap" else 0.0
        self.window = int(arg) if self.kind == "window" else 0
        self.state = _Buffer()
        self.cmds = {"command": _Buffer(), **({"raw_command": _Buffer()} if raw else {})}
        self.first0: dict[str, int] = {}  # each command stream's first time
        self.started = False  # the first aligned state found
        self.starts: list[int] = []  # episode starts (topic rule) not yet passed
        self.emitted_until: int | None = None  # the last state given out
        self.short = 0

    def add(self, key: str, t: np.ndarray, v: np.ndarray | None = None) -> None:
        """A chunk of a stream: ``state``, ``command``, ``raw_command`` (times and values) or
        ``episode`` (start times)."""
        if key == "episode":
            if self.emitted_until is not None and t.size and int(t.min()) <= self.emitted_until:
                raise BagError(
                    f"an episode start at t = {int(t.min())} ns was written after the states up to "
                    f"{self.emitted_until} ns; expected episode starts written before their episode's states"
                )
            self.starts = sorted([*self.starts, *t.tolist()])
            return
        if v is None:
            raise ValueError(f"{key}: a chunk of samples needs its values")
        if key == "state":
            self.state.add(t, v)
            return
        if len(t) and key not in self.first0:
            self.first0[key] = int(t[0])
        self.cmds[key].add(t, v)

    def _start(self) -> bool:
        """Drop the states before the first step that has every command; False while unknown."""
        if self.started:
            return True
        if len(self.first0) < len(self.cmds) or len(self.state.t) < 2:
            return False
        c0 = max(self.first0.values())
        later = np.flatnonzero(self.state.t[1:] >= c0)  # step k has a command iff t_{k+1} >= c0
        if not later.size:
            self.state.drop(len(self.state.t) - 1)
            return False
        self.state.drop(int(later[0]))
        self.started = True
        return True

    def _cut(self) -> int | None:
        """Where the buffered episode ends (an index into the state buffer), if known yet."""
        t = self.state.t
        if self.kind == "gap":
            gaps = np.flatnonzero(np.diff(t) > self.gap_ns)
            return int(gaps[0]) + 1 if gaps.size else None
        if self.kind == "window":
            return self.window + 1 if len(t) >= self.window + 1 else None
        while self.starts and len(t) and self.starts[0] <= t[0]:
            self.starts.pop(0)  # starts at or before the buffer's first state: cut at 0, no cut
        if not self.starts:
            return None
        i = int(np.searchsorted(t, self.starts[0]))
        return i if i < len(t) else None

    def ready(self, final: bool = False) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray | None]]:
        """The complete episodes buffered (``final``: the bag has ended, all of them)."""
        while self._start():
            b = self._cut()
            if b is None:
                if not final or not len(self.state.t):
                    return
                b = len(self.state.t)
            last = int(self.state.t[b - 1])
            if not final and any(len(c.t) == 0 or c.t[-1] <= last for c in self.cmds.values()):
                return  # a command at or before the last state may still come
            x = self.state.v[:b]
            steps = self.state.t[1:b]
            u = {}
            for key, c in self.cmds.items():
                u[key] = c.v[np.searchsorted(c.t, steps, side="right") - 1]
                keep = max(int(np.searchsorted(c.t, last, side="right")) - 1, 0)
                c.drop(keep)  # the last command at or before the next episode's first state stays
            self.state.drop(b)
            self.emitted_until = last
            if b >= 3:
                yield x, u["command"], u.get("raw_command")
            elif b > 0:
                self.short += 1
            if final and not len(self.state.t):
                return
