"""The Gymnasium plant's codecs against rclpy: what we write rclpy reads field for field, and what
rclpy writes we read, with and without the sensor-noise arrays."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

from planar_quad_common import cdr, fleet_cdr, gym_cdr  # noqa: E402
from planar_quad_msgs.msg import ActionCommand, FleetObservation, Observation  # noqa: E402

HDR = cdr.header(3, 5, "Hopper-v5")


def _stamped(msg):
    msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id = 3, 5, "Hopper-v5"
    return msg


@pytest.mark.parametrize("noisy", [False, True])
def test_observation_both_ways(noisy: bool) -> None:
    obs, true, noise = (
        np.array([1.0, -2.5, 3e-9]),
        np.array([0.5, 0.25, 0.125]),
        np.array([0.5, -2.75, -0.125]),
    )
    raw = gym_cdr.encode_observation(
        HDR, 2, 7, True, 1, -1.25, obs, true if noisy else None, noise if noisy else None
    )
    m = deserialize_message(raw, Observation)
    assert (m.episode, m.step, m.terminal, m.end, m.reward) == (2, 7, True, 1, -1.25)
    assert (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id) == (3, 5, "Hopper-v5")
    assert list(m.observation) == obs.tolist()
    assert list(m.true_observation) == (true.tolist() if noisy else [])
    r = gym_cdr.decode_observation(serialize_message(m))
    assert (r.episode, r.step, r.terminal, r.end, r.reward) == (2, 7, True, 1, -1.25)
    assert r.observation.tolist() == obs.tolist()
    assert r.sensor_noise.tolist() == (noise.tolist() if noisy else [])


def test_the_handshake_as_rclpy_writes_it() -> None:
    """rclpy's bytes of an Observation without noise arrays (the simulator's start-up probe)."""
    m = _stamped(Observation(episode=2**32 - 1, step=0, terminal=False, end=0))
    m.header.frame_id = "Pendulum-v1"
    m.observation = [0.5, -0.25, 1.0]
    r = gym_cdr.decode_observation(serialize_message(m))
    assert r.episode == 2**32 - 1 and r.observation.tolist() == [0.5, -0.25, 1.0] and r.sensor_noise.size == 0


def test_action_both_ways() -> None:
    m = deserialize_message(gym_cdr.encode_action(HDR, 1, 2, np.array([0.1, -0.2, 0.3])), ActionCommand)
    assert (m.episode, m.step, list(m.u), m.header.frame_id) == (1, 2, [0.1, -0.2, 0.3], "Hopper-v5")
    raw = serialize_message(_stamped(ActionCommand(episode=1, step=2, u=[0.1, -0.2, 0.3])))
    episode, step, u = gym_cdr.decode_action(raw)
    assert (episode, step, u.tolist()) == (1, 2, [0.1, -0.2, 0.3])


@pytest.mark.parametrize("noisy", [False, True])
def test_fleet_observation_both_ways(noisy: bool) -> None:
    obs = np.arange(6.0).reshape(3, 2)
    raw = gym_cdr.encode_fleet_observation(
        HDR,
        1,
        4,
        False,
        fleet_cdr.rollouts([0, 0, 1], [0, 1, 0]),
        np.array([True, False, True]),
        np.array([0, 1, 0]),
        np.array([1.0, 0.0, 2.0]),
        obs,
        obs + 1 if noisy else None,
        -np.ones((3, 2)) if noisy else None,
    )
    m = deserialize_message(raw, FleetObservation)
    assert (m.batch, m.step, m.terminal, m.obs_dim) == (1, 4, False, 2)
    assert (
        list(m.seed) == [0, 0, 1] and list(m.episode) == [0, 1, 0] and list(m.active) == [True, False, True]
    )
    assert list(m.end) == [0, 1, 0] and list(m.reward) == [1.0, 0.0, 2.0]
    assert list(m.observation) == obs.ravel().tolist()
    r = gym_cdr.split_fleet_observation(serialize_message(m))
    assert r.observation.tolist() == obs.tolist() and r.active.tolist() == [True, False, True]
    assert fleet_cdr.slots_of(r.rollouts) == [(0, 0), (0, 1), (1, 0)]
    assert r.true_observation.shape == ((3, 2) if noisy else (0, 2))


def test_garbage_is_a_value_error() -> None:
    raw = gym_cdr.encode_observation(HDR, 2, 7, False, 0, 0.0, np.ones(11))
    for cut in (raw[:20], raw[:-30]):
        with pytest.raises(ValueError, match="Observation"):
            gym_cdr.decode_observation(cut)
    with pytest.raises(ValueError, match="ActionCommand"):
        gym_cdr.decode_action(gym_cdr.encode_action(HDR, 0, 0, np.ones(3))[:-9])


@pytest.mark.parametrize("noisy", [False, True])
def test_rosbags_reads_what_we_write(noisy: bool) -> None:
    """A bag's analysis decodes these messages with rosbags, which wants an empty sequence at the
    end of a message without the alignment of its values."""
    from pathlib import Path

    from analyzer_node.bag.types import load_msgdefs, make_typestore

    store = make_typestore(
        load_msgdefs([Path(__file__).resolve().parents[2] / "msgs" / "msg"], "planar_quad_msgs")
    )
    obs = np.array([1.0, 2.0, 3.0])
    extra = (obs + 1, -np.ones(3)) if noisy else (None, None)
    m = store.deserialize_cdr(
        gym_cdr.encode_observation(HDR, 2, 7, True, 1, 0.5, obs, *extra), "planar_quad_msgs/msg/Observation"
    )
    assert m.observation.tolist() == obs.tolist() and m.reward == 0.5
    raw = gym_cdr.encode_fleet_observation(
        HDR,
        1,
        4,
        False,
        fleet_cdr.rollouts([0], [3]),
        np.array([True]),
        np.array([0]),
        np.zeros(1),
        obs[None],
        *extra,
    )
    f = store.deserialize_cdr(raw, "planar_quad_msgs/msg/FleetObservation")
    assert f.observation.tolist() == obs.tolist() and f.episode.tolist() == [3]
    a = store.deserialize_cdr(gym_cdr.encode_action(HDR, 1, 2, obs), "planar_quad_msgs/msg/ActionCommand")
    assert a.u.tolist() == obs.tolist()
