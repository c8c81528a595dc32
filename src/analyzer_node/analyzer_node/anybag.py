"""Any robot's bag, decoded through the bag's own schemas: topics, types and numeric fields by
path. No rclpy, no hard-coded message types.

A bag is a rosbag2 directory (metadata.yaml of versions 5-9, MCAP or SQLite storage, read with
rosbags, whose reader registers the types the bag defines), or MCAP files without metadata.yaml
(one ``.mcap`` file, or a directory of them, read with ``mcap`` and ``mcap-ros2-support``, which
decode from the schemas stored in the file). Field paths name numeric leaves with dots and
indices: ``twist.twist.linear.x``, ``data[2]``; a path ending at a sub-message or an array takes
every numeric leaf under it, in definition order.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from analyzer_node.bag.errors import BagError
from analyzer_node.bag.metadata import read_metadata

_STEP = re.compile(r"^([A-Za-z_]\w*)(?:\[(\d+)\])?$")
_LEAF = re.compile(r"^(.*?)(?:\[(\d+)\])?$")  # a leaf path: its base and its last index
_NAME = re.compile(r"^[A-Za-z_]\w*$")


@dataclass(frozen=True)
class TopicSpec:
    """``TOPIC[:FIELD,FIELD...]`` of the command line: a topic and the field paths to read (none:
    every numeric leaf but headers and covariances)."""

    topic: str
    fields: tuple[str, ...] = ()

    @staticmethod
    def parse(text: str) -> TopicSpec:
        topic, _, fields = text.partition(":")
        if not topic.startswith("/"):
            raise BagError(f"topic {topic!r} in {text!r}: expected an absolute name such as /cmd_vel")
        return TopicSpec(topic, tuple(f.strip() for f in fields.split(",") if f.strip()))


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool)


def _fields_of(msg: Any) -> list[str]:
    slots = getattr(msg, "__slots__", None) or getattr(msg, "__dataclass_fields__", None)
    if slots is None:
        return [k for k in vars(msg) if not k.startswith("_")] if hasattr(msg, "__dict__") else []
    return [s.lstrip("_") for s in slots if not s.startswith("__")]


def leaves(msg: Any, prefix: str = "", skip_meta: bool = True) -> list[str]:
    """Every numeric leaf path under ``msg`` in definition order (headers, stamps and
    covariances left out when ``skip_meta``)."""
    out: list[str] = []
    for name in _fields_of(msg):
        if skip_meta and (name in ("header", "stamp") or "covariance" in name):
            continue
        v = getattr(msg, name, None)
        path = f"{prefix}{name}"
        if _is_number(v):
            out.append(path)
        elif isinstance(v, list | tuple | np.ndarray):
            arr = np.asarray(v)
            if arr.dtype.kind in "iuf":
                out += [f"{path}[{i}]" for i in range(arr.size)]
        elif v is not None and not isinstance(v, str | bytes):
            out += leaves(v, path + ".", skip_meta)
    return out


def _resolve(msg: Any, path: str) -> Any:
    """What sits at ``path``; BagError naming the step and what that level has."""
    v = msg
    for step in path.split("."):
        m = _STEP.match(step)
        if m is None or not hasattr(v, m.group(1)):
            have = ", ".join(_fields_of(v)) or "no fields"
            raise BagError(f"field path {path!r}: no field {step!r} here; this level has: {have}")
        v = getattr(v, m.group(1))
        if m.group(2) is not None:
            i, n = int(m.group(2)), len(v)
            if i >= n:
                raise BagError(f"field path {path!r}: index {i} outside the {n} values of {m.group(1)}")
            v = v[i]
    return v


def value_at(msg: Any, path: str) -> float:
    """The number at ``path``; BagError naming the path and what the message has there."""
    v = _resolve(msg, path)
    if not _is_number(v):
        raise BagError(
            f"field path {path!r} is not a number but a {type(v).__name__}; under it: {expand(msg, (path,))}"
        )
    return float(v)


def expand(msg: Any, paths: tuple[str, ...]) -> list[str]:
    """Field paths to numeric leaves: each path as given if it names a number, else every leaf
    under it (a sub-message or an array); no paths: every leaf of the message."""
    if not paths:
        return leaves(msg)
    out: list[str] = []
    for p in paths:
        v = _resolve(msg, p)
        if _is_number(v):
            out.append(p)
        elif isinstance(v, list | tuple | np.ndarray):
            out += [f"{p}[{i}]" for i in range(len(v))]
        else:
            found = leaves(v, p + ".", skip_meta=False)
            if not found:
                raise BagError(f"field path {p!r} names a {type(v).__name__} without numbers")
            out += found
    return out


def offered_qos(metadata: dict[str, Any]) -> dict[str, list[dict[str, Any]]]:
    """Each topic's offered QoS profiles from rosbag2 metadata: a YAML string (versions up to 8)
    or a list (version 9)."""
    import yaml

    out = {}
    for t in metadata.get("topics_with_message_count") or []:
        meta = t.get("topic_metadata", {})
        q = meta.get("offered_qos_profiles", [])
        if isinstance(q, str):
            q = yaml.safe_load(q) if q.strip() else []
        out[str(meta.get("name"))] = list(q or [])
    return out


class AnyBag:
    """One bag: its topics with their types, and decoded messages of chosen topics in time order."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f"bag {str(self.path)!r} does not exist")
        self.metadata: dict[str, Any] = {}
        self.rosbag2 = False  # read with rosbags (SQLite storage); MCAP storage is read by topic
        if self.path.is_dir() and (self.path / "metadata.yaml").exists():
            self.metadata = read_metadata(self.path)
            storage = str(self.metadata.get("storage_identifier", ""))
            if storage != "mcap":
                self.rosbag2, self.files = True, []
            else:  # rosbags maps MCAP channels to the metadata's order; another writer's need not match
                rel = self.metadata.get("relative_file_paths") or []
                self.files = [self.path / r for r in rel] or sorted(self.path.glob("*.mcap"))
                missing = [str(f) for f in self.files if not f.exists()]
                if missing:
                    raise BagError(
                        f"{str(self.path)!r}: metadata.yaml names files that are missing: {missing}"
                    )
        elif self.path.is_file():
            self.files = [self.path]
        else:
            self.files = sorted(self.path.glob("*.mcap"))
            if not self.files:
                raise BagError(f"{str(self.path)!r} has neither metadata.yaml nor .mcap files: not a bag")
        self.topics = self._topics()
        self.offered_qos = offered_qos(self.metadata)

    def _topics(self) -> dict[str, str]:
        if self.rosbag2:
            with self._rosbags() as reader:
                return {c.topic: c.msgtype for c in reader.connections}
        from mcap.reader import make_reader

        out: dict[str, str] = {}
        for f in self.files:
            with f.open("rb") as fh:
                summary = make_reader(fh).get_summary()
                if summary is None:
                    raise BagError(f"{str(f)!r} has no MCAP summary (a file cut short: run recover first)")
                for ch in summary.channels.values():
                    out[ch.topic] = summary.schemas[ch.schema_id].name if ch.schema_id else "?"
        return out

    @contextmanager
    def _rosbags(self) -> Iterator[Any]:
        from rosbags.highlevel import AnyReader, AnyReaderError
        from rosbags.typesys import Stores, get_typestore

        reader = AnyReader([self.path], default_typestore=get_typestore(Stores.ROS2_KILTED))
        try:
            reader.open()
        except AnyReaderError as exc:  # bad metadata, missing storage files, unknown types
            raise BagError(f"{str(self.path)!r}: rosbags cannot open it: {exc}") from None
        try:
            yield reader
        finally:
            reader.close()

    def check(self, topic: str) -> None:
        if topic not in self.topics:
            have = ", ".join(f"{t} ({ty})" for t, ty in sorted(self.topics.items()))
            raise BagError(f"{str(self.path)!r} has no topic {topic!r}; it has: {have}")

    def messages(self, topics: list[str]) -> Iterator[tuple[str, int, Any]]:
        """``(topic, receive time ns, decoded message)`` of ``topics``, in the order written
        (MCAP storage; rosbag2's SQLite storage: in time order). MCAP files are scanned with
        rosbags' reader and decoded by rosbags from the schemas stored in each file (the
        ``mcap`` library's decoder where rosbags cannot read the file: not the ros2 profile)."""
        for t in topics:
            self.check(t)
        kinds: dict[str, str] = {}
        if self.rosbag2:
            with self._rosbags() as reader:
                conns = [c for c in reader.connections if c.topic in topics]
                for conn, t_ns, raw in reader.messages(connections=conns):
                    self._one_type(kinds, conn.topic, conn.msgtype, t_ns)
                    yield conn.topic, int(t_ns), reader.deserialize(raw, conn.msgtype)
            return
        for f in self.files:
            yield from self._mcap_messages(f, topics, kinds)

    def _mcap_messages(
        self, f: Path, topics: list[str], kinds: dict[str, str]
    ) -> Iterator[tuple[str, int, Any]]:
        from rosbags.rosbag2.errors import ReaderError
        from rosbags.rosbag2.storage_mcap import McapReader

        reader = McapReader(f)
        try:
            reader.open()
        except ReaderError:  # not the ros2 profile (or damaged): the mcap library decodes it
            yield from self._mcap_library_messages(f, topics, kinds)
            return
        try:
            conns = [c for c in reader.connections if c.topic in topics]
            deserialize = _typestore(f, conns).deserialize_cdr
            types: dict[str, set[str]] = {}
            for c in conns:
                types.setdefault(c.topic, set()).add(c.msgtype)
            # one type per topic, in this file and the ones before: no check per message
            checked = all(len(v) == 1 and kinds.get(t, next(iter(v))) in v for t, v in types.items())
            if checked:
                for t, v in types.items():
                    kinds.setdefault(t, next(iter(v)))
            for conn, t_ns, raw in reader.messages_scan(conns):  # in the order written
                if not checked:
                    self._one_type(kinds, conn.topic, conn.msgtype, t_ns)
                yield conn.topic, t_ns, deserialize(raw, conn.msgtype)
        except ReaderError as exc:  # a record that does not parse (a damaged file)
            raise BagError(f"{str(f)!r}: rosbags cannot read it past a damaged record: {exc}") from None
        finally:
            reader.close()

    def _mcap_library_messages(
        self, f: Path, topics: list[str], kinds: dict[str, str]
    ) -> Iterator[tuple[str, int, Any]]:
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory

        with f.open("rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            # in the order written, so a clock that went backwards shows (time order would
            # interleave two episodes silently)
            for schema, channel, message, decoded in reader.iter_decoded_messages(
                topics=topics, log_time_order=False
            ):
                self._one_type(kinds, channel.topic, schema.name if schema else "?", message.log_time)
                yield channel.topic, int(message.log_time), decoded

    def _one_type(self, kinds: dict[str, str], topic: str, kind: str, t_ns: int) -> None:
        """BagError when ``topic`` turns out to hold a second message type."""
        if kinds.setdefault(topic, kind) != kind:
            raise BagError(
                f"{str(self.path)!r}: topic {topic} holds two message types, {kinds[topic]} and {kind} "
                f"(at t = {int(t_ns)} ns); expected one per topic"
            )


def _typestore(f: Path, conns: list[Any]) -> Any:
    """A rosbags type store of the message definitions an MCAP file stores for ``conns``;
    BagError naming a channel that stores none."""
    from rosbags.interfaces import MessageDefinitionFormat
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    typs: dict[str, Any] = {}
    for c in conns:
        if c.msgdef.format == MessageDefinitionFormat.MSG:
            typs.update(get_types_from_msg(c.msgdef.data, c.msgtype))
        elif c.msgdef.format == MessageDefinitionFormat.IDL:
            sep = "=" * 80 + "\n"
            data = c.msgdef.data
            for part in data.split(sep)[1:] if data.startswith(f"{sep}IDL: ") else [data]:
                typs.update(get_types_from_idl(part.split("\n", 1)[1] if part.startswith("IDL: ") else part))
        else:
            raise BagError(
                f"{str(f)!r}: channel {c.topic} ({c.msgtype}) stores no message definition; expected a "
                "ros2msg or ros2idl schema to decode it by"
            )
    store = get_typestore(Stores.EMPTY)
    store.register(typs)
    return store


class FieldReader:
    """The numbers at a topic's leaf paths (from :func:`expand`), read from each message by
    ``operator.attrgetter`` (whole arrays as they are), and a chunk of rows as one array."""

    def __init__(self, paths: list[str]) -> None:
        import operator

        self.paths = paths
        parsed = [_LEAF.match(p).groups() for p in paths]  # type: ignore[union-attr]
        simple = all("[" not in base and all(_NAME.match(s) for s in base.split(".")) for base, _ in parsed)
        self.bases = list(dict.fromkeys(base for base, _ in parsed))
        self.index = [(self.bases.index(base), None if i is None else int(i)) for base, i in parsed]
        self.whole = simple and len(self.bases) == 1 and self.index == [(0, k) for k in range(len(paths))]
        self.scalars = simple and all(i is None for _, i in self.index)
        get = operator.attrgetter(*self.bases) if simple else None
        if self.whole or (self.scalars and len(self.bases) > 1):
            self.read: Callable[[Any], Any] = get  # type: ignore[assignment]
        elif self.scalars:
            self.read = lambda msg: (get(msg),)  # type: ignore[misc]
        elif simple:
            one = len(self.bases) == 1
            idx = self.index

            def read(msg: Any) -> list[Any]:
                vals = (get(msg),) if one else get(msg)  # type: ignore[misc]
                return [vals[b] if i is None else vals[b][i] for b, i in idx]

            self.read = read
        else:
            self.read = lambda msg: [_resolve(msg, p) for p in paths]

    def __call__(self, msg: Any) -> Any:
        try:
            return self.read(msg)
        except (IndexError, AttributeError):
            return [value_at(msg, p) for p in self.paths]  # the error naming the path

    def array(self, rows: list[Any]) -> np.ndarray:
        """``(len(rows), len(paths))`` floats; BagError naming the path when an array of a later
        message is shorter than the first message's."""
        k = len(self.paths)
        if self.whole:
            lens = np.fromiter(map(len, rows), dtype=np.int64, count=len(rows))
            if (lens < k).any():
                i = int(np.argmax(lens < k))
                raise BagError(
                    f"field path {self.paths[-1]!r}: index {k - 1} outside the {int(lens[i])} values of "
                    f"{self.bases[0].rpartition('.')[2]}"
                )
            if (lens > k).any():
                rows = [r[:k] for r in rows]
        try:
            return np.array(rows, dtype=float).reshape(len(rows), k)
        except (TypeError, ValueError):
            for r in rows:  # the first value that is not a number, by its path
                for p, v in zip(self.paths, r, strict=True):
                    if not _is_number(v):
                        raise BagError(f"field path {p!r} is not a number but a {type(v).__name__}") from None
            raise
