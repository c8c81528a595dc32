"""The graph's messages as CDR bytes, with ``struct`` and ``numpy.frombuffer``. No rclpy.

``PlanarQuadState`` and ``RotorCommand`` are a std_msgs/Header, two uint32 counters and a
fixed float64 array; only the header's frame_id has a variable length. Reading and writing
them at computed offsets is several times cheaper than building message objects, which is
what the lockstep chain (simulator, policy, suppressor) and the offline analysis spend their
time on otherwise. What the encoders write is what rclpy writes, byte for byte except the
alignment padding (zeros here, whatever was in the buffer there): same length, same message
when rclpy reads it back (checked in the tests).

The fleet messages and EpisodeInfo are decoded here too, for the offline analysis: several
times faster than generic deserialisation, which keeps analysis at the speed of reading the
bag (checked against rosbags in the tests).

Layout (XCDR1, as ROS 2 sends it): a 4-byte encapsulation header (``00 01`` little endian,
``00 00`` big endian), then the body, with every field aligned to its size relative to the
body's start. Encoders always write little endian; decoders read both.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

import numpy as np

_LE = {
    "u32": struct.Struct("<I"),
    "tail": struct.Struct("<II?"),
    "f6": struct.Struct("<6d"),
    "f2": struct.Struct("<2d"),
    "ii": struct.Struct("<II"),
}
_BE = {k: struct.Struct(">" + s.format[1:]) for k, s in _LE.items()}
_U32, _STATE_TAIL, _F6, _F2, _II = (_LE[k] for k in ("u32", "tail", "f6", "f2", "ii"))
_ENCAPSULATION = b"\x00\x01\x00\x00"
_STAMP = struct.Struct("<iI")
#: Body of an empty header (stamp 0, frame_id ""): what a message built without one carries.
EMPTY_HEADER = b"\x00" * 8 + b"\x01\x00\x00\x00\x00"


def _structs(raw: bytes) -> dict[str, struct.Struct]:
    """The structs for the byte order the encapsulation header names; ValueError otherwise."""
    if len(raw) < 4:
        raise ValueError(
            f"a serialized message of {len(raw)} bytes is too short for a CDR encapsulation header"
        )
    if raw[0] == 0 and raw[1] == 1:
        return _LE
    if raw[0] == 0 and raw[1] == 0:
        return _BE
    raise ValueError(
        f"unsupported CDR encapsulation {bytes(raw[:2]).hex()}; expected plain CDR (0001 little "
        "endian or 0000 big endian)"
    )


def _after_header(raw: bytes, s: dict[str, struct.Struct] = _LE) -> int:
    """Offset just after the header (stamp, frame_id), aligned to 4 for the counters."""
    if len(raw) < 17:
        raise ValueError(f"a serialized message of {len(raw)} bytes is too short for a std_msgs/Header")
    n: int = s["u32"].unpack_from(raw, 12)[0]  # 4-byte encapsulation + sec + nanosec, then the string length
    off = 16 + n  # string bytes include the terminating NUL
    return off + (-(off - 4) % 4)


def header_bytes(raw: bytes) -> bytes:
    """The serialized std_msgs/Header (stamp and frame_id, no trailing padding) of a message
    that starts with one, little endian whatever the message's byte order: what an answer
    copies to carry the stamp of the message it answers."""
    s = _structs(raw)
    n = s["u32"].unpack_from(raw, 12)[0]
    if s is _LE:
        return bytes(raw[4 : 16 + n])
    sec, nsec = struct.unpack_from(">iI", raw, 4)  # re-encoded little endian
    return _STAMP.pack(sec, nsec) + _U32.pack(n) + bytes(raw[16 : 16 + n])


def encode_clock(sec: int, nanosec: int) -> bytes:
    """A serialized rosgraph_msgs/Clock (a builtin_interfaces/Time)."""
    return _ENCAPSULATION + _STAMP.pack(sec, nanosec)


def header(sec: int, nanosec: int, frame_id: str) -> bytes:
    """A serialized std_msgs/Header (little endian) for :func:`encode_state` / :func:`encode_command`."""
    f = frame_id.encode() + b"\x00"
    return _STAMP.pack(sec, nanosec) + _U32.pack(len(f)) + f


def _truncated(raw: bytes, what: str, exc: struct.error) -> ValueError:
    return ValueError(f"a serialized {what} of {len(raw)} bytes is truncated or not a {what}: {exc}")


def _decode_fixed(raw: bytes, what: str, tail: str, tail_len: int, array: str) -> tuple[Any, ...]:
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
    return b"".join(
        (_ENCAPSULATION, hdr, b"\x00" * pad, tail, b"\x00" * (-(len(hdr) + pad + len(tail)) % 8), array)
    )


def encode_state(hdr: bytes, episode: int, step: int, terminal: bool, state: Sequence[float]) -> bytes:
    """A serialized PlanarQuadState (``hdr`` from :func:`header` or :func:`header_bytes`)."""
    return _encode_fixed(hdr, _STATE_TAIL.pack(episode, step, terminal), _F6.pack(*state))


def encode_status(
    hdr: bytes,
    episode: int,
    step: int,
    mode: int,
    beta: float,
    vectors: Sequence[Sequence[float]],
    watchdog_active: bool,
    rejected_count: int,
) -> bytes:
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


# --- decoders for the offline analysis (numpy arrays, fleet messages, EpisodeInfo) ---------


def decode_state(raw: bytes) -> tuple[int, int, bool, np.ndarray]:
    """``(episode, step, terminal, state[6])`` of a serialized PlanarQuadState."""
    e, k, t, x = decode_state_tuple(raw)
    return e, k, t, np.array(x)


def decode_command(raw: bytes) -> tuple[int, int, np.ndarray]:
    """``(episode, step, u[2])`` of a serialized RotorCommand."""
    e, k, u = decode_command_tuple(raw)
    return e, k, np.array(u)


_F64 = struct.Struct("<d")
_4U = struct.Struct("<4I")
_2D = struct.Struct("<2d")


def _string(raw: bytes, off: int) -> tuple[str, int]:
    """The CDR string at ``off`` (aligned to 4 first) and the offset after it."""
    off += -(off - 4) % 4
    n = _U32.unpack_from(raw, off)[0]
    return raw[off + 4 : off + 3 + n].decode(), off + 4 + n


class EpisodeInfoRecord:
    """The fields of a serialized EpisodeInfo, by the message's own names."""

    __slots__ = (
        "frame_id",
        "scenario",
        "seed",
        "episode",
        "n_episodes",
        "horizon",
        "dt",
        "noise_level",
        "noise_kind",
        "beta",
        "condition",
        "suppressor_mode",
        "timing_mode",
        "status",
        "steps_completed",
        "late_commands",
        "reason",
        "initial_state",
        "period_jitter_p99",
        "period_max",
    )
    frame_id: str
    scenario: str
    seed: int
    episode: int
    n_episodes: int
    horizon: int
    dt: float
    noise_level: float
    noise_kind: str
    beta: float
    condition: str
    suppressor_mode: str
    timing_mode: str
    status: int
    steps_completed: int
    late_commands: int
    reason: str
    initial_state: tuple[float, ...]
    period_jitter_p99: float
    period_max: float


