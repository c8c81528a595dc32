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
import importlib
import sys
import time
from pathlib import Path

from analyzer_node.bag_io import BagError, read_metadata, scan_raw
from analyzer_node.cdr import decode_command_tuple
from analyzer_node.records import HANDSHAKE_EPISODE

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
    timing.add_argument("--pace-by", default=None, help="wait for one message on this topic per replayed message")
    ap.add_argument("--remap", nargs="*", default=[], help="FROM:=TO topic renames")
    ap.add_argument("--wait-for-subscribers", type=int, default=1, help="subscribers per topic before starting")
    ap.add_argument("--timeout", type=float, default=30.0, help="seconds to wait for subscribers / each paced answer")
    args = ap.parse_args(argv)
    if args.rate is not None and not args.rate > 0:
        print(f"replay: error: --rate must be > 0, got {args.rate}", file=sys.stderr)
        return 2
    try:
        meta = read_metadata(args.bag)
    except BagError as exc:
        print(f"replay: error: {exc}", file=sys.stderr)
        return 2
    types = {t["topic_metadata"]["name"]: t["topic_metadata"]["type"] for t in meta.get("topics_with_message_count", [])}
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


def _replay(args, topics, types, remap) -> int:
    import rclpy
    from rclpy.duration import Duration
    from rclpy.executors import SingleThreadedExecutor

    from quad_sim.ros_util import LATCHED_QOS, STREAM_QOS

    rclpy.init()
    node = rclpy.create_node("replay")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    pubs = {t: node.create_publisher(_msg_class(types[t]), remap.get(t, t),
                                     LATCHED_QOS if types[t] in LATCHED_TYPES else STREAM_QOS) for t in topics}
    answered: set = set()  # (episode, step) of answers, or a running count for other types
    pace_sub = None
    if args.pace_by:
        pace_type_name = types.get(args.pace_by, types[topics[-1]])
        counted_answers = pace_type_name in COUNTED_TYPES

        def on_answer(raw: bytes) -> None:
            answered.add(decode_command_tuple(raw)[:2] if counted_answers else len(answered))

        pace_sub = node.create_subscription(_msg_class(pace_type_name), args.pace_by, on_answer, STREAM_QOS, raw=True)
    try:
        deadline = time.monotonic() + args.timeout
        while any(p.get_subscription_count() < args.wait_for_subscribers for p in pubs.values()) or (
                pace_sub is not None and pace_sub.get_publisher_count() < 1):
            ex.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline:
                waiting = [t for t, p in pubs.items() if p.get_subscription_count() < args.wait_for_subscribers]
                print(f"replay: error: peers missing within {args.timeout} s: subscribers on {waiting}, "
                      f"publisher on {args.pace_by or '-'}", file=sys.stderr)
                return 1
        paced = next((t for t in topics if t != args.pace_by and types[t] not in LATCHED_TYPES), None)
        sent, t0_wall, t0_bag, max_wait = 0, None, None, 0.0
        warmed: set[str] = set()
        for topic, _, _, t_ns, raw in scan_raw(args.bag):
            if topic not in pubs or (types[topic] in COUNTED_TYPES and decode_command_tuple(raw)[0] == HANDSHAKE_EPISODE):
                continue  # start-up handshake traffic belongs to the recorded run, not to its data
            if args.rate is not None:
                if t0_wall is None:
                    t0_wall, t0_bag = time.monotonic(), t_ns
                due = t0_wall + (t_ns - t0_bag) / 1e9 / args.rate
                while time.monotonic() < due:
                    ex.spin_once(timeout_sec=max(0.0, min(0.01, due - time.monotonic())))
            if args.pace_by and topic == paced:
                want = decode_command_tuple(raw)[:2] if types[topic] in COUNTED_TYPES else len(answered)
            pubs[topic].publish(bytes(raw))
            sent += 1
            if topic not in warmed and topic != paced:
                # The first sample on a fresh channel can be dropped while the subscriber is still
                # discovering this writer; in-order reliable delivery would then hold back every
                # later sample until the heartbeat repair (seconds). Pay that once, here.
                pubs[topic].wait_for_all_acked(Duration(seconds=args.timeout))
                warmed.add(topic)
            if args.pace_by and topic == paced:
                t_wait = time.monotonic()
                deadline = t_wait + args.timeout
                while want not in answered:
                    ex.spin_once(timeout_sec=0.01)
                    if time.monotonic() > deadline:
                        print(f"replay: error: no message on {args.pace_by} within {args.timeout} s after "
                              f"message {sent}", file=sys.stderr)
                        return 1
                max_wait = max(max_wait, time.monotonic() - t_wait)
        for p in pubs.values():
            p.wait_for_all_acked(Duration(seconds=5.0))
        paced_note = f", longest wait for a paced answer {1e3 * max_wait:.1f} ms" if args.pace_by else ""
        print(f"replay: {sent} messages from {args.bag}{paced_note}")
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
