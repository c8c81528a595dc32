"""The spin loop's deadline: it sleeps to ``deadline - margin``, then waits in short steps, and
never fires a deadline early. On a fake clock that the fake executor's waits advance exactly, so
the test depends on no machine's timing."""

import types

import pytest

from planar_quad_common import node as node_mod


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def monotonic(self) -> float:
        return self.now


class FakeNode:
    def __init__(self, clock: Clock, period: float, margin: float, ticks: int) -> None:
        self.clock = clock
        self.deadline = clock.now + period
        self.deadline_margin = margin
        self.period, self.ticks, self.fired = period, ticks, []
        self.finished = False

    def on_deadline(self) -> None:
        self.fired.append((self.clock.now, self.deadline))
        self.deadline += self.period
        self.finished = len(self.fired) >= self.ticks


class FakeExecutor:
    """Each wait takes exactly its timeout (and a non-blocking one 1 us)."""

    def __init__(self, clock: Clock) -> None:
        self.clock, self.timeouts = clock, []

    def spin_once(self, timeout_sec: float) -> None:
        self.timeouts.append(timeout_sec)
        self.clock.now += max(timeout_sec, 1e-6)


def _spin(monkeypatch, period, margin, ticks):
    clock = Clock()
    monkeypatch.setattr(node_mod, "time", types.SimpleNamespace(monotonic=clock.monotonic))
    monkeypatch.setattr(node_mod.rclpy, "ok", lambda: True)
    node, ex = FakeNode(clock, period, margin, ticks), FakeExecutor(clock)
    node_mod._spin(node, ex, {"requested": False}, "test")
    return node, ex


def test_inside_the_margin_the_loop_waits_in_short_steps_and_is_never_early(monkeypatch):
    node, ex = _spin(monkeypatch, period=0.02, margin=0.004, ticks=5)
    assert len(node.fired) == 5
    assert all(due <= now <= due + 2e-6 for now, due in node.fired)  # on time, never early
    long = [t for t in ex.timeouts if t > node_mod.FINE_WAIT + 1e-12]
    short = [t for t in ex.timeouts if t <= node_mod.FINE_WAIT + 1e-12]
    # one long wait per tick, to the margin; the margin itself in FINE_WAIT steps
    assert long == pytest.approx([0.02 - 0.004] * 5)
    assert sum(short) == pytest.approx(5 * 0.004, abs=1e-4)
    assert len(short) == pytest.approx(5 * 0.004 / node_mod.FINE_WAIT, abs=5)


def test_margin_0_sleeps_up_to_the_deadline(monkeypatch):
    node, ex = _spin(monkeypatch, period=0.01, margin=0.0, ticks=3)
    assert len(node.fired) == 3 and all(now >= due for now, due in node.fired)
    assert ex.timeouts == pytest.approx([0.01] * 3)  # one sleep per tick, to the deadline