def _skip_string(raw: bytes, off: int) -> int:
    off += -(off - 4) % 4
    n: int = _U32.unpack_from(raw, off)[0]
    return off + 4 + n


def episode_info_status(raw: bytes) -> int:
    """Only the ``status`` of a serialized EpisodeInfo (walks the string lengths, decodes nothing
    else): lets a reader skip the full decode of the STARTED half of the records."""
    off = _skip_string(raw, _skip_string(raw, 12))  # frame_id, scenario
    off += -(off - 4) % 4
    off += 16
    off += -(off - 4) % 8
    off = _skip_string(raw, off + 16)  # noise_kind
    off += -(off - 4) % 8
    off = _skip_string(raw, off + 8)  # condition
    off = _skip_string(raw, _skip_string(raw, off))  # suppressor_mode, timing_mode
    return raw[off]


def decode_episode_ids(raw: bytes) -> tuple[int, int]:
    """``(seed, episode)`` of a serialized EpisodeInfo, nothing else decoded."""
    off = _skip_string(raw, _skip_string(raw, 12))  # frame_id, scenario
    return _II.unpack_from(raw, off + (-(off - 4) % 4))


def decode_episode_info(raw: bytes) -> EpisodeInfoRecord:
    """Decode an EpisodeInfo without a type store (several times faster than generic
    deserialisation; checked field by field against rosbags in the tests)."""
    if raw[1] != 1:
        raise ValueError(f"unsupported CDR encapsulation {raw[:2].hex()}; expected little-endian CDR (0001)")
    r = EpisodeInfoRecord()
    r.frame_id, off = _string(raw, 12)  # after the encapsulation and the stamp
    r.scenario, off = _string(raw, off)
    off += -(off - 4) % 4
    r.seed, r.episode, r.n_episodes, r.horizon = _4U.unpack_from(raw, off)
    off += 16
    off += -(off - 4) % 8
    r.dt, r.noise_level = _2D.unpack_from(raw, off)
    r.noise_kind, off = _string(raw, off + 16)
    off += -(off - 4) % 8
    r.beta = _F64.unpack_from(raw, off)[0]
    r.condition, off = _string(raw, off + 8)
    r.suppressor_mode, off = _string(raw, off)
    r.timing_mode, off = _string(raw, off)
    r.status = raw[off]
    off += 1
    off += -(off - 4) % 4
    r.steps_completed, r.late_commands = _II.unpack_from(raw, off)
    r.reason, off = _string(raw, off + 8)
    off += -(off - 4) % 8
    r.initial_state = _F6.unpack_from(raw, off)
    off += 48
    # Bags recorded before these fields existed end here.
    r.period_jitter_p99, r.period_max = _2D.unpack_from(raw, off) if len(raw) >= off + 16 else (0.0, 0.0)
    return r


