"""One node of the bare rclpy ring A -> B -> C -> A used as the baseline by graph_cycle_rate.py.

Same message types and sizes as the graph's lockstep chain (A publishes PlanarQuadState, B and
C answer with RotorCommand), the graph's STREAM_QOS, and the executor named on the command
line; no work besides copying the counters. A measures cycles/s over ``--cycles``. With
``--raw`` every node takes and sends serialized bytes (``planar_quad_common.cdr``), as the graph's
one-vehicle chain does.

    python bench/ring_node.py --role A|B|C [--executor single|events] [--cycles 2000] [--raw]
                              [--subscribers N]
"""

from __future__ import annotations

import argparse
import json
import time

import rclpy

from planar_quad_common.cdr import (
    decode_command_tuple,
    decode_state_tuple,
    encode_command,
    encode_state,
    header_bytes,
)
from planar_quad_common.node import make_executor
from planar_quad_common.qos import STREAM_QOS
from planar_quad_msgs.msg import PlanarQuadState, RotorCommand


def _relay(node, role: str, raw: bool) -> None:
    """``B`` (state -> command) or ``C`` (command -> command): answer each message on the next topic."""
    if raw:
        # serialized in, serialized out: the state's header and counters, then u, re-encoded
        src = PlanarQuadState if role == "B" else RotorCommand
        pub = node.create_publisher(RotorCommand, f"ring/{role.lower()}", STREAM_QOS)
        dec = decode_state_tuple if role == "B" else decode_command_tuple

        def relay(b: bytes) -> None:
            e, k, *rest = dec(b)
            pub.publish(encode_command(header_bytes(b), e, k, rest[-1][:2]))

        node.create_subscription(src, "ring/" + ("a" if role == "B" else "b"), relay, STREAM_QOS, raw=True)
    elif role == "B":
        pub = node.create_publisher(RotorCommand, "ring/b", STREAM_QOS)
        node.create_subscription(
            PlanarQuadState,
            "ring/a",
            lambda m: pub.publish(
                RotorCommand(header=m.header, episode=m.episode, step=m.step, u=m.state[:2])
            ),
            STREAM_QOS,
        )
    else:
        pub = node.create_publisher(RotorCommand, "ring/c", STREAM_QOS)
        node.create_subscription(
            RotorCommand,
            "ring/b",
            lambda m: pub.publish(RotorCommand(header=m.header, episode=m.episode, step=m.step, u=m.u)),
            STREAM_QOS,
        )


def _connect(ex, pub, msg, got: list[int], subscribers: int) -> None:
    """The handshake: repeat step 0 until it comes back through B and C; then wait for every reader."""
    deadline = time.monotonic() + 60
    while not got:
        pub.publish(msg)
        t = time.monotonic() + 0.1
        while time.monotonic() < t and not got:
            ex.spin_once(timeout_sec=0.01)
        if time.monotonic() > deadline:
            raise SystemExit("ring not connected within 60 s")
    while pub.get_subscription_count() < subscribers:  # e.g. the recorder, matched late
        if time.monotonic() > deadline:
            raise SystemExit(f"ring/a has {pub.get_subscription_count()} readers, expected {subscribers}")
        ex.spin_once(timeout_sec=0.05)


def _head(node, ex, args: argparse.Namespace) -> None:
    """``A``: sends step k, waits for it to come back, and times the cycles."""
    pub = node.create_publisher(PlanarQuadState, "ring/a", STREAM_QOS)
    got: list[int] = []
    if args.raw:
        node.create_subscription(
            RotorCommand, "ring/c", lambda b: got.append(decode_command_tuple(b)[1]), STREAM_QOS, raw=True
        )
    else:
        node.create_subscription(RotorCommand, "ring/c", lambda m: got.append(m.step), STREAM_QOS)
    msg = PlanarQuadState()
    _connect(ex, pub, msg, got, args.subscribers)
    time.sleep(0.5)
    t0 = time.perf_counter()
    for k in range(1, args.warmup + args.cycles + 1):
        if k == args.warmup + 1:
            t0 = time.perf_counter()
        msg.step = k
        pub.publish(encode_state(b"\0" * 12, 0, k, False, (0.0,) * 6) if args.raw else msg)
        while got[-1] != k:
            ex.spin_once(timeout_sec=1.0)
    dt = time.perf_counter() - t0
    print(json.dumps({"cycles": args.cycles, "seconds": dt, "cycles_per_s": args.cycles / dt}), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--role", choices=["A", "B", "C"], required=True)
    ap.add_argument("--executor", default="single")
    ap.add_argument("--cycles", type=int, default=2000)
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument(
        "--raw", action="store_true", help="take and send serialized CDR bytes (no message objects)"
    )
    ap.add_argument(
        "--subscribers",
        type=int,
        default=1,
        help="readers each topic must have before the measurement (2 with a recorder)",
    )
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node(f"ring_{args.role.lower()}")
    ex = make_executor(args.executor)
    ex.add_node(node)
    if args.role == "A":
        _head(node, ex, args)
        return
    _relay(node, args.role, args.raw)
    try:
        while rclpy.ok():
            ex.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass


if __name__ == "__main__":
    main()
