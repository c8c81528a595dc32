"""A node built in the test process (no transport): its callbacks called with messages, its
publishes captured, in the domain the test leased. For property tests that drive a node's own
code with thousands of inputs."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import rclpy
import yaml

from planar_quad_common import worker


class Captured:
    """A stand-in publisher: what the node published, in order."""

    def __init__(self, topic_name: str = "captured") -> None:
        self.topic_name = topic_name
        self.sent: list[Any] = []

    def publish(self, msg: Any) -> None:
        self.sent.append(msg)

    def get_subscription_count(self) -> int:
        return 1


@contextlib.contextmanager
def in_process(cls: type, params: dict[str, Any], domain: int, tmp: Path) -> Iterator[Any]:
    """``cls()`` built with ``params`` (written to a params file, as the launcher does), in its
    own rclpy context on ``domain``; destroyed and the context shut down afterwards."""
    pfile = tmp / f"{cls.__name__}.params.yaml"
    pfile.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}, sort_keys=True))
    rclpy.init(domain_id=domain)
    worker.NODE_ARGS = ["--ros-args", "--params-file", str(pfile)]
    node = None
    try:
        node = cls()
        yield node
    finally:
        worker.NODE_ARGS = None
        if node is not None:
            node.destroy_node()
        rclpy.shutdown()
