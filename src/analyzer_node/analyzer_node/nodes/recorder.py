"""Recorder node: writes the graph's topics, as received (raw CDR), into a rosbag2/MCAP bag.

The run configuration given in ``metadata_json`` goes into the bag's metadata. On SIGINT or
SIGTERM, or after the last episode ends when ``stop_on_run_end`` is set, it drains what is
still queued and closes the bag, so metadata.yaml is always written on a clean stop.
"""

from __future__ import annotations

import importlib
import json
import time
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from std_msgs.msg import Bool

from analyzer_node.bag import CONFIG_KEY, BagWriter, load_msgdefs
from analyzer_node.bag.writer import METADATA_VERSIONS, WRITABLE_VERSIONS, default_metadata_version
from planar_quad_common import protocol
from planar_quad_common.node import ManagedNode, run_node
from planar_quad_common.params import (
    ParamSpec,
    Ranged,
    declare_params,
    int_in,
    number_in,
    parse_topic_counts,
    parsed_by,
    topic_counts_check,
)
from planar_quad_common.qos import LATCHED_QOS, latched_qos, stream_qos
from planar_quad_msgs.msg import EpisodeInfo


def _json_check(v: object) -> str | None:
    try:
        value = json.loads(str(v) or "{}")
    except json.JSONDecodeError as exc:
        return f"expected a JSON object: {exc}"
    return None if isinstance(value, dict) else f"expected a JSON object, got {_json_kind(value)}"


def _json_kind(value: object) -> str:
    if isinstance(value, list):
        return "an array"
    if isinstance(value, str):
        return "a string"
    if value is None:
        return "null"
    return "a boolean" if isinstance(value, bool) else "a number"


#: The topics a bare entry may name: the quadrotor's graph and a Gymnasium plant's.
KNOWN_TOPICS = {**protocol.GRAPH_TOPICS, **protocol.GYM_GRAPH_TOPICS}


def parse_topics(entries: list[str]) -> dict[str, str]:
    """``["/topic=pkg/msg/Type", ...]`` to ``{topic: type}``; a bare topic takes the graph's type."""
    out: dict[str, str] = {}
    for e in entries:
        name, _, ty = str(e).partition("=")
        name = name.strip()
        ty = ty.strip() or KNOWN_TOPICS.get(name, "")
        if not name or not ty or ty.count("/") != 2:
            raise ValueError(
                f"topic entry {e!r}: expected '/topic=pkg/msg/Type' or one of {sorted(KNOWN_TOPICS)}"
            )
        out[name] = ty
    return out


PARAMS = [
    ParamSpec(
        "output",
        "",
        "Bag directory to create (must not exist).",
        lambda v: None if str(v).strip() else "expected a directory path",
        True,
    ),
    ParamSpec(
        "topics",
        sorted(protocol.GRAPH_TOPICS),
        "Topics to record: '/topic' (graph type) or '/topic=pkg/msg/Type'.",
        parsed_by(parse_topics),
        True,
    ),
    ParamSpec(
        "metadata_json",
        "{}",
        "Run configuration (JSON) stored in the bag's metadata custom_data.",
        _json_check,
        True,
    ),
    ParamSpec(
        "stop_on_run_end", False, "Stop once the EpisodeInfo of the run's last episode reports its end."
    ),
    ParamSpec(
        "flush_period",
        0.1,
        "Seconds between chunk flushes, in [0, 3600]: a crash loses at most this much (0 = off).",
        number_in(0.0, 3600.0),
        True,
    ),
    ParamSpec(
        "chunk_messages",
        32,
        "Messages per MCAP chunk, in [0, 1000000]: a crash loses at most one chunk (0 = 1 MiB chunks).",
        int_in(0, 1_000_000),
        True,
    ),
    ParamSpec(
        "drain_seconds",
        0.5,
        "On stop, keep taking queued messages until none came for this long.",
        number_in(0.0, 10.0),
    ),
    ParamSpec(
        "drain_timeout",
        5.0,
        "On stop, close the bag after at most this long even if messages keep "
        "coming (a publisher that never stops must not keep the bag from being finished).",
        number_in(0.0, 60.0),
    ),
    ParamSpec(
        "expected_publishers",
        Parameter.Type.STRING_ARRAY,
        "'topic=N': publish true on the latched "
        "'recorder/ready' once each topic has N matched publishers (so a run can wait for the recorder).",
        topic_counts_check,
        True,
    ),
    ParamSpec(
        "expected_messages",
        Parameter.Type.STRING_ARRAY,
        "Topics that must each have delivered a message (a start-up probe) before 'recorder/ready' "
        "reads true: proof that every writer on them reaches the recorder, which a matched publisher "
        "seen from the recorder's side is not (the writer may not have matched the recorder yet).",
        None,
        True,
    ),
    ParamSpec(
        "queue_depth",
        1000,
        "Subscription history depth (KEEP_LAST) per topic, in [1, 100000].",
        int_in(1, 100_000),
        True,
    ),
    ParamSpec(
        "metadata_version",
        0,
        "metadata.yaml version: 0 = what the active distro's rosbag2 writes (ROS_DISTRO; the wheels: "
        "Kilted's), or "
        + ", ".join(
            f"{v} ({', '.join(d for d, w in METADATA_VERSIONS.items() if w == v)})" for v in WRITABLE_VERSIONS
        )
        + " for a reader on that distro (docs/analysis.md).",
        Ranged(
            lambda v: (
                None
                if isinstance(v, int) and not isinstance(v, bool) and v in (0, *WRITABLE_VERSIONS)
                else f"expected 0 or one of {', '.join(map(str, WRITABLE_VERSIONS))}"
            ),
            f"0 or one of {', '.join(map(str, WRITABLE_VERSIONS))}",
        ),
        True,
    ),
]


