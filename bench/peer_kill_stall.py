"""Benchmark: how long other processes' traffic stalls after one peer is SIGKILLed, per transport.

Three processes per trial, like a lockstep chain with a policy that dies: A and V run a ring
(A -> V -> A as fast as it goes, ``--tokens`` messages circulating) while A also publishes a
1 kHz timer topic to a witness W. Once the ring runs, V is SIGKILLed at a random moment; for
``--after`` seconds A reports gaps in its own timer and slow ``publish`` calls, W gaps in what
it receives. A trial "stalled" when any of them exceeded ``--threshold`` (50 ms) after the
kill. Each trial has its own leased ``ROS_DOMAIN_ID``, loopback-only discovery, and kills
only the processes it started.

    source ros2_ws/env.sh && python bench/peer_kill_stall.py [--trials 20] [--transports default UDPv4]

``default`` leaves Fast DDS's built-in transports (shared memory + UDPv4); any other name is
passed as ``FASTDDS_BUILTIN_TRANSPORTS``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import random
import select
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from planar_quad_eval.graph.launcher import Graph, domain_lease

HERE = Path(__file__).resolve()


def _ring_role(node, threshold: float, tokens: int, stalls: list) -> None:
    """``a``: the ring's head (answers the echo) and a 1 kHz timer on the witness topic."""
    from std_msgs.msg import Float64MultiArray

    from planar_quad_common.qos import STREAM_QOS

    msg = Float64MultiArray(data=[0.0] * 6)
    ring = node.create_publisher(Float64MultiArray, "/stall/ring_a", STREAM_QOS)
    tick_pub = node.create_publisher(Float64MultiArray, "/stall/tick", STREAM_QOS)
    count = [0]

    def on_ring(m: Float64MultiArray) -> None:
        count[0] += 1
        if count[0] == 200:
            print("ready", flush=True)
        t0 = time.monotonic()
        ring.publish(m)
        if (d := time.monotonic() - t0) > threshold:
            stalls.append((time.time() - d, d, "ring publish"))

    node.create_subscription(Float64MultiArray, "/stall/ring_v", on_ring, STREAM_QOS)
    last = [None]
    started = [0]

    def tick() -> None:
        t0 = time.monotonic()
        if last[0] is not None and t0 - last[0] > threshold:
            stalls.append((time.time() - (t0 - last[0]), t0 - last[0], "timer gap"))
        tick_pub.publish(msg)
        if (d := time.monotonic() - t0) > threshold:
            stalls.append((time.time() - d, d, "timer publish"))
        if started[0] < tokens and ring.get_subscription_count() > 0:
            started[0] += 1
            ring.publish(msg)  # one more message circulating (one may be lost to discovery)
        last[0] = time.monotonic()

    node.create_timer(0.001, tick)


def _witness_role(node, threshold: float, stalls: list) -> None:
    """``w``: receives the 1 kHz topic and notes every gap."""
    from std_msgs.msg import Float64MultiArray

    from planar_quad_common.qos import STREAM_QOS

    last_rx = [None]

    def on_tick(_m: Float64MultiArray) -> None:
        now = time.monotonic()
        if last_rx[0] is not None and now - last_rx[0] > threshold:
            stalls.append((time.time() - (now - last_rx[0]), now - last_rx[0], "witness receive gap"))
        last_rx[0] = now

    node.create_subscription(Float64MultiArray, "/stall/tick", on_tick, STREAM_QOS)


def node_main(role: str, threshold: float, tokens: int) -> None:
    """One process of a trial: ``a`` (ring + timer), ``v`` (the ring's echo, the victim), ``w`` (witness)."""
    import rclpy
    from std_msgs.msg import Float64MultiArray

    from planar_quad_common.node import make_executor
    from planar_quad_common.qos import STREAM_QOS

    rclpy.init()
    node = rclpy.create_node(f"stall_{role}")
    ex = make_executor("events")
    ex.add_node(node)
    stalls: list[tuple[float, float, str]] = []  # (wall time of the stall's start, seconds, what)
    if role == "a":
        _ring_role(node, threshold, tokens, stalls)
    elif role == "v":
        echo = node.create_publisher(Float64MultiArray, "/stall/ring_v", STREAM_QOS)
        node.create_subscription(Float64MultiArray, "/stall/ring_a", echo.publish, STREAM_QOS)
    else:
        _witness_role(node, threshold, stalls)
    try:
        while True:
            ex.spin_once(timeout_sec=0.01)
    except KeyboardInterrupt:
        pass
    print(json.dumps({"stalls": stalls}), flush=True)


