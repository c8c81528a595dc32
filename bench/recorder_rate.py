"""Benchmark: the highest publish rate the recorder keeps with no loss for ``--seconds`` (60).

A publisher in this process sends RotorCommand (the graph's command message, reliable
KEEP_LAST 10 as in the graph) at each rate in turn to a recorder started with ``ros2 run``
(queue depth 1000); the recorder is stopped with SIGINT and its bag counted and checked
(every step exactly once). Stops at the first rate that loses messages.

    source ros2_ws/env.sh && python bench/recorder_rate.py [--seconds 60] [--rates 2000 5000 10000]
"""

from __future__ import annotations

import argparse
import os
import platform
import signal
import tempfile
import time
from pathlib import Path

import rclpy
from std_msgs.msg import Bool

from analyzer_node.bag import read_messages
from planar_quad_common.node import make_executor
from planar_quad_common.qos import LATCHED_QOS, STREAM_QOS
from planar_quad_eval.graph.launcher import Graph, domain_lease
from planar_quad_msgs.msg import RotorCommand


def one_rate(rate: int, seconds: float) -> tuple[int, int, float]:
    """(sent, recorded exactly once, achieved publish rate)."""
    with (
        domain_lease() as domain,
        tempfile.TemporaryDirectory() as tmp,
        Graph(domain, Path(tmp) / "logs") as g,
    ):
        rec = g.start(
            "analyzer_node",
            "recorder",
            "recorder",
            params={
                "output": str(Path(tmp) / "bag"),
                "topics": ["/quad/cmd"],
                "expected_publishers": ["/quad/cmd=1"],
            },
        )
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=domain)
        node = rclpy.create_node("rate_bench", context=ctx)
        ex = make_executor("single", context=ctx)
        ex.add_node(node)
        ready: list[bool] = []
        node.create_subscription(Bool, "/recorder/ready", lambda m: ready.append(m.data), LATCHED_QOS)
        pub = node.create_publisher(RotorCommand, "/quad/cmd", STREAM_QOS)
        try:
            deadline = time.monotonic() + 30
            while not any(ready):
                ex.spin_once(timeout_sec=0.05)
                if time.monotonic() > deadline:
                    raise RuntimeError("recorder not ready within 30 s: " + rec.log())
            msg = RotorCommand()
            sent = 0
            t0 = time.monotonic()
            while (now := time.monotonic()) - t0 < seconds:
                due = int((now - t0) * rate)
                while sent < due:
                    msg.step = sent % 2**32
                    msg.episode = sent // 2**32
                    pub.publish(msg)
                    sent += 1
            achieved = sent / (time.monotonic() - t0)
            t_end = time.monotonic() + 2.0
            while time.monotonic() < t_end:  # let reliable delivery finish
                ex.spin_once(timeout_sec=0.05)
        finally:
            node.destroy_node()
            rclpy.shutdown(context=ctx)
        os.killpg(rec.pid, signal.SIGINT)
        rec.proc.wait(60)
        steps = [int(m.step) for _, _, m in read_messages(Path(tmp) / "bag")]
        return sent, len(set(steps)) if len(steps) == len(set(steps)) else -1, achieved


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--rates", type=int, nargs="+", default=[2000, 5000, 10000])
    args = ap.parse_args()
    print(
        f"# recorder rate, {time.strftime('%Y-%m-%d %H:%M')}, {platform.node()}, {platform.machine()}, "
        f"{args.seconds:.0f} s per rate"
    )
    best = None
    for rate in args.rates:
        sent, kept, achieved = one_rate(rate, args.seconds)
        lost = sent - kept if kept >= 0 else None
        print(
            f"{rate:6d} msg/s asked, {achieved:8.0f} published: {sent} sent, "
            f"{'duplicates!' if lost is None else f'{lost} lost'}"
        )
        if lost == 0:
            best = rate
        else:
            break
    print(f"highest rate recorded without loss for {args.seconds:.0f} s: {best} msg/s")


if __name__ == "__main__":
    main()
