"""Fleet messages (FleetState, FleetCommand) as bytes: the encoders, for the nodes that send
them, and the readers (:func:`split_fleet_state`, :func:`split_fleet_command`).

A fleet message carries 144 rollouts in a CI-3 run; filling the message object and letting
rclpy serialize it cost the simulator, the policy and the suppressor about 0.5 ms a message,
these encoders a few microseconds (checked field by field against rclpy in
``tests/planar_quad_common/test_cdr.py``). Little-endian CDR, as rclpy writes on these machines.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from planar_quad_common import cdr
from planar_quad_common.cdr import _ENCAPSULATION, _II, _STATE_TAIL, _U32, _after_header, _pad


def _f64_seq(buf: bytearray, values: np.ndarray) -> None:
    _pad(buf, 4)
    buf += cdr._U32.pack(values.size)
    _pad(buf, 8)
    buf += np.ascontiguousarray(values, dtype="<f8").tobytes()


def rollouts(seeds: Sequence[int] | np.ndarray, episodes: Sequence[int] | np.ndarray) -> bytes:
    """The serialized seed and episode sequences of a fleet message: what the split functions
    return as ``rollouts``, and what the encoders take."""
    s, e = np.asarray(seeds, dtype="<u4"), np.asarray(episodes, dtype="<u4")
    return cdr._U32.pack(s.size) + s.tobytes() + cdr._U32.pack(e.size) + e.tobytes()


def slots_of(rollouts_bytes: bytes) -> list[tuple[int, int]]:
    """The ``(seed, episode)`` list of serialized rollouts."""
    n = cdr._U32.unpack_from(rollouts_bytes, 0)[0]
    seeds = np.frombuffer(rollouts_bytes, dtype="<u4", count=n, offset=4)
    episodes = np.frombuffer(rollouts_bytes, dtype="<u4", count=n, offset=8 + 4 * n)
    return list(zip(seeds.tolist(), episodes.tolist(), strict=True))


def encode_fleet_state(
    hdr: bytes,
    batch: int,
    step: int,
    terminal: bool,
    rollouts_bytes: bytes,
    active: np.ndarray,
    state: np.ndarray,
) -> bytes:
    """A FleetState: ``hdr`` from :func:`planar_quad_common.cdr.header`, ``state`` (n, 6)."""
    buf = bytearray(_ENCAPSULATION) + hdr
    _pad(buf, 4)
    buf += cdr._STATE_TAIL.pack(batch, step, terminal)
    _pad(buf, 4)
    buf += rollouts_bytes
    flags = np.asarray(active, dtype=bool)
    buf += cdr._U32.pack(flags.size) + flags.astype(np.uint8).tobytes()
    _f64_seq(buf, np.asarray(state).ravel())
    return bytes(buf)


def encode_fleet_command(hdr: bytes, batch: int, step: int, rollouts_bytes: bytes, u: np.ndarray) -> bytes:
    """A FleetCommand: ``hdr`` the answered message's (:func:`planar_quad_common.cdr.header_bytes`)."""
    buf = bytearray(_ENCAPSULATION) + hdr
    _pad(buf, 4)
    buf += cdr._II.pack(batch, step) + rollouts_bytes
    _f64_seq(buf, np.asarray(u).ravel())
    return bytes(buf)


def fleet_state_terminal(raw: bytes) -> bool:
    """Only the ``terminal`` flag of a serialized FleetState."""
    return bool(raw[_after_le_header(raw) + 8])


def _after_le_header(raw: bytes) -> int:
    """Offset after the header of a little-endian message (the fleet decoders read "<" arrays)."""
    if raw[0] != 0 or raw[1] != 1:
        raise ValueError(
            f"unsupported CDR encapsulation {bytes(raw[:2]).hex()}; expected little-endian CDR (0001)"
        )
    return _after_header(raw)


def _align(off: int, n: int) -> int:
    return off + (-(off - 4) % n)


def _rollouts(raw: bytes, off: int) -> tuple[int, int]:
    """``(n, end)`` of the seed and episode sequences at ``off`` (aligned): both of ``n`` u32."""
    n = _U32.unpack_from(raw, off)[0]
    mid = off + 4 + 4 * n
    if len(raw) < mid + 4 or _U32.unpack_from(raw, mid)[0] != n:
        raise ValueError(f"a fleet message with {n} seeds and another number of episodes (or cut short)")
    return n, mid + 4 + 4 * n


def _read_f64_seq(raw: bytes, off: int, size: int, what: str) -> np.ndarray:
    """The float64 sequence at ``off``, which must hold ``size`` values."""
    off = _align(off, 4)
    count = _U32.unpack_from(raw, off)[0]
    if count != size:
        raise ValueError(f"{what}: {count} values; expected {size}")
    return np.frombuffer(raw, dtype="<f8", count=count, offset=_align(off + 4, 8))


def split_fleet_state(raw: bytes) -> tuple[int, int, bytes, np.ndarray]:
    """``(batch, step, rollouts, state[n, 6])`` of a FleetState, the seed and episode arrays left
    as their serialized bytes ``rollouts`` (two messages' are equal exactly when both arrays are):
    a reader comparing each message's rollout list with its batch's needs no arrays for it."""
    off = _after_le_header(raw)
    batch, step, _ = _STATE_TAIL.unpack_from(raw, off)
    start = _align(off + 9, 4)
    n, end = _rollouts(raw, start)
    if len(raw) < end + 4 or _U32.unpack_from(raw, end)[0] != n:
        raise ValueError(f"FleetState with {n} seeds and another number of active flags")
    state = _read_f64_seq(raw, end + 4 + n, 6 * n, f"FleetState with {n} seeds")
    return batch, step, bytes(raw[start:end]), state.reshape(-1, 6)


def split_fleet_command(raw: bytes, dim: int = 2) -> tuple[int, int, bytes, np.ndarray]:
    """``(batch, step, rollouts, u[n, dim])`` of a FleetCommand (``dim`` values per slot: 2 for the
    quadrotor, a Gymnasium plant's action dimension), rollouts as in :func:`split_fleet_state`
    (the same bytes for the same seeds and episodes)."""
    off = _after_le_header(raw)
    batch, step = _II.unpack_from(raw, off)
    n, end = _rollouts(raw, off + 8)
    u = _read_f64_seq(raw, end, dim * n, f"FleetCommand with {n} seeds")
    return batch, step, bytes(raw[off + 8 : end]), u.reshape(-1, dim)


def split_fleet_command_any(raw: bytes) -> tuple[int, int, bytes, np.ndarray]:
    """:func:`split_fleet_command` for a reader that does not know the values per slot (a
    bag's analysis): ``u[n, d]`` with ``d`` from the sequence's own count."""
    off = _after_le_header(raw)
    n, end = _rollouts(raw, off + 8)
    count = _U32.unpack_from(raw, _align(end, 4))[0]
    if n == 0 or count % n:
        raise ValueError(f"FleetCommand with {n} seeds and {count} values (not a multiple)")
    return split_fleet_command(raw, count // n)
