"""The spin loop's deadline: it sleeps to ``deadline - margin``, then waits in short steps, and
never fires a deadline early."""

import time

from planar_quad_common import node as node_mod


class FakeNode:
    def __init__(self, period: float, margin: float, ticks: int) -> None:
        self.deadline = time.monotonic() + period
        self.deadline_margin = margin
        self.period, self.ticks, self.fired = period, ticks, []
        self.finished = False

    def on_deadline(self) -> None:
        self.fired.append((time.monotonic(), self.deadline))
        self.deadline += self.period
        self.finished = len(self.fired) >= self.ticks


class FakeExecutor:
    def __init__(self) -> None:
        self.timeouts: list[float] = []

    def spin_once(self, timeout_sec: float) -> None:
        self.timeouts.append(timeout_sec)
        time.sleep(timeout_sec)


def _spin(monkeypatch, node):
    monkeypatch.setattr(node_mod.rclpy, "ok", lambda: True)
    ex = FakeExecutor()
    node_mod._spin(node, ex, {"requested": False}, "test")
    return ex


def test_inside_the_margin_the_loop_waits_in_short_steps_and_is_never_early(monkeypatch):
    node = FakeNode(period=0.02, margin=0.004, ticks=5)
    ex = _spin(monkeypatch, node)
    assert len(node.fired) == 5
    assert all(now >= due for now, due in node.fired)  # never before its deadline
    # the long waits end the margin before the deadline; inside it, steps of FINE_WAIT at most
    long = [t for t in ex.timeouts if t > node_mod.FINE_WAIT]
    assert long and max(long) <= 0.02 - 0.004 + 1e-9
    short = [t for t in ex.timeouts if t <= node_mod.FINE_WAIT]
    assert len(short) >= 5 * (0.004 / node_mod.FINE_WAIT) * 0.5  # the margin is waited in steps


def test_margin_0_sleeps_up_to_the_deadline(monkeypatch):
    node = FakeNode(period=0.01, margin=0.0, ticks=3)
    ex = _spin(monkeypatch, node)
    assert len(node.fired) == 3 and all(now >= due for now, due in node.fired)
    assert max(ex.timeouts) > 0.005  # one sleep covers most of the period
