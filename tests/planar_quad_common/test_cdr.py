"""planar_quad_common.cdr against rclpy's own serialisation: every field, every frame_id length,
both byte orders."""

import struct

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock

from planar_quad_common import cdr
from planar_quad_msgs.msg import PlanarQuadState, RotorCommand, SuppressorStatus

FRAME_IDS = ["", "a", "ab", "abc", "abcd", "nominal_hover", "x" * 17, "größe"]


def _state(frame_id: str, rng) -> PlanarQuadState:
    m = PlanarQuadState(
        episode=int(rng.integers(2**32)), step=int(rng.integers(2**32)), terminal=bool(rng.integers(2))
    )
    m.header.frame_id = frame_id
    m.header.stamp.sec, m.header.stamp.nanosec = int(rng.integers(-(2**31), 2**31)), int(rng.integers(10**9))
    m.state = rng.normal(size=6)
    return m


@pytest.mark.parametrize("frame_id", FRAME_IDS)
def test_encoders_give_what_rclpy_reads_and_decoders_read_what_rclpy_writes(frame_id):
    rng = np.random.default_rng(len(frame_id))
    for _ in range(20):
        m = _state(frame_id, rng)
        raw = serialize_message(m)
        assert cdr.decode_state_tuple(raw) == (m.episode, m.step, m.terminal, tuple(m.state))
        hdr = cdr.header(m.header.stamp.sec, m.header.stamp.nanosec, frame_id)
        assert cdr.header_bytes(raw) == hdr
        enc = cdr.encode_state(hdr, m.episode, m.step, m.terminal, m.state.tolist())
        assert len(enc) == len(raw) and deserialize_message(enc, PlanarQuadState) == m
        c = RotorCommand(header=m.header, episode=m.episode, step=m.step, u=rng.normal(size=2))
        raw_c = serialize_message(c)
        assert cdr.decode_command_tuple(raw_c) == (c.episode, c.step, tuple(c.u))
        assert cdr.header_bytes(raw_c) == hdr
        enc_c = cdr.encode_command(
            cdr.header_bytes(raw), c.episode, c.step, c.u.tolist()
        )  # answer copies the header
        assert len(enc_c) == len(raw_c) and deserialize_message(enc_c, RotorCommand) == c


@pytest.mark.parametrize("dim", [1, 2, 3, 6])
@pytest.mark.parametrize("frame_id", ["", "abc", "nominal_hover"])
def test_status_encoder_matches_rclpy(frame_id, dim):
    rng = np.random.default_rng(dim)
    vs = [rng.normal(size=dim).tolist() for _ in range(4)]
    for watchdog in (False, True):
        st = SuppressorStatus(
            episode=7,
            step=8,
            mode=SuppressorStatus.MODE_INJECTION,
            beta=0.37,
            watchdog_active=watchdog,
            rejected_count=123456,
        )
        st.header.frame_id = frame_id
        st.header.stamp.sec = 9
        st.u_pi, st.eta, st.u_raw, st.u_app = vs
        enc = cdr.encode_status(
            cdr.header(9, 0, frame_id), 7, 8, SuppressorStatus.MODE_INJECTION, 0.37, vs, watchdog, 123456
        )
        assert len(enc) == len(serialize_message(st)) and deserialize_message(enc, SuppressorStatus) == st


def test_clock_and_empty_header():
    assert deserialize_message(cdr.encode_clock(12, 345), Clock).clock.sec == 12
    assert deserialize_message(cdr.encode_clock(12, 345), Clock).clock.nanosec == 345
    m = deserialize_message(cdr.encode_command(cdr.EMPTY_HEADER, 1, 2, [0.5, 0.25]), RotorCommand)
    assert m == RotorCommand(episode=1, step=2, u=[0.5, 0.25])


def _big_endian_command(frame_id: str, sec: int, nsec: int, e: int, k: int, u) -> bytes:
    f = frame_id.encode() + b"\0"
    body = struct.pack(">iII", sec, nsec, len(f)) + f
    body += b"\0" * (-len(body) % 4) + struct.pack(">II", e, k)
    body += b"\0" * (-len(body) % 8) + struct.pack(">2d", *u)
    return b"\x00\x00\x00\x00" + body


def test_big_endian_messages_are_read_and_answered_little_endian():
    raw = _big_endian_command("frame", -3, 999, 4, 5, (0.125, -2.5))
    assert cdr.decode_command_tuple(raw) == (4, 5, (0.125, -2.5))
    hdr = cdr.header_bytes(raw)
    assert hdr == cdr.header(-3, 999, "frame")
    out = deserialize_message(cdr.encode_command(hdr, 4, 5, [1.0, 2.0]), RotorCommand)
    assert (out.header.stamp.sec, out.header.stamp.nanosec, out.header.frame_id) == (-3, 999, "frame")


