"""Any robot's bag, decoded through the bag's own schemas: topics, types and numeric fields by
path. No rclpy, no hard-coded message types.

A bag is a rosbag2 directory (metadata.yaml of versions 5-9, MCAP or SQLite storage, read with
rosbags, whose reader registers the types the bag defines), or MCAP files without metadata.yaml
(one ``.mcap`` file, or a directory of them, read with ``mcap`` and ``mcap-ros2-support``, which
decode from the schemas stored in the file); field paths are those of :mod:`analyzer_node.foreign.fields`. An
MCAP file cut short or damaged (no readable summary) is read record by record up to the damage,
as the graph's own bags are, and the bag says so (:attr:`AnyBag.damage`); a channel that cannot
be decoded (no definition, one that does not parse or does not fit the bytes, not CDR) is that
bag's named error.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from analyzer_node.bag.decode import decoded as _decoded
from analyzer_node.bag.decode import store_of as _store_of
from analyzer_node.bag.decode import typestore as _typestore
from analyzer_node.bag.errors import BagError
from analyzer_node.bag.metadata import read_metadata
from planar_quad_common.excerpt import excerpt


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
        #: MCAP files without a readable summary (cut short, damaged): read up to the damage,
        #: record by record, and why (:attr:`damage` says it for the report).
        self.damaged: dict[Path, str] = {}
        self.topics = self._topics()
        self.offered_qos = offered_qos(self.metadata)

    @property
    def damage(self) -> list[str]:
        """What could not be read, file by file (empty: the whole bag was)."""
        return list(self.damaged.values())

    def _topics(self) -> dict[str, str]:
        if self.rosbag2:
            with self._rosbags() as reader:
                return {c.topic: c.msgtype for c in reader.connections}
        from mcap.reader import make_reader

        out: dict[str, str] = {}
        for f in self.files:
            try:
                with f.open("rb") as fh:
                    summary = make_reader(fh).get_summary()
            except Exception:  # the mcap library raises its own types for damaged files
                summary = None
            if summary is None:
                out.update(self._damaged_topics(f))
                continue
            for ch in summary.channels.values():
                out[ch.topic] = summary.schemas[ch.schema_id].name if ch.schema_id else "?"
        if not out:
            raise BagError(f"{str(self.path)!r}: nothing readable: " + "; ".join(self.damage))
        return out

    def _damaged_topics(self, f: Path) -> dict[str, str]:
        """The topics of a file without a readable summary, from its records up to the damage."""
        from analyzer_node.bag.mcap_scan import RawScan, scan_raw

        if f.stat().st_size == 0:
            self.damaged[f] = f"{str(f)!r} is empty (0 bytes): not an MCAP file"
            return {}
        scan = RawScan()
        topics = {r.topic: r.msgtype or "?" for r in scan_raw(f, scan)}
        end = scan.error if not scan.complete else f"{scan.messages} messages"
        self.damaged[f] = (
            f"{str(f)!r} has no readable summary (cut short or damaged); read up to the damage: {end}"
        )
        return topics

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

        if f in self.damaged:
            yield from self._raw_messages(f, topics, kinds)
            return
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
                yield conn.topic, t_ns, _decoded(deserialize, raw, conn.msgtype, conn.topic, f, t_ns)
        except ReaderError as exc:  # a record that does not parse (a damaged file)
            raise BagError(f"{str(f)!r}: rosbags cannot read it past a damaged record: {exc}") from None
        finally:
            reader.close()

    def _mcap_library_messages(
        self, f: Path, topics: list[str], kinds: dict[str, str]
    ) -> Iterator[tuple[str, int, Any]]:
        from mcap.exceptions import DecoderNotFoundError
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory

        with f.open("rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            for ch in summary.channels.values() if summary else []:
                schema = summary.schemas.get(ch.schema_id) if summary and ch.schema_id else None
                if ch.topic in topics and (ch.message_encoding != "cdr" or schema is None):
                    raise BagError(
                        f"{str(f)!r}: channel {ch.topic} is {ch.message_encoding}-encoded with "
                        f"{f'a {schema.encoding} schema' if schema else 'no schema'}; expected CDR with its "
                        "ros2msg or ros2idl message definition (a ROS 2 bag's)"
                    )
            # in the order written, so a clock that went backwards shows (time order would
            # interleave two episodes silently)
            try:
                for schema, channel, message, decoded in reader.iter_decoded_messages(
                    topics=topics, log_time_order=False
                ):
                    self._one_type(kinds, channel.topic, schema.name if schema else "?", message.log_time)
                    yield channel.topic, int(message.log_time), decoded
            except (BagError, GeneratorExit):
                raise
            except DecoderNotFoundError as exc:
                raise BagError(f"{str(f)!r}: a channel it holds cannot be decoded: {exc}") from None
            except Exception as exc:  # the schema's parser and the CDR decoder raise many types
                raise BagError(
                    f"{str(f)!r}: a message cannot be decoded by its channel's schema (or the schema "
                    f"does not parse): {type(exc).__name__}: {excerpt(str(exc), 200)}"
                ) from None

    def _raw_messages(
        self, f: Path, topics: list[str], kinds: dict[str, str]
    ) -> Iterator[tuple[str, int, Any]]:
        """A damaged file's messages up to the damage (:func:`analyzer_node.bag.mcap_scan.scan_raw`),
        decoded by type stores of the definitions its schema records hold."""
        from analyzer_node.bag.mcap_scan import scan_raw

        stores: dict[str, Any] = {}
        for r in scan_raw(f):
            if r.topic not in topics:
                continue
            self._one_type(kinds, r.topic, r.msgtype, r.log_time)
            if r.msgtype not in stores:
                stores[r.msgtype] = _store_of(f, r.topic, r.msgtype, r.msgdef).deserialize_cdr
            yield r.topic, r.log_time, _decoded(stores[r.msgtype], r.data, r.msgtype, r.topic, f, r.log_time)

    def _one_type(self, kinds: dict[str, str], topic: str, kind: str, t_ns: int) -> None:
        """BagError when ``topic`` turns out to hold a second message type."""
        if kinds.setdefault(topic, kind) != kind:
            raise BagError(
                f"{str(self.path)!r}: topic {topic} holds two message types, {kinds[topic]} and {kind} "
                f"(at t = {int(t_ns)} ns); expected one per topic"
            )