def _pad(buf: bytearray, n: int) -> None:
    """Zeros up to the next multiple of ``n`` (CDR alignment counts from after the encapsulation)."""
    buf += b"\0" * (-(len(buf) - 4) % n)


def _put_string(buf: bytearray, text: str) -> None:
    _pad(buf, 4)
    data = text.encode()
    buf += _U32.pack(len(data) + 1) + data + b"\0"


def encode_episode_info(r: EpisodeInfoRecord, sec: int, nanosec: int) -> bytes:
    """An EpisodeInfo as rclpy serializes it (zeros in the padding, where rclpy leaves what was in
    memory; tests/planar_quad_common/test_cdr.py), several times faster than filling and
    publishing the message object."""
    buf = bytearray(_ENCAPSULATION) + _STAMP.pack(sec, nanosec)
    _put_string(buf, r.frame_id)
    _put_string(buf, r.scenario)
    _pad(buf, 4)
    buf += _4U.pack(r.seed, r.episode, r.n_episodes, r.horizon)
    _pad(buf, 8)
    buf += _2D.pack(r.dt, r.noise_level)
    _put_string(buf, r.noise_kind)
    _pad(buf, 8)
    buf += _F64.pack(r.beta)
    for text in (r.condition, r.suppressor_mode, r.timing_mode):
        _put_string(buf, text)
    buf.append(r.status)
    _pad(buf, 4)
    buf += _II.pack(r.steps_completed, r.late_commands)
    _put_string(buf, r.reason)
    _pad(buf, 8)
    buf += _F6.pack(*r.initial_state) + _2D.pack(r.period_jitter_p99, r.period_max)
    return bytes(buf)