def _msg_class(type_name: str):
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


class RecorderNode(ManagedNode):
    """Records raw messages of the configured topics into a rosbag2 directory."""

    def __init__(self) -> None:
        super().__init__("recorder")
        self.p = declare_params(self, PARAMS)
        topics = parse_topics(self.p["topics"])
        msg_dir = Path(get_package_share_directory("planar_quad_msgs")) / "msg"
        self.writer = BagWriter(
            self.p["output"],
            topics,
            msgdefs=load_msgdefs([msg_dir], "planar_quad_msgs"),
            custom_data={CONFIG_KEY: json.dumps(json.loads(self.p["metadata_json"] or "{}"), sort_keys=True)},
            chunk_messages=self.p["chunk_messages"],
            qos_of=self._offered_qos,
            version=self.p["metadata_version"] or default_metadata_version(),
        )
        streams = stream_qos(self.p["queue_depth"])
        self.t_last = time.monotonic()
        self.ended: set[tuple[int, int]] = set()
        self.subs = []
        for topic, ty in topics.items():
            # Episode info is latched; a fleet publishes one per rollout in a burst, so keep them all.
            qos = latched_qos(self.p["queue_depth"]) if ty.endswith("/EpisodeInfo") else streams
            self.subs.append(
                self.create_subscription(_msg_class(ty), topic, self._callback(topic, ty), qos, raw=True)
            )
        self.expected = parse_topic_counts(self.p["expected_publishers"] or [])
        unknown = sorted(set(self.expected) - set(topics))
        if unknown:
            raise ValueError(f"parameter expected_publishers names topics that are not recorded: {unknown}")
        self.awaited = set(self.p["expected_messages"] or [])
        unheard = sorted(self.awaited - set(topics))
        if unheard:
            raise ValueError(f"parameter expected_messages names topics that are not recorded: {unheard}")
        self.heard: set[str] = set()
        self.pub_ready = self.create_publisher(Bool, protocol.RECORDER_READY, LATCHED_QOS)
        self.pub_ready.publish(Bool(data=False))
        # (every 10 ms: a simulator waiting for "ready" waits at most that long for this check)
        self.ready_timer = (
            self.create_timer(0.01, self._check_ready) if self.expected or self.awaited else None
        )
        if self.p["flush_period"] > 0:
            self.flush_timer = self.create_timer(self.p["flush_period"], self.writer.flush)
        self.get_logger().info(f"recording {len(topics)} topics to {self.p['output']}")

    def _offered_qos(self, topic: str) -> list:
        """The QoS profiles the topic's publishers offer (rosbag2's ``offered_qos_profiles``)."""
        from analyzer_node.bag.qos import offered

        return [offered(info.qos_profile) for info in self.get_publishers_info_by_topic(topic)]

    def _check_ready(self) -> None:
        """Announce readiness once every expected publisher is matched on the recorder's side and
        every awaited topic delivered a message."""
        if self.ready_timer is None or self.ready_timer.is_canceled():
            return
        for sub in self.subs:
            need = self.expected.get(sub.topic_name, 0)
            if sub.get_publisher_count() < need:
                return
        if not self.awaited <= self.heard:
            return
        self.ready_timer.cancel()
        self.pub_ready.publish(Bool(data=True))
        self.get_logger().info("ready: all expected publishers matched")

    def _callback(self, topic: str, ty: str):
        is_info = ty.endswith("/EpisodeInfo")

        def on_msg(raw: bytes) -> None:
            self.writer.write(topic, time.time_ns(), raw)
            self.t_last = time.monotonic()
            if topic not in self.heard:
                self.heard.add(topic)
                if topic in self.awaited:
                    self._check_ready()  # at once, not at the check's next tick
            if is_info and self.p["stop_on_run_end"]:
                info = deserialize_message(raw, EpisodeInfo)
                if info.status != protocol.STATUS_STARTED:
                    self.ended.add((info.seed, info.episode))
                    if len(self.ended) >= info.n_episodes:
                        self.finished = True

        return on_msg

    def on_stop(self, executor) -> None:
        """Drain, then close the bag. The drain ends once ``drain_seconds`` passed without a
        message and a wait for one found none: a recorder descheduled for longer than the
        quiet window (a busy machine) still takes what had arrived meanwhile."""
        quiet = self.p["drain_seconds"]
        self.t_last = t0 = time.monotonic()
        while time.monotonic() - t0 < self.p["drain_timeout"]:
            before = self.t_last
            executor.spin_once(timeout_sec=min(0.02, max(quiet, 0.001)))
            if self.t_last == before and time.monotonic() - self.t_last >= quiet:
                break
        self.writer.close()
        total = sum(self.writer.counts.values())
        self.get_logger().info(f"bag closed: {total} messages {self.writer.counts}")


def main(args: list[str] | None = None) -> int:
    return run_node(RecorderNode, args, prog="recorder")


if __name__ == "__main__":
    raise SystemExit(main())
