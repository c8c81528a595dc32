"""The suppressor's defects found by trying to break it (docs/RELIABILITY.md), one test each."""

import time

import numpy as np
import pytest
from conftest import quiet, rss_kib, run_refused
from geometry_msgs.msg import Twist

from planar_quad_common.protocol import HANDSHAKE_EPISODE
from planar_quad_common.qos import LATCHED_QOS
from planar_quad_msgs.msg import EpisodeInfo, RotorCommand, SuppressorStatus

pytestmark = pytest.mark.graph
U32_MAX = 2**32 - 1


def _start(graph, params):
    # watchdog off unless the test is about it (see tests/suppressor_node/test_node.py::_start)
    params = {"watchdog_timeout": 0.0, **params}
    return graph.start("suppressor_node", "suppressor", "suppressor", params=params)


def _cmd(e, k, u):
    m = RotorCommand(episode=e, step=k)
    m.u = np.asarray(u, dtype=float)
    return m


def _matched(probe, *pubs, outputs=()):
    assert probe.wait_matched(*pubs, outputs=outputs), "suppressor and probe did not match"


def _primed(probe, pub, outputs):
    """Matched both ways: a start-up handshake answered on every output (answers not kept); the
    suppressor's writers may match the probe's readers after the probe's side did."""
    _matched(probe, pub, outputs=outputs)
    make = lambda: _cmd(HANDSHAKE_EPISODE, 0, [0.0, 0.0])  # noqa: E731
    assert probe.prime_handshake(pub, make, outputs), "no handshake answer on every output"


@pytest.mark.parametrize("noise", ["none", "white"])
def test_a_huge_step_counter_is_refused_and_the_next_step_answered_at_once(graph, probe, noise):
    """Step 0 then step 2**32 - 1: the noise stream drew every skipped step (an hour's stall)."""
    node = _start(graph, {"beta": 0.5, "noise_kind": noise, "noise_std": 0.1})
    out = probe.collect(RotorCommand, "/quad/cmd")
    status = probe.collect(SuppressorStatus, "/quad/suppressor/status")
    pub = probe.publisher(RotorCommand, "/quad/cmd_raw")
    _primed(probe, pub, (out, status))
    for i, k in enumerate((0, U32_MAX, 1)):
        pub.publish(_cmd(0, k, [0.1 * i, 0.0]))
        assert probe.spin_until(lambda i=i: len(out) > i and len(status) > i, 10), node.log()
    assert [m.step for m in out] == [0, U32_MAX, 1]
    assert np.array_equal(out[1].u, out[0].u)  # the refused jump is answered with the held command
    assert [s.rejected_count for s in status] == [0, 1, 1]
    assert "jumps 4294967294 steps past the next expected step 1" in node.log()
    # step 1 went on from step 0's filter state and noise draw (nothing was drawn for the jump)
    from suppressor_node.core import Suppressor, config_from_params

    core = Suppressor(config_from_params({"beta": 0.5, "noise_kind": noise, "noise_std": 0.1}))
    assert np.array_equal(out[0].u, core([0.0, 0.0], 0, 0)) and np.array_equal(
        out[2].u, core([0.2, 0.0], 0, 1)
    )


def test_after_a_safe_command_the_filter_continues_from_what_was_sent(graph, probe):
    """Twist, beta 0.2: input 1.0, a pause the watchdog answers with 0.0, input 0.0 again. The
    output used to jump back to 0.8 (the filter's pre-timeout state): the robot lurched."""
    params = {"message_type": "twist", "beta": 0.2, "watchdog_timeout": 0.3, "safe_command_period": 0.02}
    node = _start(graph, params)
    out = probe.collect(Twist, "/quad/cmd")
    pub = probe.publisher(Twist, "/quad/cmd_raw")
    _matched(probe, pub, outputs=(out,))
    for i, x in enumerate((0.0, 1.0, 1.0, 1.0, 1.0, 1.0)):  # from rest, the input goes to 1.0
        t = Twist()
        t.linear.x = x
        pub.publish(t)
        assert probe.spin_until(lambda i=i: len(out) > i, 5), node.log()
    assert out[-1].linear.x == pytest.approx(1 - 0.8**5)
    assert probe.spin_until(lambda: len(out) > 8, 5), node.log()  # the watchdog's safe commands
    assert out[-1].linear.x == 0.0
    n = len(out)
    for _ in range(3):
        pub.publish(Twist())  # 0.0 again
        probe.spin_for(0.1)
    assert probe.spin_until(lambda: "raw commands are back" in node.log(), 5), node.log()
    resumed = [m.linear.x for m in out[n:]]
    assert resumed and all(x == 0.0 for x in resumed), (
        resumed
    )  # (1 - 0.2) * 0.0 + 0.2 * 0.0, never 0.8 * 0.67


