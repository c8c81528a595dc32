"""The one-vehicle messages as CDR bytes, both ways, with ``struct``. No rclpy.

``PlanarQuadState`` and ``RotorCommand`` are a std_msgs/Header, two uint32 counters and a
fixed float64 array; only the header's frame_id has a variable length. Reading and writing
them at computed offsets is several times cheaper than building message objects, which is
what the lockstep chain (simulator, policy, suppressor) and the offline analysis spend their
time on otherwise. What the encoders write is what rclpy writes, byte for byte except the
alignment padding (zeros here, whatever was in the buffer there): same length, same message
when rclpy reads it back (checked in the tests).

Layout (XCDR1, as ROS 2 sends it): a 4-byte encapsulation header (``00 01`` little endian,
``00 00`` big endian), then the body, with every field aligned to its size relative to the
body's start. Encoders always write little endian; decoders read both.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

_LE = {"u32": struct.Struct("<I"), "tail": struct.Struct("<II?"), "f6": struct.Struct("<6d"),
       "f2": struct.Struct("<2d"), "ii": struct.Struct("<II")}
_BE = {k: struct.Struct(">" + s.format[1:]) for k, s in _LE.items()}
_U32, _STATE_TAIL, _F6, _F2, _II = (_LE[k] for k in ("u32", "tail", "f6", "f2", "ii"))
_ENCAPSULATION = b"\x00\x01\x00\x00"
_STAMP = struct.Struct("<iI")
#: Body of an empty header (stamp 0, frame_id ""): what a message built without one carries.
EMPTY_HEADER = b"\x00" * 8 + b"\x01\x00\x00\x00\x00"


def _structs(raw: bytes) -> dict[str, struct.Struct]:
    """The structs for the byte order the encapsulation header names; ValueError otherwise."""
    if len(raw) < 4:
        raise ValueError(f"a serialized message of {len(raw)} bytes is too short for a CDR encapsulation header")
    if raw[0] == 0 and raw[1] == 1:
        return _LE
    if raw[0] == 0 and raw[1] == 0:
        return _BE
    raise ValueError(f"unsupported CDR encapsulation {bytes(raw[:2]).hex()}; expected plain CDR (0001 little "
                     "endian or 0000 big endian)")


def _after_header(raw: bytes, s: dict[str, struct.Struct] = _LE) -> int:
    """Offset just after the header (stamp, frame_id), aligned to 4 for the counters."""
    if len(raw) < 17:
        raise ValueError(f"a serialized message of {len(raw)} bytes is too short for a std_msgs/Header")
    n = s["u32"].unpack_from(raw, 12)[0]  # 4-byte encapsulation + sec + nanosec, then the string length
    off = 16 + n  # string bytes include the terminating NUL
    return off + (-(off - 4) % 4)


def header_bytes(raw: bytes) -> bytes:
    """The serialized std_msgs/Header (stamp and frame_id, no trailing padding) of a message
    that starts with one, little endian whatever the message's byte order: what an answer
    copies to carry the stamp of the message it answers."""
    s = _structs(raw)
    n = s["u32"].unpack_from(raw, 12)[0]
    if s is _LE:
        return bytes(raw[4:16 + n])
    sec, nsec = struct.unpack_from(">iI", raw, 4)  # re-encoded little endian
    return _STAMP.pack(sec, nsec) + _U32.pack(n) + bytes(raw[16:16 + n])


def encode_clock(sec: int, nanosec: int) -> bytes:
    """A serialized rosgraph_msgs/Clock (a builtin_interfaces/Time)."""
    return _ENCAPSULATION + _STAMP.pack(sec, nanosec)


def header(sec: int, nanosec: int, frame_id: str) -> bytes:
    """A serialized std_msgs/Header (little endian) for :func:`encode_state` / :func:`encode_command`."""
    f = frame_id.encode() + b"\x00"
    return _STAMP.pack(sec, nanosec) + _U32.pack(len(f)) + f


def _truncated(raw: bytes, what: str, exc: struct.error) -> ValueError:
    return ValueError(f"a serialized {what} of {len(raw)} bytes is truncated or not a {what}: {exc}")


def _decode_fixed(raw: bytes, what: str, tail: str, tail_len: int, array: str) -> tuple:
    """A message laid out as header, ``tail`` (counters) and a fixed float64 ``array``:
    the tail's fields, then the array as a tuple; ValueError saying why for other bytes."""
    s = _structs(raw)
    try:
        off = _after_header(raw, s)
        arr = off + tail_len
        arr += -(arr - 4) % 8
        return (*s[tail].unpack_from(raw, off), s[array].unpack_from(raw, arr))
    except struct.error as exc:
        raise _truncated(raw, what, exc) from None


def decode_state_tuple(raw: bytes) -> tuple[int, int, bool, tuple[float, ...]]:
    """``(episode, step, terminal, state)`` of a serialized PlanarQuadState, state as a tuple;
    ValueError saying why for bytes that are not one."""
    return _decode_fixed(raw, "PlanarQuadState", "tail", 9, "f6")


def decode_command_tuple(raw: bytes) -> tuple[int, int, tuple[float, float]]:
    """``(episode, step, u)`` of a serialized RotorCommand, u as a tuple; ValueError saying
    why for bytes that are not one."""
    return _decode_fixed(raw, "RotorCommand", "ii", 8, "f2")


def _encode_fixed(hdr: bytes, tail: bytes, array: bytes) -> bytes:
    """Header, ``tail`` aligned to 4, ``array`` aligned to 8 (alignment relative to the body)."""
    pad = -len(hdr) % 4
    return b"".join((_ENCAPSULATION, hdr, b"\x00" * pad, tail, b"\x00" * (-(len(hdr) + pad + len(tail)) % 8), array))


def encode_state(hdr: bytes, episode: int, step: int, terminal: bool, state: Sequence[float]) -> bytes:
    """A serialized PlanarQuadState (``hdr`` from :func:`header` or :func:`header_bytes`)."""
    return _encode_fixed(hdr, _STATE_TAIL.pack(episode, step, terminal), _F6.pack(*state))


def encode_status(hdr: bytes, episode: int, step: int, mode: int, beta: float, vectors: Sequence[Sequence[float]],
                  watchdog_active: bool, rejected_count: int) -> bytes:
    """A serialized planar_quad_msgs/SuppressorStatus; ``vectors`` are u_pi, eta, u_raw, u_app."""
    out = [_ENCAPSULATION, hdr]
    off = len(hdr)

    def pad(n: int) -> None:
        nonlocal off
        k = -off % n
        if k:
            out.append(b"\x00" * k)
            off += k

    pad(4)
    out.append(struct.pack("<IIB", episode, step, mode))
    off += 9
    pad(8)
    out.append(struct.pack("<d", beta))
    off += 8
    for v in vectors:
        pad(4)
        out.append(_U32.pack(len(v)))
        off += 4
        if len(v):
            pad(8)
            out.append(struct.pack(f"<{len(v)}d", *v))
            off += 8 * len(v)
    out.append(b"\x01" if watchdog_active else b"\x00")
    off += 1
    pad(4)
    out.append(_U32.pack(rejected_count))
    return b"".join(out)


def encode_command(hdr: bytes, episode: int, step: int, u: Sequence[float]) -> bytes:
    """A serialized RotorCommand (``hdr`` as for :func:`encode_state`)."""
    return _encode_fixed(hdr, _II.pack(episode, step), _F2.pack(*u))
