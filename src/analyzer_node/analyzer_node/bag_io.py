"""rosbag2 (MCAP storage) writing and reading with rosbags; no rclpy.

Bags are rosbag2 directories (metadata.yaml + .mcap) with ``ros2msg`` schemas and ``cdr``
messages, so rosbags and a real ``ros2 bag`` read them. The project's message types are
registered from their installed ``.msg`` text; a reader registers them from the bag itself.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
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
    "/quad/fleet/state": "planar_quad_msgs/msg/FleetState",
    "/quad/fleet/cmd_raw": "planar_quad_msgs/msg/FleetCommand",
    "/quad/fleet/cmd": "planar_quad_msgs/msg/FleetCommand",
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
    ) -> None:
        self.path = Path(path)
        if chunk_messages < 0:
            raise BagError(f"chunk_messages must be >= 0 (0: only rosbags' 1 MiB chunks), got {chunk_messages}")
        self.chunk_messages = int(chunk_messages)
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
        self._unflushed = 0
        self.closed = False

    def write(self, topic: str, t_ns: int, raw: bytes) -> None:
        """Append one serialized message received at ``t_ns``."""
        self._writer.write(self._conns[topic], t_ns, bytes(raw))
        self.counts[topic] += 1
        self._unflushed += 1
        if self.chunk_messages and self._unflushed >= self.chunk_messages:
            self.flush()

    def flush(self) -> int:
        """Close the pending MCAP chunk and hand it to the OS, so a crash after this call
        loses nothing written before it; returns the number of messages flushed."""
        storage = self._writer.storage
        n, self._unflushed = self._unflushed, 0
        if n and storage is not None:
            storage.close_chunk()  # rosbags' MCAP writer: one complete chunk record per call
            storage.bio.flush()
        return n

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
        loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml when present: ~10x faster
        return yaml.load(path.read_text(), Loader=loader)["rosbag2_bagfile_information"]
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


def mcap_files(bag: str | Path) -> list[Path]:
    """The .mcap files of a bag directory (or the file itself)."""
    path = Path(bag)
    files = [path] if path.is_file() else sorted(path.glob("*.mcap"))
    if not files:
        raise BagError(f"{str(path)!r} holds no .mcap file")
    return files


@dataclass
class RawScan:
    """Result of :func:`scan_raw`: whether the stream ended cleanly, and why not."""

    complete: bool = True
    error: str = ""
    messages: int = 0


_MCAP_MAGIC = b"\x89MCAP0\r\n"
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_DATA_END, _OP_FOOTER = 0x03, 0x04, 0x05, 0x06, 0x0F, 0x02
_REC = struct.Struct("<BQ")
_U16, _U32L, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_MSG_HEAD = struct.Struct("<HIQQ")  # channel_id, sequence, log_time, publish_time


def _mcap_string(buf: bytes, off: int) -> tuple[str, int]:
    n = _U32L.unpack_from(buf, off)[0]
    end = off + 4 + n
    if end > len(buf):
        raise ValueError(f"string of {n} bytes runs past its record")
    return buf[off + 4:end].decode(), end


def _decompress(kind: str, data: bytes, size: int) -> bytes:
    if kind == "":
        return data
    if kind == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if kind == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    raise ValueError(f"unsupported chunk compression {kind!r}; expected none, zstd or lz4")


def _mcap_records(buf: bytes, start: int, end: int, in_chunk: bool) -> Iterator[tuple[int, int, int]]:
    """``(opcode, content_start, content_end)`` of the records in ``buf[start:end]``."""
    off = start
    while off < end:
        if off + 9 > end:
            raise EOFError(f"record header cut at byte {off}")
        op, n = _REC.unpack_from(buf, off)
        body = off + 9
        if body + n > end:
            raise EOFError(f"{'chunk record' if in_chunk else 'record'} of {n} bytes at byte {off} runs past the end")
        yield op, body, body + n
        off = body + n


def scan_raw(bag: str | Path, scan: RawScan | None = None) -> Iterator[tuple[str, str, str, int, bytes]]:
    """Yield ``(topic, msgtype, msgdef, log_time_ns, cdr_bytes)`` record by record from the
    MCAP stream, in file order, without metadata.yaml and up to the first damaged or missing
    byte: what a crashed recorder left. ``scan.complete`` says whether the file ended cleanly.

    A small reader of the MCAP records this project needs (schema, channel, message, chunk;
    none/zstd/lz4 chunk compression; everything else skipped as the format allows), several
    times faster than the general readers on the graph's bags (bench/analysis_throughput.py)."""
    scan = scan if scan is not None else RawScan()
    schemas: dict[int, tuple[str, str]] = {}
    channels: dict[int, tuple[str, str, str]] = {}

    def records(buf: bytes, start: int, end: int, in_chunk: bool) -> Iterator[tuple[str, str, str, int, bytes]]:
        for op, lo, hi in _mcap_records(buf, start, end, in_chunk):
            if op == _OP_MESSAGE:
                cid, _seq, log_time, _pub = _MSG_HEAD.unpack_from(buf, lo)
                ch = channels.get(cid)
                if ch is not None:
                    scan.messages += 1
                    yield ch[0], ch[1], ch[2], log_time, buf[lo + 22:hi]
            elif op == _OP_CHUNK:
                size = _U64.unpack_from(buf, lo + 16)[0]
                kind, off = _mcap_string(buf, lo + 28)
                n = _U64.unpack_from(buf, off)[0]
                if off + 8 + n > hi:
                    raise ValueError(f"chunk at byte {lo} claims {n} bytes of records, more than it holds")
                data = _decompress(kind, buf[off + 8:off + 8 + n], size)
                yield from records(data, 0, len(data), True)
            elif op == _OP_SCHEMA:
                sid = _U16.unpack_from(buf, lo)[0]
                name, off = _mcap_string(buf, lo + 2)
                _enc, off = _mcap_string(buf, off)
                n = _U32L.unpack_from(buf, off)[0]
                schemas[sid] = (name, buf[off + 4:off + 4 + n].decode())
            elif op == _OP_CHANNEL:
                cid, sid = struct.unpack_from("<HH", buf, lo)
                topic, _off = _mcap_string(buf, lo + 4)
                name, text = schemas.get(sid, ("", ""))
                channels[cid] = (topic, name, text)
            elif op in (_OP_DATA_END, _OP_FOOTER) and not in_chunk:
                ended[0] = True
                return

    for f in mcap_files(bag):
        ended = [False]
        try:
            buf = f.read_bytes()
            if buf[:8] != _MCAP_MAGIC:
                raise ValueError(f"not an MCAP file (starts with {buf[:8]!r})")
            yield from records(buf, 8, len(buf), False)
            if not ended[0]:
                raise EOFError("the file ends without its data-end record (a recorder that did not close it)")
        except (ValueError, EOFError, OSError, struct.error, UnicodeDecodeError) as exc:
            scan.complete = False
            detail = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
            scan.error = f"{f.name}: stream ends early after {scan.messages} messages ({detail})"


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
    return {"recovered": sum(counts.values()), "topics": counts, "complete": scan.complete, "error": scan.error,
            "out": str(out) if writer is not None else None}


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
