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