def trial(transport: str, after: float, threshold: float, tokens: int) -> dict:
    """One kill; the stalls after it (and those between the ring's start and the kill: the
    machine's own noise)."""
    extra = {} if transport == "default" else {"FASTDDS_BUILTIN_TRANSPORTS": transport}
    with domain_lease() as domain, tempfile.TemporaryDirectory() as tmp:
        env = Graph(domain, Path(tmp), extra_env=extra).env()

        def start(role: str) -> subprocess.Popen:
            return subprocess.Popen(
                [
                    sys.executable,
                    str(HERE),
                    "--role",
                    role,
                    "--threshold",
                    str(threshold),
                    "--tokens",
                    str(tokens),
                ],
                env=env,
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                text=True,
                start_new_session=True,
            )

        procs = {r: start(r) for r in ("w", "v", "a")}
        try:
            deadline = time.monotonic() + 30
            while (
                not select.select([procs["a"].stdout], [], [], 0.1)[0]
                or procs["a"].stdout.readline() != "ready\n"
            ):
                if time.monotonic() > deadline or procs["a"].poll() is not None:
                    raise RuntimeError("the ring did not start within 30 s")
            t_ready = time.time()
            time.sleep(random.uniform(0.1, 0.6))
            t_kill = time.time()
            os.killpg(procs["v"].pid, signal.SIGKILL)
            procs["v"].wait(10)
            time.sleep(after)
            stalls = []
            for r in ("a", "w"):
                os.killpg(procs[r].pid, signal.SIGINT)
                out, _ = procs[r].communicate(timeout=20)
                stalls += json.loads(out.strip().splitlines()[-1])["stalls"]
        finally:
            for p in procs.values():
                if p.poll() is None:
                    os.killpg(p.pid, signal.SIGKILL)
                    p.wait(10)
    return {
        "after": [(round(t - t_kill, 3), round(d, 3), what) for t, d, what in stalls if t >= t_kill - 0.01],
        "before": [
            (round(t - t_kill, 3), round(d, 3), what) for t, d, what in stalls if t_ready <= t < t_kill - 0.01
        ],
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=20, help="kills per transport")
    ap.add_argument(
        "--transports",
        nargs="+",
        default=["default", "UDPv4"],
        help="'default' or a FASTDDS_BUILTIN_TRANSPORTS value (UDPv4, SHM, ...)",
    )
    ap.add_argument("--after", type=float, default=3.5, help="seconds watched after each kill")
    ap.add_argument("--threshold", type=float, default=0.05, help="a gap longer than this (s) is a stall")
    ap.add_argument("--tokens", type=int, default=3, help="messages circulating in the ring at once")
    ap.add_argument("--role", choices=["a", "v", "w"], help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.trials < 1 or args.tokens < 1 or args.after <= 0 or args.threshold <= 0:
        ap.error(
            f"--trials {args.trials}, --tokens {args.tokens}, --after {args.after}, --threshold "
            f"{args.threshold}: "
            "expected positive values"
        )
    if args.role:
        node_main(args.role, args.threshold, args.tokens)
        return 0
    print(
        f"# peer-kill stalls, {platform.node()} ({os.cpu_count()} cores), {time.strftime('%Y-%m-%d %H:%M')}, "
        f"{args.trials} kills per transport, {args.tokens} messages in the ring, watched {args.after} s "
        "after each"
    )
    print("| transport | trials | stalled after the kill | longest stall s | stalled before (noise) |")
    print("|---|---|---|---|---|")
    for transport in args.transports:
        results = []
        for i in range(args.trials):
            res = trial(transport, args.after, args.threshold, args.tokens)
            results.append(res)
            if res["after"]:
                print(f"  {transport} trial {i}: {res['after']}", file=sys.stderr)
        stalled = [r for r in results if r["after"]]
        longest = max((d for r in results for _, d, _ in r["after"]), default=0.0)
        print(
            f"| {transport} | {len(results)} | {len(stalled)} | {longest:.3f} | "
            f"{sum(1 for r in results if r['before'])} |",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
