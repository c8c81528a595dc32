"""Incremental rosbag2/MCAP writing of raw CDR messages, with rosbags' writer, in the
metadata version a distro's rosbag2 writes (:data:`METADATA_VERSIONS`)."""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rosbags.rosbag2 import StoragePlugin, Writer

from analyzer_node.bag.errors import BagError
from analyzer_node.bag.types import make_typestore

#: The metadata.yaml version each distro's rosbag2 writes: Humble (0.15.x) 5, its offered QoS one
#: YAML string with numeric policies; Jazzy (0.26.x, since ros2/rosbag2#1476) and Kilted 9, the
#: QoS a list with policy names. A reader takes its own version and older ones: Humble's stops
#: at 9's QoS list ("bad conversion"), so a bag for Humble is written as 5.
METADATA_VERSIONS = {"humble": 5, "jazzy": 9, "kilted": 9}
WRITABLE_VERSIONS = tuple(sorted(set(METADATA_VERSIONS.values())))


def default_metadata_version() -> int:
    """The version the active distro's rosbag2 writes (``ROS_DISTRO``; the wheels': Kilted's)."""
    import os

    return METADATA_VERSIONS.get(os.environ.get("ROS_DISTRO", "kilted"), 9)


@functools.lru_cache(maxsize=4)
def _store(msgdefs: tuple[tuple[str, str], ...]) -> Any:
    """The writer's type store for these definitions, parsed once per process (a recorder that
    writes run after run: 20-40 ms a bag otherwise); writers only read it."""
    return make_typestore(dict(msgdefs))


class BagWriter:
    """Incremental rosbag2/MCAP writer of raw CDR messages for a fixed set of topics.

    A chunk is closed and handed to the OS every ``chunk_messages`` messages and on
    :meth:`flush`, so a crash loses at most the pending chunk; :meth:`close` writes the MCAP
    summary and metadata.yaml.
    """

    def __init__(
        self,
        path: str | Path,
        topics: dict[str, str],
        msgdefs: dict[str, str] | None = None,
        custom_data: dict[str, str] | None = None,
        chunk_messages: int = 256,
        qos_of: Callable[[str], list[Any]] | None = None,
        version: int = 9,
    ) -> None:
        self.path = Path(path)
        if version not in WRITABLE_VERSIONS:
            writes = ", ".join(f"{d} {v}" for d, v in METADATA_VERSIONS.items())
            raise BagError(
                f"metadata version {version} refused: expected one of "
                f"{', '.join(map(str, WRITABLE_VERSIONS))} (what rosbag2 writes: {writes})"
            )
        self.version = version
        if chunk_messages < 0:
            raise BagError(
                f"chunk_messages must be >= 0 (0: only rosbags' 1 MiB chunks), got {chunk_messages}"
            )
        self.chunk_messages = int(chunk_messages)
        if self.path.exists():
            raise BagError(f"bag output {str(self.path)!r} already exists; choose a new directory")
        store = _store(tuple(sorted((msgdefs or {}).items())))
        unknown = sorted(t for t in set(topics.values()) if t not in store.types)
        if unknown:
            raise BagError(
                f"unknown message types {unknown}; expected standard Kilted types or given .msg definitions"
            )
        blocking = next((p for p in self.path.parents if p.exists()), None)
        if blocking is not None and not blocking.is_dir():  # mkdir would say "File exists"
            raise BagError(
                f"cannot create bag {str(self.path)!r}: Not a directory: {str(blocking)!r} is a file"
            )
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            # version 5 is 8's layout (the QoS a string of numeric policies) under its own number
            self._writer = Writer(
                self.path, version=9 if version >= 9 else 8, storage_plugin=StoragePlugin.MCAP
            )
            self._writer.open()
        except OSError as exc:  # under a file, unwritable, a full disk: said with the path
            raise BagError(f"cannot create bag {str(self.path)!r}: {exc.strerror or exc}") from exc
        # A topic's connection is made at its first message (or at close): by then its publishers
        # are known, and ``qos_of`` gives their offered QoS for the metadata and the MCAP channel.
        self._topics, self._store, self._qos_of = dict(topics), store, qos_of
        self._conns: dict[str, Any] = {}
        for key, value in (custom_data or {}).items():
            self._writer.set_custom_data(key, value)
        self.counts = dict.fromkeys(topics, 0)
        self._unflushed = 0
        self.closed = False

    def _conn(self, topic: str) -> Any:
        conn = self._conns.get(topic)
        if conn is None:
            qos = self._qos_of(topic) if self._qos_of is not None else []
            conn = self._conns[topic] = self._writer.add_connection(
                topic, self._topics[topic], typestore=self._store, offered_qos_profiles=qos
            )
        return conn

    def write(self, topic: str, t_ns: int, raw: bytes) -> None:
        """Append one serialized message received at ``t_ns``."""
        self._writer.write(self._conn(topic), t_ns, bytes(raw))
        self.counts[topic] += 1
        self._unflushed += 1
        if self.chunk_messages and self._unflushed >= self.chunk_messages:
            self.flush()

    def flush(self) -> int:
        """Close the pending MCAP chunk and hand it to the OS, so a crash after this call
        loses nothing written before it; returns the number of messages flushed."""
        storage: Any = self._writer.storage  # rosbags' MCAP storage writer (its chunk API is not typed)
        n, self._unflushed = self._unflushed, 0
        if n and storage is not None:
            storage.close_chunk()  # rosbags' MCAP writer: one complete chunk record per call
            storage.bio.flush()
        return n

    def close(self) -> None:
        """Finish the MCAP file and write metadata.yaml."""
        if not self.closed:
            self.closed = True
            for topic in self._topics:  # a topic without messages is still listed
                self._conn(topic)
            self._writer.close()
            if self.version < 8:
                _renumber(self.path / "metadata.yaml", self.version)


def _renumber(path: Path, version: int) -> None:
    """metadata.yaml of version 8 given an older version number; the keys later versions added
    (custom_data, ros_distro, type_description_hash) stay: an older reader skips keys it does
    not know, and the analysis reads the run configuration from custom_data."""
    text = path.read_text()
    if text.count("\n  version: 8\n") != 1:
        raise BagError(
            f"{str(path)!r}: unexpected metadata layout from rosbags; cannot write version {version}"
        )
    path.write_text(text.replace("\n  version: 8\n", f"\n  version: {version}\n"))
