"""Benchmark: the suppressor node's added per-step cost, as a ratio against a plain relay, for
the paper's smoother and for a four-stage filter chain.

A driver publishes RotorCommand on quad/cmd_raw and waits for the answer on quad/cmd (one
command in flight, like lockstep). The middle process is the relay, then the suppressor
(white noise, beta = 0.85, status on), then the suppressor with :data:`CHAIN` (low-pass,
deadband, rate limit with jerk, clamp), then the relay again, all in this run and domain.
Also times the cores in process (smoother, chain) against a bare array copy.

    source ros2_ws/env.sh && python bench/suppressor_overhead.py [--iterations 2000]
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor

from planar_quad_common.qos import STREAM_QOS
from planar_quad_eval.graph.launcher import Graph, domain_lease
from planar_quad_msgs.msg import RotorCommand
from suppressor_node.core import NoiseConfig, Suppressor, SuppressorConfig

SUPPRESSOR = {"beta": 0.85, "mode": "command", "noise_kind": "white", "noise_std": 0.1, "seed": 0}
CHAIN = json.dumps(
    [
        {"type": "lowpass", "cutoff_hz": 5.0},
        {"type": "deadband", "width": 0.001},
        {"type": "rate_limit", "max_increase": 20.0, "max_decrease": 20.0, "max_jerk": 4000.0},
        {"type": "clamp", "min": -1.0, "max": 1.0},
    ]
)


def round_trips(domain: int, iterations: int, warmup: int) -> np.ndarray:
    """Round-trip times [us] of ``iterations`` commands through whatever middle node runs."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("bench_driver", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    got: list[int] = []
    node.create_subscription(RotorCommand, "/quad/cmd", lambda m: got.append(m.step), STREAM_QOS)
    pub = node.create_publisher(RotorCommand, "/quad/cmd_raw", STREAM_QOS)
    try:
        deadline = time.monotonic() + 30
        while pub.get_subscription_count() < 1 or node.count_publishers("/quad/cmd") < 1:
            ex.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline:
                raise RuntimeError("middle node not discovered within 30 s")
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
        times = []
        msg = RotorCommand()
        for k in range(warmup + iterations):
            msg.step = k
            msg.u = np.array([0.01 * (k % 7), -0.02])
            t0 = time.perf_counter_ns()
            pub.publish(msg)
            while not got or got[-1] != k:
                ex.spin_once(timeout_sec=1.0)
                if time.perf_counter_ns() - t0 > 5e9:
                    raise RuntimeError(f"no answer for step {k} within 5 s")
            if k >= warmup:
                times.append((time.perf_counter_ns() - t0) / 1e3)
        return np.asarray(times)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def run_middle(exe: str, params: dict | None, iterations: int, warmup: int) -> np.ndarray:
    with domain_lease() as domain, Graph(domain, Path(tempfile.mkdtemp(prefix="bench_"))) as g:
        g.start("suppressor_node", exe, exe, params=params)
        return round_trips(domain, iterations, warmup)


def core_cost(n: int = 20000) -> tuple[float, float, float]:
    """Per-step time [us] of the suppressor core with the smoother, with :data:`CHAIN`, and of a
    bare copy of the command."""
    times = []
    for chain in ("", CHAIN):
        s = Suppressor(SuppressorConfig(beta=0.85, noise=NoiseConfig("white", 0.1), chain=chain))
        s.reset(0)
        u = np.array([0.1, -0.1])
        t0 = time.perf_counter()
        for _ in range(n):
            s.step(u)
        times.append((time.perf_counter() - t0) / n * 1e6)
    t0 = time.perf_counter()
    for _ in range(n):
        np.asarray(u, dtype=float).copy()
    t_copy = (time.perf_counter() - t0) / n * 1e6
    return times[0], times[1], t_copy


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=2000)
    ap.add_argument("--warmup", type=int, default=200)
    args = ap.parse_args()
    print(
        f"# suppressor overhead, {time.strftime('%Y-%m-%d %H:%M')}, {platform.node()}, "
        f"{platform.processor() or platform.machine()}, {args.iterations} round trips each"
    )
    runs = [
        ("relay", "relay", None),
        ("smoother", "suppressor", SUPPRESSOR),
        ("chain", "suppressor", {**SUPPRESSOR, "beta": 1.0, "filter_chain": CHAIN}),
        ("relay", "relay", None),
    ]
    res = []
    for label, exe, params in runs:
        t = run_middle(exe, params, args.iterations, args.warmup)
        res.append(t)
        print(
            f"{label:>10}: median {np.median(t):7.1f} us  p99 {np.percentile(t, 99):7.1f} us  "
            f"{1e6 / t.mean():7.0f} round trips/s"
        )
    relay = np.concatenate([res[0], res[3]])
    for label, t in (("smoother", res[1]), ("chain", res[2])):
        print(
            f"{label} / relay (median round trip): {np.median(t) / np.median(relay):.3f}x, "
            f"added {np.median(t) - np.median(relay):.1f} us per step"
        )
    print(f"chain / smoother (median round trip): {np.median(res[2]) / np.median(res[1]):.3f}x")
    print(f"relay drift (second / first run): {np.median(res[3]) / np.median(res[0]):.3f}")
    t_core, t_chain, t_copy = core_cost()
    print(
        f"core in process: smoother {t_core:.2f} us, chain {t_chain:.2f} us ({t_chain / t_core:.2f}x), "
        f"bare copy {t_copy:.2f} us per step"
    )


if __name__ == "__main__":
    main()
