"""The spin loop's deadline: it sleeps to ``deadline - margin``, waits actively for the rest, is
never early, and its margin follows the sleeps' measured lateness (capped by the node's
``deadline_margin``). On a fake clock that the fake executor's sleeps advance (each overshooting
by a chosen lateness) and the active wait's clock reads advance by 1 us, so the test depends on
no machine's timing."""

import types

import pytest

from planar_quad_common import node as node_mod


class Clock:
    def __init__(self) -> None:
        self.now = 100.0
        self.reads = 0

    def monotonic(self) -> float:
        self.reads += 1
        self.now += 1e-6  # every read of the clock takes a microsecond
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
    """Each sleep takes its timeout plus ``late`` (a machine's wake-up latency)."""

    def __init__(self, clock: Clock, late) -> None:
        self.clock, self.late, self.timeouts = clock, late, []

    def spin_once(self, timeout_sec: float) -> None:
        self.timeouts.append(timeout_sec)
        self.clock.now += timeout_sec + self.late(len(self.timeouts))


def _spin(monkeypatch, period, margin, ticks, late=lambda i: 0.0):
    clock = Clock()
    monkeypatch.setattr(node_mod, "time", types.SimpleNamespace(monotonic=clock.monotonic))
    monkeypatch.setattr(node_mod.rclpy, "ok", lambda: True)
    node, ex = FakeNode(clock, period, margin, ticks), FakeExecutor(clock, late)
    node_mod._spin(node, ex, {"requested": False}, "test")
    return node, ex


def test_a_late_waking_sleep_is_absorbed_and_the_margin_follows_it(monkeypatch):
    """Sleeps 0.6 ms late (a quiet virtual machine): every deadline still on time to 10 us, and
    the margin settles at the lateness plus the safety, not at the 2 ms cap."""
    node, ex = _spin(monkeypatch, period=0.01, margin=0.002, ticks=40, late=lambda i: 6e-4)
    assert len(node.fired) == 40
    assert all(due <= now <= due + 1e-5 for now, due in node.fired)  # on time, never early
    settled = ex.timeouts[-1]
    assert settled == pytest.approx(0.01 - (6e-4 + node_mod.DeadlineWait.SAFETY), abs=2e-5)


def test_prompt_wake_ups_keep_the_active_wait_short(monkeypatch):
    """A busy machine wakes sleeps on time: the active wait shrinks to about the safety."""
    node, ex = _spin(monkeypatch, period=0.02, margin=0.002, ticks=20, late=lambda i: 2e-5)
    assert all(due <= now <= due + 1e-5 for now, due in node.fired)
    assert ex.timeouts[-1] == pytest.approx(0.02 - (2e-5 + node_mod.DeadlineWait.SAFETY), abs=2e-5)


def test_one_very_late_wake_up_widens_the_margin_up_to_the_cap_for_a_window(monkeypatch):
    wait = node_mod.DeadlineWait(cap=0.001)
    for _ in range(5):
        wait.observe(1e-5)
    assert wait.margin == pytest.approx(1e-5 + wait.SAFETY)
    wait.observe(0.005)  # far later than the cap allows for
    assert wait.margin == 0.001
    for _ in range(wait.WINDOW):
        wait.observe(1e-5)
    assert wait.margin == pytest.approx(1e-5 + wait.SAFETY)  # forgotten after the window


def test_margin_0_sleeps_up_to_the_deadline(monkeypatch):
    node, ex = _spin(monkeypatch, period=0.01, margin=0.0, ticks=3)
    assert len(node.fired) == 3 and all(now >= due for now, due in node.fired)
    assert ex.timeouts == pytest.approx([0.01] * 3, abs=1e-5)  # one sleep per tick, to the deadline
