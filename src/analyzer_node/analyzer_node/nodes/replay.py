"""``replay``: republish a bag's topics so a recorded run can drive a node again (there is no
``ros2 bag play`` without a ROS distro).

    ros2 run analyzer_node replay BAG [--topics T ...] [--rate R | --fast | --pace-by TOPIC]
                                      [--remap FROM:=TO ...] [--wait-for-subscribers N]

Timing: ``--rate R`` keeps the recorded spacing scaled by 1/R (1 = as recorded); ``--fast``
publishes back to back with no pacing (a slow subscriber's KEEP_LAST queue may overflow);
``--pace-by TOPIC`` publishes the next command only after the answer to this one has arrived
on TOPIC (one in flight, like lockstep; for the graph's counted messages the answer must carry
the same (episode, step), so a suppressor's watchdog output is not mistaken for it), e.g. raw
commands through a suppressor: ``--topics /quad/episode /quad/cmd_raw --pace-by /quad/cmd``.
Messages go out as recorded bytes, unchanged.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import signal
import sys
import time
from collections.abc import Iterator
from pathlib import Path

from analyzer_node.bag import BagError, RawScan, read_metadata, scan_raw
from planar_quad_common.cdr import decode_command_tuple
from planar_quad_common.protocol import HANDSHAKE_EPISODE

LATCHED_TYPES = ("planar_quad_msgs/msg/EpisodeInfo",)
#: Types whose (episode, step) counters follow the header (decode_command reads the episode).
COUNTED_TYPES = ("planar_quad_msgs/msg/RotorCommand", "planar_quad_msgs/msg/PlanarQuadState")


def _msg_class(type_name: str):
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="replay", description=__doc__.splitlines()[0])
    ap.add_argument("bag", type=Path)
    ap.add_argument("--topics", nargs="+", default=None, help="topics to replay (default: all)")
    timing = ap.add_mutually_exclusive_group()
    timing.add_argument("--rate", type=float, default=None, help="speed factor on the recorded timing")
    timing.add_argument("--fast", action="store_true", help="as fast as delivery is acknowledged")
    timing.add_argument(
        "--pace-by", default=None, help="wait for one message on this topic per replayed message"
    )
    ap.add_argument("--remap", nargs="*", default=[], help="FROM:=TO topic renames")
    ap.add_argument(
        "--wait-for-subscribers", type=int, default=1, help="subscribers per topic before starting"
    )
    ap.add_argument(
        "--timeout", type=float, default=30.0, help="seconds to wait for subscribers / each paced answer"
    )
    args = ap.parse_args(argv)
    if args.rate is not None and not args.rate > 0:
        print(f"replay: error: --rate must be > 0, got {args.rate}", file=sys.stderr)
        return 2
    try:
        meta = read_metadata(args.bag)
    except BagError as exc:
        print(f"replay: error: {exc}", file=sys.stderr)
        return 2
    types = {
        t["topic_metadata"]["name"]: t["topic_metadata"]["type"]
        for t in meta.get("topics_with_message_count", [])
    }
    topics = args.topics or sorted(types)
    unknown = [t for t in topics if t not in types]
    if unknown:
        print(f"replay: error: topics {unknown} are not in the bag; it has {sorted(types)}", file=sys.stderr)
        return 2
    remap = {}
    for r in args.remap:
        src, sep, dst = r.partition(":=")
        if not sep:
            print(f"replay: error: --remap {r!r}: expected FROM:=TO", file=sys.stderr)
            return 2
        remap[src] = dst
    return _replay(args, topics, types, remap)


class DeferredInterrupts:
    """Ctrl-C as KeyboardInterrupt, except between a publish and its count, where it waits: a
    message the subscriber got is never missing from "interrupted after N messages"."""

    def __init__(self) -> None:
        self.pending = False
        self.critical = False
        self.previous = signal.signal(signal.SIGINT, self._handler)  # replaces rclpy's, after init

    def _handler(self, signum: int, frame: object) -> None:
        if self.critical:
            self.pending = True
        else:
            raise KeyboardInterrupt

    @contextlib.contextmanager
    def deferred(self) -> Iterator[None]:
        self.critical = True
        try:
            yield
        finally:
            self.critical = False
        if self.pending:
            self.pending = False
            raise KeyboardInterrupt

    def restore(self) -> None:
        signal.signal(signal.SIGINT, self.previous)


class _Replayer:
    """One replay: a node publishing the bag's topics, optionally paced by an answer topic."""

    def __init__(
        self, args: argparse.Namespace, topics: list[str], types: dict[str, str], remap: dict[str, str]
    ) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from planar_quad_common.dds_profile import use_graph_profile
        from planar_quad_common.qos import LATCHED_QOS, STREAM_QOS, STREAM_WRITER_QOS

        self.args, self.topics, self.types = args, topics, types
        use_graph_profile()
        rclpy.init()
        self.node = rclpy.create_node("replay")
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(self.node)
        self.pubs = {
            t: self.node.create_publisher(
                _msg_class(types[t]),
                remap.get(t, t),
                LATCHED_QOS if types[t] in LATCHED_TYPES else STREAM_WRITER_QOS,
            )
            for t in topics
        }
        self.answered: set = set()  # (episode, step) of answers, or a running count for other types
        self.pace_sub = None
        if args.pace_by:
            pace_type_name = types.get(args.pace_by, types[topics[-1]])
            counted = pace_type_name in COUNTED_TYPES

            def on_answer(raw: bytes) -> None:
                self.answered.add(decode_command_tuple(raw)[:2] if counted else len(self.answered))

            self.pace_sub = self.node.create_subscription(
                _msg_class(pace_type_name), args.pace_by, on_answer, STREAM_QOS, raw=True
            )
        self.paced = next((t for t in topics if t != args.pace_by and types[t] not in LATCHED_TYPES), None)
        self.sent = 0
        self.interrupts = DeferredInterrupts()

    def close(self) -> None:
        import rclpy

        self.interrupts.restore()
        self.node.destroy_node()
        rclpy.try_shutdown()

    def wait_for_peers(self) -> bool:
        deadline = time.monotonic() + self.args.timeout
        need = self.args.wait_for_subscribers
        while any(p.get_subscription_count() < need for p in self.pubs.values()) or (
            self.pace_sub is not None and self.pace_sub.get_publisher_count() < 1
        ):
            self.ex.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline:
                waiting = [t for t, p in self.pubs.items() if p.get_subscription_count() < need]
                print(
                    f"replay: error: peers missing within {self.args.timeout} s: subscribers on {waiting}, "
                    f"publisher on {self.args.pace_by or '-'}",
                    file=sys.stderr,
                )
                return False
        return True

    def _wait_until(self, due: float) -> None:
        while time.monotonic() < due:
            self.ex.spin_once(timeout_sec=max(0.0, min(0.01, due - time.monotonic())))

    def _await_answer(self, want: object, sent: int) -> float | None:
        """Seconds until ``want`` was answered on the pace topic; None past the timeout."""
        t_wait = time.monotonic()
        while want not in self.answered:
            self.ex.spin_once(timeout_sec=0.01)
            if time.monotonic() > t_wait + self.args.timeout:
                print(
                    f"replay: error: no message on {self.args.pace_by} within {self.args.timeout} s after "
                    f"message {sent}",
                    file=sys.stderr,
                )
                return None
        return time.monotonic() - t_wait

    def run(self) -> int:
        from rclpy.duration import Duration

        args, types = self.args, self.types
        t0_wall, t0_bag, max_wait = 0.0, 0, 0.0
        warmed: set[str] = set()
        scan = RawScan()
        for topic, _, _, t_ns, raw in scan_raw(args.bag, scan):
            if topic not in self.pubs or (
                types[topic] in COUNTED_TYPES and decode_command_tuple(raw)[0] == HANDSHAKE_EPISODE
            ):
                continue  # start-up handshake traffic belongs to the recorded run, not to its data
            if args.rate is not None:
                if not self.sent:
                    t0_wall, t0_bag = time.monotonic(), t_ns
                self._wait_until(t0_wall + (t_ns - t0_bag) / 1e9 / args.rate)
            paced = bool(args.pace_by) and topic == self.paced
            want = (
                (decode_command_tuple(raw)[:2] if types[topic] in COUNTED_TYPES else len(self.answered))
                if paced
                else None
            )
            with self.interrupts.deferred():  # a Ctrl-C here counts this message as sent
                self.pubs[topic].publish(bytes(raw))
                self.sent += 1
            if topic not in warmed and topic != self.paced:
                # The first sample on a fresh channel can be dropped while the subscriber is still
                # discovering this writer; in-order reliable delivery would then hold back every
                # later sample until the heartbeat repair (seconds). Pay that once, here.
                self.pubs[topic].wait_for_all_acked(Duration(seconds=args.timeout))
                warmed.add(topic)
            if paced:
                waited = self._await_answer(want, self.sent)
                if waited is None:
                    return 1
                max_wait = max(max_wait, waited)
        for p in self.pubs.values():
            p.wait_for_all_acked(Duration(seconds=5.0))
        if not scan.complete:
            print(
                f"replay: error: {args.bag} is damaged ({scan.error}); replayed the {self.sent} messages "
                "before the damage",
                file=sys.stderr,
            )
            return 1
        paced_note = f", longest wait for a paced answer {1e3 * max_wait:.1f} ms" if args.pace_by else ""
        print(f"replay: {self.sent} messages from {args.bag}{paced_note}")
        return 0


def _replay(args: argparse.Namespace, topics: list[str], types: dict[str, str], remap: dict[str, str]) -> int:
    from rclpy.executors import ExternalShutdownException

    replayer = _Replayer(args, topics, types, remap)
    try:
        return replayer.run() if replayer.wait_for_peers() else 1
    except (KeyboardInterrupt, ExternalShutdownException):  # Ctrl-C: rclpy's handler shuts down
        print(f"replay: interrupted after {replayer.sent} messages", file=sys.stderr)
        return 130
    finally:
        replayer.close()


if __name__ == "__main__":
    sys.exit(main())
