"""Fast decoding of the graph's fixed-layout messages straight from CDR bytes. No rclpy.

``PlanarQuadState`` and ``RotorCommand`` are a std_msgs/Header, two uint32 counters and a
fixed float64 array; only the header's frame_id has a variable length. Decoding them with
``struct`` at computed offsets is several times faster than generic deserialisation, which
keeps offline analysis at the speed of reading the bag. Checked against rosbags in the tests.
"""

from __future__ import annotations

import struct

import numpy as np

_U32 = struct.Struct("<I")
_STATE_TAIL = struct.Struct("<II?")
_F6 = struct.Struct("<6d")
_F2 = struct.Struct("<2d")
_II = struct.Struct("<II")
_HDR = struct.Struct("<iiI")  # stamp.sec, stamp.nanosec (read as int), frame_id length


def _after_header(raw: bytes) -> int:
    if raw[1] != 1:  # encapsulation 0x0001 = CDR little endian
        raise ValueError(f"unsupported CDR encapsulation {raw[:2].hex()}; expected little-endian CDR (0001)")
    n = _U32.unpack_from(raw, 12)[0]  # 4-byte encapsulation + sec + nanosec, then the string length
    off = 16 + n  # string bytes include the terminating NUL
    return off + (-(off - 4) % 4)  # align to 4 relative to the CDR body


def decode_state_tuple(raw: bytes) -> tuple[int, int, bool, tuple[float, ...]]:
    """``(episode, step, terminal, state)`` of a serialized PlanarQuadState, state as a tuple."""
    off = _after_header(raw)
    episode, step, terminal = _STATE_TAIL.unpack_from(raw, off)
    arr = off + 9
    arr += -(arr - 4) % 8
    return episode, step, terminal, _F6.unpack_from(raw, arr)


def decode_command_tuple(raw: bytes) -> tuple[int, int, tuple[float, float]]:
    """``(episode, step, u)`` of a serialized RotorCommand, u as a tuple."""
    off = _after_header(raw)
    episode, step = _II.unpack_from(raw, off)
    arr = off + 8
    arr += -(arr - 4) % 8
    return episode, step, _F2.unpack_from(raw, arr)


def decode_state(raw: bytes) -> tuple[int, int, bool, np.ndarray]:
    """``(episode, step, terminal, state[6])`` of a serialized PlanarQuadState."""
    e, k, t, x = decode_state_tuple(raw)
    return e, k, t, np.array(x)


def decode_command(raw: bytes) -> tuple[int, int, np.ndarray]:
    """``(episode, step, u[2])`` of a serialized RotorCommand."""
    e, k, u = decode_command_tuple(raw)
    return e, k, np.array(u)
