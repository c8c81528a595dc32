"""A Gymnasium plant's messages (Observation, ActionCommand, FleetObservation) as CDR bytes, no
rclpy: the encoders for the nodes that send them and the decoders for those that read them
(the policy node, the suppressor, the analysis), checked field by field against rclpy in
``tests/planar_quad_common/test_gym_cdr.py``. Little-endian CDR, as rclpy writes on these
machines; alignment counts from after the 4-byte encapsulation (:mod:`planar_quad_common.cdr`).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from planar_quad_common.cdr import _ENCAPSULATION, _U32, _pad
from planar_quad_common.fleet_cdr import _after_le_header, _align, _rollouts

_OBS_TAIL = struct.Struct("<II?B")
_F64 = struct.Struct("<d")
_II = struct.Struct("<II")
_FLEET_TAIL = struct.Struct("<II?")


def _f64_seq(buf: bytearray, values: np.ndarray) -> None:
    """A float64 sequence: its count aligned to 4, its values aligned to 8, an empty one its count
    alone (what rosbags' reader requires of the end of a message; rclpy reads both)."""
    _pad(buf, 4)
    buf += _U32.pack(values.size)
    if values.size:
        _pad(buf, 8)
        buf += np.ascontiguousarray(values, dtype="<f8").tobytes()


@dataclass
class ObservationRecord:
    """One decoded Observation (arrays are copies)."""

    episode: int
    step: int
    terminal: bool
    end: int
    reward: float
    observation: np.ndarray
    true_observation: np.ndarray
    sensor_noise: np.ndarray


def encode_observation(
    hdr: bytes,
    episode: int,
    step: int,
    terminal: bool,
    end: int,
    reward: float,
    observation: np.ndarray,
    true_observation: np.ndarray | None = None,
    sensor_noise: np.ndarray | None = None,
) -> bytes:
    """An Observation (``hdr`` from :func:`planar_quad_common.cdr.header`)."""
    buf = bytearray(_ENCAPSULATION) + hdr
    _pad(buf, 4)
    buf += _OBS_TAIL.pack(episode, step, terminal, end)
    _pad(buf, 8)
    buf += _F64.pack(reward)
    empty = np.zeros(0)
    for values in (observation, true_observation, sensor_noise):
        _f64_seq(buf, np.asarray(empty if values is None else values, dtype=float).ravel())
    return bytes(buf)


def _seq(raw: bytes, off: int, what: str) -> tuple[np.ndarray, int]:
    """The float64 sequence at ``off`` and the offset after it."""
    off = _align(off, 4)
    if len(raw) < off + 4:
        raise ValueError(f"{what}: cut short ({len(raw)} bytes)")
    n = _U32.unpack_from(raw, off)[0]
    if n == 0:  # an empty sequence: its count only (the alignment of its values is not written)
        return np.zeros(0), off + 4
    start = _align(off + 4, 8)
    if len(raw) < start + 8 * n:
        raise ValueError(f"{what}: {n} values declared, {max(0, len(raw) - start) // 8} present")
    return np.frombuffer(raw, dtype="<f8", count=n, offset=start), start + 8 * n


def decode_observation(raw: bytes) -> ObservationRecord:
    """An Observation's fields; ValueError saying why for bytes that are none."""
    try:
        off = _after_le_header(raw)
        episode, step, terminal, end = _OBS_TAIL.unpack_from(raw, off)
        off = _align(off + _OBS_TAIL.size, 8)
        (reward,) = _F64.unpack_from(raw, off)
        obs, off = _seq(raw, off + 8, "Observation.observation")
        true, off = _seq(raw, off, "Observation.true_observation")
        noise, _ = _seq(raw, off, "Observation.sensor_noise")
    except struct.error as exc:
        raise ValueError(f"a serialized Observation of {len(raw)} bytes is truncated: {exc}") from None
    return ObservationRecord(
        episode, step, bool(terminal), end, reward, obs.copy(), true.copy(), noise.copy()
    )


def encode_action(hdr: bytes, episode: int, step: int, u: np.ndarray) -> bytes:
    """An ActionCommand (``hdr`` of the observation answered, :func:`planar_quad_common.cdr.header_bytes`)."""
    buf = bytearray(_ENCAPSULATION) + hdr
    _pad(buf, 4)
    buf += _II.pack(episode, step)
    _f64_seq(buf, np.asarray(u, dtype=float).ravel())
    return bytes(buf)


def decode_action(raw: bytes) -> tuple[int, int, np.ndarray]:
    """``(episode, step, u)`` of an ActionCommand; ValueError saying why for bytes that are none."""
    try:
        off = _after_le_header(raw)
        episode, step = _II.unpack_from(raw, off)
        u, _ = _seq(raw, off + 8, "ActionCommand.u")
    except struct.error as exc:
        raise ValueError(f"a serialized ActionCommand of {len(raw)} bytes is truncated: {exc}") from None
    return episode, step, u


@dataclass
class FleetObservationRecord:
    """One decoded FleetObservation; ``rollouts`` the serialized seed and episode arrays (as
    :func:`planar_quad_common.fleet_cdr.split_fleet_state` gives them); arrays ``(n, obs_dim)``."""

    batch: int
    step: int
    terminal: bool
    rollouts: bytes
    active: np.ndarray
    end: np.ndarray
    reward: np.ndarray
    observation: np.ndarray
    true_observation: np.ndarray
    sensor_noise: np.ndarray


def encode_fleet_observation(
    hdr: bytes,
    batch: int,
    step: int,
    terminal: bool,
    rollouts_bytes: bytes,
    active: np.ndarray,
    end: np.ndarray,
    reward: np.ndarray,
    observation: np.ndarray,
    true_observation: np.ndarray | None = None,
    sensor_noise: np.ndarray | None = None,
) -> bytes:
    """A FleetObservation; ``observation`` ``(n, obs_dim)``."""
    obs = np.asarray(observation, dtype=float)
    buf = bytearray(_ENCAPSULATION) + hdr
    _pad(buf, 4)
    buf += _FLEET_TAIL.pack(batch, step, terminal)
    _pad(buf, 4)
    buf += _U32.pack(obs.shape[1] if obs.ndim == 2 else 0)
    buf += rollouts_bytes
    for flags in (np.asarray(active, dtype=bool).astype(np.uint8), np.asarray(end, dtype=np.uint8)):
        _pad(buf, 4)
        buf += _U32.pack(flags.size) + flags.tobytes()
    empty = np.zeros(0)
    for values in (reward, obs, true_observation, sensor_noise):
        _f64_seq(buf, np.asarray(empty if values is None else values, dtype=float).ravel())
    return bytes(buf)


def _bytes_seq(raw: bytes, off: int, n: int, what: str) -> tuple[np.ndarray, int]:
    off = _align(off, 4)
    count = _U32.unpack_from(raw, off)[0]
    if count != n or len(raw) < off + 4 + n:
        raise ValueError(f"FleetObservation with {n} seeds and {count} {what} values (or cut short)")
    return np.frombuffer(raw, dtype=np.uint8, count=n, offset=off + 4), off + 4 + n


def split_fleet_observation(raw: bytes) -> FleetObservationRecord:
    """A FleetObservation's fields; ValueError saying why for bytes that are none."""
    try:
        off = _after_le_header(raw)
        batch, step, terminal = _FLEET_TAIL.unpack_from(raw, off)
        off = _align(off + _FLEET_TAIL.size, 4)
        (dim,) = _U32.unpack_from(raw, off)
        start = off + 4
        n, end_off = _rollouts(raw, start)
        active, off = _bytes_seq(raw, end_off, n, "active")
        ends, off = _bytes_seq(raw, off, n, "end")
        arrays = []
        for what, size in (
            ("reward", n),
            ("observation", n * dim),
            ("true_observation", None),
            ("sensor_noise", None),
        ):
            values, off = _seq(raw, off, f"FleetObservation.{what}")
            if size is not None and values.size != size:
                raise ValueError(f"FleetObservation with {n} seeds of {dim} values: {what} has {values.size}")
            arrays.append(values)
    except struct.error as exc:
        raise ValueError(f"a serialized FleetObservation of {len(raw)} bytes is truncated: {exc}") from None
    reward, obs, true, noise = arrays
    shape = (n, dim)
    return FleetObservationRecord(
        batch,
        step,
        bool(terminal),
        bytes(raw[start:end_off]),
        active.astype(bool),
        ends.copy(),
        reward.copy(),
        obs.reshape(shape).copy(),
        true.reshape(shape).copy() if true.size else np.zeros((0, dim)),
        noise.reshape(shape).copy() if noise.size else np.zeros((0, dim)),
    )