@pytest.mark.parametrize(
    "raw, words",
    [
        (b"\x00\x07\x00\x00" + b"\0" * 60, "unsupported CDR encapsulation 0007"),  # XCDR2
        (b"\x00\x03\x00\x00" + b"\0" * 60, "unsupported CDR encapsulation 0003"),  # parameter list
        (b"\x00\x01\x00\x00\x00", "too short for a std_msgs/Header"),
        (b"", "0 bytes is too short for a CDR encapsulation header"),
    ],
)
def test_what_cannot_be_read_is_refused_by_name(raw, words):
    with pytest.raises(ValueError, match=words):
        cdr.decode_command_tuple(raw)
    with pytest.raises(ValueError, match=words):
        cdr.decode_state_tuple(raw)


def test_a_truncated_message_is_refused_by_name():
    raw = serialize_message(RotorCommand(episode=1, step=2, u=[0.5, 0.25]))
    with pytest.raises(ValueError, match="RotorCommand of 40 bytes is truncated"):
        cdr.decode_command_tuple(raw[:-4])
    with pytest.raises(ValueError, match="PlanarQuadState of 40 bytes is truncated"):
        cdr.decode_state_tuple(raw[:-4])


@pytest.mark.parametrize("n", [0, 1, 2, 3, 4, 7])
def test_episode_info_encoder_gives_what_rclpy_reads(n):
    """Strings of every length modulo 4 (the padding), every status, jitter set and not. (Not
    compared byte for byte: rclpy leaves whatever was in memory in the padding bytes.)"""
    from planar_quad_msgs.msg import EpisodeInfo

    rng = np.random.default_rng(n)
    msg = EpisodeInfo()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12 + n, 345678 * n
    msg.header.frame_id = "f" * n
    msg.scenario, msg.noise_kind, msg.condition = "s" * (n + 1), "w" * (n + 2), "c" * (n + 3)
    msg.suppressor_mode, msg.timing_mode, msg.reason = "m" * n, "t" * (n + 1), "r" * (2 * n)
    msg.seed, msg.episode, msg.n_episodes, msg.horizon = 2**32 - 1 - n, n, 144, 80
    msg.dt, msg.noise_level, msg.beta = 0.02, float(rng.random()), float(rng.random())
    msg.status, msg.steps_completed, msg.late_commands = n % 3, 80 - n, n
    msg.initial_state = rng.normal(size=6)
    if n % 2:
        msg.period_jitter_p99, msg.period_max = float(rng.random()), float(rng.random())
    raw = serialize_message(msg)
    ours = cdr.encode_episode_info(
        cdr.decode_episode_info(raw), msg.header.stamp.sec, msg.header.stamp.nanosec
    )
    assert len(ours) == len(raw) and deserialize_message(ours, EpisodeInfo) == msg


@pytest.mark.parametrize("frame_id", ["", "a", "abc", "nominal_hover"])
@pytest.mark.parametrize("n", [0, 1, 3, 144])
def test_fleet_encoders_give_what_rclpy_reads_and_split_back(frame_id, n):
    from planar_quad_common import fleet_cdr
    from planar_quad_msgs.msg import FleetCommand, FleetState

    rng = np.random.default_rng(n)
    seeds, episodes = rng.integers(2**32, size=n), rng.integers(2**32, size=n)
    active, x, u = rng.integers(2, size=n).astype(bool), rng.normal(size=(n, 6)), rng.normal(size=(n, 2))
    hdr = cdr.header(7, 8, frame_id)
    ro = fleet_cdr.rollouts(seeds, episodes)
    assert fleet_cdr.slots_of(ro) == list(zip(seeds.tolist(), episodes.tolist(), strict=True))
    raw = fleet_cdr.encode_fleet_state(hdr, 5, 9, bool(n % 2), ro, active, x)
    msg = deserialize_message(raw, FleetState)
    assert (msg.header.frame_id, msg.header.stamp.sec, msg.header.stamp.nanosec) == (frame_id, 7, 8)
    assert (msg.batch, msg.step, msg.terminal) == (5, 9, bool(n % 2))
    assert list(msg.seed) == seeds.tolist() and list(msg.episode) == episodes.tolist()
    assert list(msg.active) == active.tolist() and np.array_equal(np.asarray(msg.state), x.ravel())
    assert len(raw) == len(serialize_message(msg)) and fleet_cdr.fleet_state_terminal(raw) == bool(n % 2)
    batch, step, ro_back, x_back = fleet_cdr.split_fleet_state(raw)
    assert (batch, step, ro_back) == (5, 9, ro) and np.array_equal(x_back, x)
    cmd = fleet_cdr.encode_fleet_command(cdr.header_bytes(raw), 5, 9, ro, u)
    m = deserialize_message(cmd, FleetCommand)
    assert (m.header.frame_id, m.batch, m.step, list(m.seed), list(m.episode)) == (
        frame_id,
        5,
        9,
        seeds.tolist(),
        episodes.tolist(),
    )
    assert np.array_equal(np.asarray(m.u), u.ravel()) and len(cmd) == len(serialize_message(m))
    assert fleet_cdr.split_fleet_command(cmd)[2] == ro
