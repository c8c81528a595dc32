"""A flood of 100,000 commands at 10 kHz into the suppressor: bounded memory, responsive afterwards."""

import time

import pytest
from conftest import rss_kib

from planar_quad_common.node import RCLError
from planar_quad_msgs.msg import RotorCommand, SuppressorStatus

pytestmark = pytest.mark.graph


FLOOD, RATE = 100_000, 10_000


def test_a_flood_of_100k_commands_at_10khz_keeps_memory_bounded_and_the_node_answers(graph, probe):
    sup = graph.start(
        "suppressor_node",
        "suppressor",
        "suppressor",
        params={
            "mode": "command",
            "beta": 0.5,
            "noise_kind": "white",
            "noise_std": 0.1,
            "watchdog_timeout": 0.0,
        },
    )
    pub = probe.publisher(RotorCommand, "/quad/cmd_raw")
    assert probe.spin_until(lambda: pub.get_subscription_count() >= 1, 30), sup.log()
    # 100,000 commands paced at 10 kHz (10 s); a loaded machine publishes them more slowly, and
    # the test goes by their count, never by the rate it hoped for (bounded: 120 s).
    rss, sent, refused = [], 0, 0
    t0 = time.monotonic()
    next_sample = t0
    while sent < FLOOD and (now := time.monotonic()) - t0 < 120.0:
        due = min(FLOOD, int((now - t0) * RATE))
        while sent < due:
            msg = RotorCommand(episode=0, step=sent)
            msg.u = [0.1, -0.1]
            try:
                pub.publish(msg)
            except RCLError:  # the probe's writer refused (the suppressor behind): a flood goes on
                refused += 1
            sent += 1
        if now >= next_sample:
            rss.append((sent, rss_kib(sup.pid)))
            next_sample += 0.5
        probe.executor.spin_once(timeout_sec=0)
    rate = sent / (time.monotonic() - t0)
    print(f"flood: {sent} commands ({refused} refused) at {rate:.0f} msg/s; suppressor VmRSS kiB: {rss}")
    # The 120 s cap is the soak's stop rule, not the verdict: memory is compared by halves of what
    # was sent, which needs enough commands for a growth to show (the EventsExecutor's backlog grew
    # about 95 bytes a command: 78 MB for 816k) and two samples a half.
    assert sent >= FLOOD // 5 and len(rss) >= 4, f"only {sent} commands published in 120 s: {rss}"
    assert sup.proc.poll() is None, sup.log()
    first = max(k for n, k in rss if n < sent // 2)
    last = max(k for n, k in rss if n >= sent // 2)
    assert last <= first * 1.1 + 4096, rss  # no growth in the second half beyond noise
    # Afterwards: a new listener gets answers to fresh commands promptly.
    out = probe.collect(RotorCommand, "/quad/cmd")
    status = probe.collect(SuppressorStatus, "/quad/suppressor/status")
    k = 0

    def answered() -> bool:
        nonlocal k
        fresh = RotorCommand(episode=1, step=k)
        fresh.u = [0.2, 0.2]
        pub.publish(fresh)
        k += 1
        probe.spin_for(0.1)
        # the two subscriptions are matched one after the other: wait for both answers
        return any(m.episode == 1 for m in out) and any(s.episode == 1 for s in status)

    assert probe.spin_until(answered, 15), "no answer after the flood: " + sup.log()[-2000:]
    assert sup.proc.poll() is None
