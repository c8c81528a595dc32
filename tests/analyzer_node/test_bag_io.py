"""Bag I/O core: rosbag2/MCAP round trip, metadata, clear errors."""

from pathlib import Path

import numpy as np
import pytest
from ament_index_python.packages import get_package_share_directory
from rclpy.serialization import serialize_message

from analyzer_node.bag import BagError, BagWriter, load_msgdefs, read_config, read_messages, read_metadata
from analyzer_node.graph_bags.records import load_run
from planar_quad_msgs.msg import EpisodeInfo, PlanarQuadState, RotorCommand

MSG_DIR = Path(get_package_share_directory("planar_quad_msgs")) / "msg"
TOPICS = {
    "/quad/state": "planar_quad_msgs/msg/PlanarQuadState",
    "/quad/cmd": "planar_quad_msgs/msg/RotorCommand",
    "/quad/episode": "planar_quad_msgs/msg/EpisodeInfo",
}


def _write(path, steps=5):
    w = BagWriter(
        path, TOPICS, load_msgdefs([MSG_DIR], "planar_quad_msgs"), {"planar_quad.config": '{"seed": 7}'}
    )
    for k in range(steps + 1):
        s = PlanarQuadState(episode=2, step=k, terminal=k == steps)
        s.state = np.arange(6.0) + k / 3
        w.write("/quad/state", 1000 + 10 * k, serialize_message(s))
        if k < steps:
            w.write(
                "/quad/cmd",
                1005 + 10 * k,
                serialize_message(RotorCommand(episode=2, step=k, u=[0.1 * k, -0.2])),
            )
    w.write(
        "/quad/episode",
        2000,
        serialize_message(
            EpisodeInfo(
                episode=2,
                n_episodes=3,
                status=EpisodeInfo.STATUS_COMPLETED,
                scenario="nominal_hover",
                steps_completed=steps,
                horizon=steps,
            )
        ),
    )
    w.close()
    return w


def test_round_trip_of_the_project_types(tmp_path):
    bag = tmp_path / "bag"
    w = _write(bag)
    assert w.counts == {"/quad/state": 6, "/quad/cmd": 5, "/quad/episode": 1}
    meta = read_metadata(bag)
    assert meta["storage_identifier"] == "mcap" and meta["message_count"] == 12
    assert read_config(bag) == {"seed": 7}
    rec = load_run(bag)
    assert np.array_equal(rec.episode_states(2)[4], np.arange(6.0) + 4 / 3)  # float64 exact through CDR
    assert rec.episode_commands("/quad/cmd", 2).shape == (5, 2)
    assert rec.terminal == {(2, 5)} and rec.episodes[2]["status"] == "completed"
    assert not rec.duplicates
    assert rec.missing_steps([2], 5) == {"state": [], "/quad/cmd": []}
    times = [t for _, t, _ in read_messages(bag)]
    assert times == sorted(times)


def test_existing_output_is_refused_and_left_alone(tmp_path):
    bag = tmp_path / "bag"
    _write(bag)
    before = sorted(p.name for p in bag.iterdir())
    with pytest.raises(BagError, match="already exists"):
        BagWriter(bag, TOPICS)
    assert sorted(p.name for p in bag.iterdir()) == before


def test_unknown_type_and_missing_metadata_give_clear_errors(tmp_path):
    with pytest.raises(BagError, match=r"unknown message types \['nope/msg/X'\]"):
        BagWriter(tmp_path / "b", {"/x": "nope/msg/X"})
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match="metadata.yaml is missing"):
        list(read_messages(tmp_path / "empty"))
    with pytest.raises(BagError, match="does not exist"):
        list(read_messages(tmp_path / "absent"))


@pytest.mark.parametrize("compression", ["none", "zstd", "lz4"])
def test_raw_scan_reads_what_the_mcap_library_reads(tmp_path, compression):
    """The project's MCAP record reader against the mcap library's own, on a file the mcap
    library wrote (chunked, each compression), message for message."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    from analyzer_node.bag import RawScan, scan_raw

    path = tmp_path / "x.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=500, compression=getattr(CompressionType, compression.upper()))
        w.start()
        sid = w.register_schema("planar_quad_msgs/msg/RotorCommand", "ros2msg", b"uint32 episode")
        cids = [w.register_channel(t, "cdr", sid) for t in ("/a", "/b")]
        for k in range(300):
            w.add_message(
                cids[k % 2], log_time=k, publish_time=k, data=bytes([k % 256]) * (k % 17 + 1), sequence=k
            )
        w.finish()
    with open(path, "rb") as fh:
        want = [
            (ch.topic, sc.name, m.log_time, m.data)
            for sc, ch, m in make_reader(fh).iter_messages(log_time_order=False)
        ]
    scan = RawScan()
    got = [(t, ty, lt, data) for t, ty, _, lt, data in scan_raw(path, scan)]
    assert scan.complete and got == want and len(got) == 300
