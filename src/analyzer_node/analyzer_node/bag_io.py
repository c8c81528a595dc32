"""rosbag2 (MCAP storage) writing and reading with rosbags; no rclpy.

Bags are rosbag2 directories (metadata.yaml + .mcap) with ``ros2msg`` schemas and ``cdr``
messages, so rosbags and a real ``ros2 bag`` read them. The project's message types are
registered from their installed ``.msg`` text; a reader registers them from the bag itself.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import yaml
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

#: The graph's topics and their types: what the recorder records by default.
GRAPH_TOPICS: dict[str, str] = {
    "/quad/state": "planar_quad_msgs/msg/PlanarQuadState",
    "/quad/cmd_raw": "planar_quad_msgs/msg/RotorCommand",
    "/quad/cmd": "planar_quad_msgs/msg/RotorCommand",
    "/quad/suppressor/status": "planar_quad_msgs/msg/SuppressorStatus",
    "/quad/episode": "planar_quad_msgs/msg/EpisodeInfo",
    "/clock": "rosgraph_msgs/msg/Clock",
}
#: Key of the run configuration (JSON) in the bag's metadata custom_data.
CONFIG_KEY = "planar_quad.config"
BASE_STORE = Stores.ROS2_KILTED


class BagError(ValueError):
    """A bag cannot be written or read; the message says which and why."""


def load_msgdefs(msg_dirs: Iterable[Path], package: str) -> dict[str, str]:
    """``{'pkg/msg/Name': text}`` for every ``Name.msg`` in the given directories."""
    defs: dict[str, str] = {}
    for d in msg_dirs:
        for f in sorted(Path(d).glob("*.msg")):
            defs[f"{package}/msg/{f.stem}"] = f.read_text()
    return defs


def make_typestore(msgdefs: dict[str, str] | None = None) -> Any:
    """Kilted's standard types plus the given ``.msg`` definitions."""
    store = get_typestore(BASE_STORE)
    types: dict = {}
    for name, text in (msgdefs or {}).items():
        types.update(get_types_from_msg(text, name))
    if types:
        store.register(types)
    return store


class BagWriter:
    """Incremental rosbag2/MCAP writer of raw CDR messages for a fixed set of topics."""

    def __init__(
        self,
        path: str | Path,
        topics: dict[str, str],
        msgdefs: dict[str, str] | None = None,
        custom_data: dict[str, str] | None = None,
    ) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"bag output {str(self.path)!r} already exists; choose a new directory")
        store = make_typestore(msgdefs)
        unknown = sorted(t for t in set(topics.values()) if t not in store.types)
        if unknown:
            raise BagError(f"unknown message types {unknown}; expected standard Kilted types or given .msg definitions")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._conns = {t: self._writer.add_connection(t, ty, typestore=store) for t, ty in topics.items()}
        for key, value in (custom_data or {}).items():
            self._writer.set_custom_data(key, value)
        self.counts = dict.fromkeys(topics, 0)
        self.closed = False

    def write(self, topic: str, t_ns: int, raw: bytes) -> None:
        """Append one serialized message received at ``t_ns``."""
        self._writer.write(self._conns[topic], t_ns, bytes(raw))
        self.counts[topic] += 1

    def close(self) -> None:
        """Finish the MCAP file and write metadata.yaml."""
        if not self.closed:
            self.closed = True
            self._writer.close()


def read_metadata(bag: str | Path) -> dict:
    """The ``rosbag2_bagfile_information`` mapping of a bag directory's metadata.yaml."""
    path = Path(bag) / "metadata.yaml"
    if not path.exists():
        raise BagError(f"{str(Path(bag))!r} is not a rosbag2 directory: metadata.yaml is missing")
    try:
        return yaml.safe_load(path.read_text())["rosbag2_bagfile_information"]
    except (yaml.YAMLError, KeyError, TypeError) as exc:
        raise BagError(f"{str(path)!r} is not valid rosbag2 metadata: {exc}") from exc


def read_config(bag: str | Path) -> dict:
    """The run configuration stored in a bag's metadata custom_data (empty when absent)."""
    raw = (read_metadata(bag).get("custom_data") or {}).get(CONFIG_KEY)
    return json.loads(raw) if raw else {}


def _open(bag: str | Path) -> AnyReader:
    path = Path(bag)
    if not path.exists():
        raise BagError(f"bag {str(path)!r} does not exist")
    if path.is_dir() and not (path / "metadata.yaml").exists():
        raise BagError(f"{str(path)!r} is not a rosbag2 directory: metadata.yaml is missing")
    try:
        reader = AnyReader([path], default_typestore=get_typestore(BASE_STORE))
        reader.open()
    except Exception as exc:  # rosbags raises several types for damaged bags
        raise BagError(f"cannot open bag {str(path)!r}: {exc}") from exc
    return reader


def read_messages(bag: str | Path, topics: Iterable[str] | None = None) -> Iterator[tuple[str, int, Any]]:
    """Yield ``(topic, log_time_ns, message)`` in log-time order, deserialized."""
    reader = _open(bag)
    try:
        wanted = set(topics) if topics is not None else None
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        for conn, t_ns, raw in reader.messages(connections=conns):
            yield conn.topic, t_ns, reader.deserialize(raw, conn.msgtype)
    finally:
        reader.close()
