"""Fleet messages (FleetState, FleetCommand) as bytes, for the nodes that send them; the readers
are :func:`planar_quad_common.cdr.split_fleet_state` and ``split_fleet_command``.

A fleet message carries 144 rollouts in a CI-3 run; filling the message object and letting
rclpy serialize it cost the simulator, the policy and the suppressor about 0.5 ms a message,
these encoders a few microseconds (checked field by field against rclpy in
``tests/planar_quad_common/test_cdr.py``). Little-endian CDR, as rclpy writes on these machines.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from planar_quad_common import cdr
from planar_quad_common.cdr import _ENCAPSULATION, _pad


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
    return bool(raw[cdr._after_le_header(raw) + 8])
