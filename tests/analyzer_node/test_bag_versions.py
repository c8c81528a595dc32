"""Bags for their readers (issue 24, item 4): the recorder's writer writes the metadata version
each distro's rosbag2 writes (Humble 5, Jazzy and Kilted 9), and rosbags and the analysis read
every version it writes."""

import struct

import pytest
import yaml
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from analyzer_node.bag import BagWriter
from analyzer_node.bag.errors import BagError
from analyzer_node.bag.metadata import read_config
from analyzer_node.bag.writer import METADATA_VERSIONS, WRITABLE_VERSIONS, default_metadata_version
from analyzer_node.foreign.read import AnyBag
from planar_quad_common.qos import STREAM_QOS


def _bag(path, version):
    from analyzer_node.bag.qos import offered

    w = BagWriter(
        path,
        {"/x": "std_msgs/msg/Float64"},
        custom_data={"planar_quad.config": '{"scenario": "nominal_hover"}'},
        qos_of=lambda _t: [offered(STREAM_QOS)],
        version=version,
    )
    for k in range(5):
        w.write("/x", 1_000 + k, b"\x00\x01\x00\x00" + struct.pack("<d", 0.5 * k))
    w.close()
    return yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


@pytest.mark.parametrize("version", WRITABLE_VERSIONS)
def test_every_version_written_is_read_by_rosbags_and_the_analysis(tmp_path, version):
    meta = _bag(tmp_path / "bag", version)
    assert meta["version"] == version
    qos = meta["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"]
    if version >= 9:  # a list of profiles with policy names
        assert isinstance(qos, list) and qos[0]["reliability"] == "reliable"
    else:  # Humble's: one YAML string, numeric policies (yaml-cpp reads it as a string)
        assert isinstance(qos, str) and yaml.safe_load(qos)[0]["reliability"] == 1
    with AnyReader([tmp_path / "bag"], default_typestore=get_typestore(Stores.ROS2_KILTED)) as reader:
        got = [reader.deserialize(raw, c.msgtype).data for c, _t, raw in reader.messages()]
        assert reader.connections[0].ext.offered_qos_profiles[0].depth == STREAM_QOS.depth
    assert got == [0.0, 0.5, 1.0, 1.5, 2.0]
    assert read_config(tmp_path / "bag") == {"scenario": "nominal_hover"}
    assert [t for t, _ts, _m in AnyBag(tmp_path / "bag").messages(["/x"])] == ["/x"] * 5


def test_the_default_follows_the_active_distro_and_other_versions_are_refused(tmp_path, monkeypatch):
    monkeypatch.setenv("ROS_DISTRO", "humble")
    assert default_metadata_version() == 5 == METADATA_VERSIONS["humble"]
    monkeypatch.setenv("ROS_DISTRO", "jazzy")
    assert default_metadata_version() == 9
    monkeypatch.delenv("ROS_DISTRO")
    assert default_metadata_version() == 9  # the wheels' distro, Kilted
    with pytest.raises(
        BagError, match=r"metadata version 7 refused: expected one of 5, 9 \(what rosbag2 writes: humble 5"
    ):
        BagWriter(tmp_path / "bag", {"/x": "std_msgs/msg/Float64"}, version=7)
