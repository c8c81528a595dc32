"""Fast decoding of the graph's messages straight from CDR bytes. No rclpy.

The one-vehicle messages (state, command) are read by :mod:`quad_sim.cdr`, which the lockstep
chain uses too; this module adds the fleet messages and EpisodeInfo. Decoding with ``struct``
and ``numpy.frombuffer`` at computed offsets is several times faster than generic
deserialisation, which keeps offline analysis at the speed of reading the bag. Checked
against rosbags in the tests.
"""

from __future__ import annotations

import struct

import numpy as np

from quad_sim.cdr import _F6, _II, _STATE_TAIL, _U32, _after_header, decode_command_tuple, decode_state_tuple

__all__ = ["decode_command", "decode_command_tuple", "decode_episode_ids", "decode_episode_info",
           "decode_fleet_command", "decode_fleet_state", "decode_state", "decode_state_tuple", "episode_info_status"]


def decode_state(raw: bytes) -> tuple[int, int, bool, np.ndarray]:
    """``(episode, step, terminal, state[6])`` of a serialized PlanarQuadState."""
    e, k, t, x = decode_state_tuple(raw)
    return e, k, t, np.array(x)


def decode_command(raw: bytes) -> tuple[int, int, np.ndarray]:
    """``(episode, step, u[2])`` of a serialized RotorCommand."""
    e, k, u = decode_command_tuple(raw)
    return e, k, np.array(u)


def _after_le_header(raw: bytes) -> int:
    """Offset after the header of a little-endian message (the fleet decoders read "<" arrays)."""
    if raw[0] != 0 or raw[1] != 1:
        raise ValueError(f"unsupported CDR encapsulation {bytes(raw[:2]).hex()}; expected little-endian CDR (0001)")
    return _after_header(raw)


def _align(off: int, n: int) -> int:
    return off + (-(off - 4) % n)


def _seq(raw: bytes, off: int, dtype: str, size: int) -> tuple[np.ndarray, int]:
    """A CDR sequence of ``dtype`` (element ``size`` bytes) at ``off``: (array, next offset)."""
    off = _align(off, 4)
    n = _U32.unpack_from(raw, off)[0]
    off = _align(off + 4, size)
    return np.frombuffer(raw, dtype=dtype, count=n, offset=off), off + n * size


def decode_fleet_state(raw: bytes) -> tuple[int, int, bool, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(batch, step, terminal, seed[n], episode[n], active[n], state[n, 6])`` of a FleetState."""
    off = _after_le_header(raw)
    batch, step, terminal = _STATE_TAIL.unpack_from(raw, off)
    seed, off = _seq(raw, off + 9, "<u4", 4)
    episode, off = _seq(raw, off, "<u4", 4)
    active, off = _seq(raw, off, "?", 1)
    state, off = _seq(raw, off, "<f8", 8)
    if state.size != 6 * seed.size or episode.size != seed.size or active.size != seed.size:
        raise ValueError(f"FleetState with {seed.size} seeds, {episode.size} episodes, {active.size} flags and "
                         f"{state.size} state values; expected one of each and 6 values per slot")
    return batch, step, terminal, seed, episode, active, state.reshape(-1, 6)


def decode_fleet_command(raw: bytes) -> tuple[int, int, np.ndarray, np.ndarray, np.ndarray]:
    """``(batch, step, seed[n], episode[n], u[n, 2])`` of a serialized FleetCommand."""
    off = _after_le_header(raw)
    batch, step = _II.unpack_from(raw, off)
    seed, off = _seq(raw, off + 8, "<u4", 4)
    episode, off = _seq(raw, off, "<u4", 4)
    u, off = _seq(raw, off, "<f8", 8)
    if u.size != 2 * seed.size or episode.size != seed.size:
        raise ValueError(f"FleetCommand with {seed.size} seeds, {episode.size} episodes and {u.size} values; "
                         "expected one episode and 2 values per slot")
    return batch, step, seed, episode, u.reshape(-1, 2)


_F64 = struct.Struct("<d")
_4U = struct.Struct("<4I")
_2D = struct.Struct("<2d")


def _string(raw: bytes, off: int) -> tuple[str, int]:
    """The CDR string at ``off`` (aligned to 4 first) and the offset after it."""
    off += -(off - 4) % 4
    n = _U32.unpack_from(raw, off)[0]
    return raw[off + 4: off + 3 + n].decode(), off + 4 + n


class EpisodeInfoRecord:
    """The fields of a serialized EpisodeInfo, by the message's own names."""

    __slots__ = ("frame_id", "scenario", "seed", "episode", "n_episodes", "horizon", "dt", "noise_level",
                 "noise_kind", "beta", "condition", "suppressor_mode", "timing_mode", "status", "steps_completed",
                 "late_commands", "reason", "initial_state", "period_jitter_p99", "period_max")


def _skip_string(raw: bytes, off: int) -> int:
    off += -(off - 4) % 4
    return off + 4 + _U32.unpack_from(raw, off)[0]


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