def test_noise_std_is_bounded_at_start_up_and_at_runtime(graph, probe):
    out = run_refused(graph, "suppressor_node", "suppressor", "-p", "noise_std:=1e308")
    assert (
        out.returncode == 2 and "noise_std=1e+308 refused: expected a value in [0.0, 1000000.0]" in out.stderr
    )
    node = _start(graph, {"noise_kind": "white", "noise_std": 0.1})
    (res,) = probe.set_params("suppressor", {"noise_std": 1e308})
    assert not res.successful and "expected a value in [0.0, 1000000.0]" in res.reason, node.log()


def test_watchdog_rests_at_every_episode_end_even_with_the_policy_dead(graph, probe):
    """The policy died in episode 0; episodes 1 and 2 started and were aborted by the plant. The
    watchdog used to send stale safe commands through every later episode and after the run."""
    params = {"watchdog_timeout": 0.2, "safe_command_period": 0.02}
    node = _start(graph, params)
    out = probe.collect(RotorCommand, "/quad/cmd")
    pub = probe.publisher(RotorCommand, "/quad/cmd_raw")
    info = probe.publisher(EpisodeInfo, "/quad/episode", LATCHED_QOS)
    _matched(probe, pub, info, outputs=(out,))

    def episode(e, status):
        info.publish(EpisodeInfo(episode=e, status=status, n_episodes=4))

    episode(0, EpisodeInfo.STATUS_STARTED)
    pub.publish(_cmd(0, 0, [0.3, 0.3]))
    t0 = time.monotonic()
    assert probe.spin_until(lambda: len(out) > 1, 5), node.log()  # the answer, then safe commands
    latency = time.monotonic() - t0  # positive control: how soon this node's watchdog answers here
    for e in (0, 1, 2, 3):
        if e:
            episode(e, EpisodeInfo.STATUS_STARTED)
            n, t0 = len(out), time.monotonic()
            assert probe.spin_until(lambda n=n: len(out) > n, 10), node.log()  # due from the start
            latency = max(latency, time.monotonic() - t0)
        if e == 3:
            break  # (episode 3 is the positive control of episode 2's quiet window)
        episode(e, EpisodeInfo.STATUS_ABORTED)
        window = max(0.6, 3 * latency)  # 3x the slowest watchdog answer seen in this run
        assert probe.spin_until(quiet(out, window), 30), (e, latency)
        n = len(out)
        probe.spin_for(window)
        assert len(out) == n, (e, len(out) - n, window)  # rests once the episode ended


def _flood(pub, seconds: float = 8.0, limit: int = 1_000_000) -> int:
    """Publish as fast as this process can, bounded in time and count; returns the count. The
    probe's own writer may be refused too when the flooded node falls behind (its history is
    full of unacknowledged samples): a flood is not a control loop, it goes on."""
    from planar_quad_common.node import RCLError

    t0, sent, m = time.monotonic(), 0, Twist()
    while time.monotonic() - t0 < seconds and sent < limit:
        for _ in range(1000):
            try:
                pub.publish(m)
            except RCLError:
                time.sleep(0.001)
        sent += 1000
    return sent


def test_memory_stays_bounded_under_a_twist_flood(graph, probe):
    """A Twist flood (tens of kHz for 12 s) grew the suppressor's RSS linearly, never released:
    the EventsExecutor queues one event per arrived message when the callbacks fall behind. The
    suppressor spins with the wait-set executor, whose backlog is the QoS history's."""
    node = _start(graph, {"message_type": "twist", "beta": 0.5})
    pub = probe.publisher(Twist, "/quad/cmd_raw")
    _matched(probe, pub)
    before = rss_kib(node.pid)
    sent = _flood(pub)
    grown = (rss_kib(node.pid) - before) / 1024  # MB
    # The EventsExecutor grew ~6.5 MB per second of flood here (78 MB in 12 s at 68 kHz)
    assert grown < 10.0, (grown, sent, node.log()[-1000:])
    assert node.proc.poll() is None and "Traceback" not in node.log()


def test_a_refused_publish_does_not_end_the_suppressor(graph, probe):
    """Found by the flood: a reliable reader that does not read (here the probe, not spinning)
    fills the writer's history, rmw refuses the publish ("cannot publish data"), and the
    exception used to end the node in the middle of a robot's command stream."""
    node = _start(graph, {"message_type": "twist", "beta": 0.5})
    out = probe.collect(Twist, "/quad/cmd")  # reliable, never read during the flood
    pub = probe.publisher(Twist, "/quad/cmd_raw")
    _matched(probe, pub, outputs=(out,))
    _flood(pub, seconds=6.0)
    assert node.proc.poll() is None, node.log()[-2000:]
    n = len(out)
    probe.spin_for(0.5)
    pub.publish(Twist())
    assert probe.spin_until(lambda: len(out) > n, 10), node.log()[-2000:]  # still answering
    assert "Traceback" not in node.log()
