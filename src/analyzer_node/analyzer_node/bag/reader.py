"""Reading bags whole (deserialized, with rosbags) and recovering what a damaged one still holds."""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_types_from_msg, get_typestore

from analyzer_node.bag.errors import BagError
from analyzer_node.bag.mcap_scan import RawScan, scan_raw
from analyzer_node.bag.types import BASE_STORE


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


def recover_bag(bag: str | Path, out: str | Path) -> dict[str, Any]:
    """Write every message still readable from a damaged bag (no or stale metadata.yaml,
    truncated .mcap) into a new, valid bag ``out``; the damaged bag is left untouched."""
    out = Path(out)
    if out.exists():
        raise BagError(f"recovery output {str(out)!r} already exists; choose a new directory")
    scan = RawScan()
    writer: Writer | None = None
    conns: dict[str, Any] = {}
    store = get_typestore(BASE_STORE)
    counts: dict[str, int] = {}
    try:
        for topic, msgtype, msgdef, t_ns, raw in scan_raw(bag, scan):
            if writer is None:
                writer = Writer(out, version=9, storage_plugin=StoragePlugin.MCAP)
                writer.open()
            if topic not in conns:
                if msgtype not in store.types:
                    store.register(get_types_from_msg(msgdef, msgtype))  # schema text from the file itself
                conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(conns[topic], t_ns, raw)
            counts[topic] = counts.get(topic, 0) + 1
    finally:
        if writer is not None:
            writer.close()
    return {
        "recovered": sum(counts.values()),
        "topics": counts,
        "complete": scan.complete,
        "error": scan.error,
        "out": str(out) if writer is not None else None,
    }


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
