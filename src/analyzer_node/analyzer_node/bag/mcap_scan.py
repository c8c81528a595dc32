"""A small reader of the MCAP records this project needs, straight from the bytes.

Schema, channel, message and chunk records (none/zstd/lz4 chunk compression); everything else
is skipped as the format allows. It reads up to the first damaged or missing byte, which is
what a crashed recorder leaves, and is several times faster than the general readers on the
graph's bags (bench/analysis_throughput.py).
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from analyzer_node.bag.errors import BagError


class Record(NamedTuple):
    """One message of the stream: its channel's topic and type, the log time and the CDR bytes."""

    topic: str
    msgtype: str
    msgdef: str
    log_time: int
    data: bytes


class Channel(NamedTuple):
    """An MCAP channel as far as this reader needs it."""

    topic: str
    msgtype: str
    msgdef: str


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
    return buf[off + 4 : end].decode(), end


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
            raise EOFError(
                f"{'chunk record' if in_chunk else 'record'} of {n} bytes at byte {off} runs past the end"
            )
        yield op, body, body + n
        off = body + n


class _Stream:
    """The records of one MCAP file, message by message; schemas and channels as they come."""

    def __init__(self, scan: RawScan) -> None:
        self.scan = scan
        self.schemas: dict[int, tuple[str, str]] = {}
        self.channels: dict[int, Channel] = {}
        self.ended = False

    def records(self, buf: bytes, start: int, end: int, in_chunk: bool) -> Iterator[Record]:
        for op, lo, hi in _mcap_records(buf, start, end, in_chunk):
            if op == _OP_MESSAGE:
                cid, _seq, log_time, _pub = _MSG_HEAD.unpack_from(buf, lo)
                ch = self.channels.get(cid)
                if ch is not None:
                    self.scan.messages += 1
                    yield Record(ch.topic, ch.msgtype, ch.msgdef, log_time, buf[lo + 22 : hi])
            elif op == _OP_CHUNK:
                data = self._chunk(buf, lo, hi)
                yield from self.records(data, 0, len(data), True)
            elif op == _OP_SCHEMA:
                sid = _U16.unpack_from(buf, lo)[0]
                name, off = _mcap_string(buf, lo + 2)
                _enc, off = _mcap_string(buf, off)
                n = _U32L.unpack_from(buf, off)[0]
                self.schemas[sid] = (name, buf[off + 4 : off + 4 + n].decode())
            elif op == _OP_CHANNEL:
                cid, sid = struct.unpack_from("<HH", buf, lo)
                topic, _off = _mcap_string(buf, lo + 4)
                self.channels[cid] = Channel(topic, *self.schemas.get(sid, ("", "")))
            elif op in (_OP_DATA_END, _OP_FOOTER) and not in_chunk:
                self.ended = True
                return

    @staticmethod
    def _chunk(buf: bytes, lo: int, hi: int) -> bytes:
        """The decompressed records of the chunk record at ``buf[lo:hi]``."""
        size = _U64.unpack_from(buf, lo + 16)[0]
        kind, off = _mcap_string(buf, lo + 28)
        n = _U64.unpack_from(buf, off)[0]
        if off + 8 + n > hi:
            raise ValueError(f"chunk at byte {lo} claims {n} bytes of records, more than it holds")
        return _decompress(kind, buf[off + 8 : off + 8 + n], size)


def scan_raw(bag: str | Path, scan: RawScan | None = None) -> Iterator[Record]:
    """Each message of a bag's MCAP stream as a :class:`Record`, in file order, without
    metadata.yaml and up to the first damaged or missing byte (see the module docstring).
    ``scan.complete`` says whether the file ended cleanly, ``scan.error`` why not."""
    scan = scan if scan is not None else RawScan()
    for f in mcap_files(bag):
        stream = _Stream(scan)
        try:
            buf = f.read_bytes()
            if buf[:8] != _MCAP_MAGIC:
                raise ValueError(f"not an MCAP file (starts with {buf[:8]!r})")
            yield from stream.records(buf, 8, len(buf), False)
            if not stream.ended:
                raise EOFError("the file ends without its data-end record (a recorder that did not close it)")
        except (ValueError, EOFError, OSError, struct.error, UnicodeDecodeError) as exc:
            scan.complete = False
            detail = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
            scan.error = f"{f.name}: stream ends early after {scan.messages} messages ({detail})"
