"""planar_quad_common.protocol says what the message definitions say."""

from planar_quad_common import protocol
from planar_quad_common.qos import LATCHED_DEPTH, episode_burst_qos, latched_qos, stream_qos
from planar_quad_msgs.msg import EpisodeInfo, FleetState, PlanarQuadState, SuppressorStatus


def test_constants_equal_the_message_definitions():
    assert protocol.HANDSHAKE_EPISODE == PlanarQuadState.HANDSHAKE_EPISODE
    assert protocol.HANDSHAKE_BATCH == FleetState.HANDSHAKE_BATCH
    assert (protocol.STATUS_STARTED, protocol.STATUS_COMPLETED, protocol.STATUS_ABORTED) == (
        EpisodeInfo.STATUS_STARTED,
        EpisodeInfo.STATUS_COMPLETED,
        EpisodeInfo.STATUS_ABORTED,
    )
    assert (protocol.MODE_COMMAND, protocol.MODE_INJECTION) == (
        SuppressorStatus.MODE_COMMAND,
        SuppressorStatus.MODE_INJECTION,
    )
    assert set(protocol.STATUS_NAMES) == {0, 1, 2}


def test_graph_topics_are_the_default_names_made_absolute():
    for name in (
        protocol.STATE,
        protocol.COMMAND,
        protocol.RAW_COMMAND,
        protocol.EPISODE,
        protocol.SUPPRESSOR_STATUS,
        protocol.FLEET_STATE,
        protocol.FLEET_COMMAND,
        protocol.FLEET_RAW_COMMAND,
        protocol.CLOCK,
    ):
        assert protocol.bag_topic(name) in protocol.GRAPH_TOPICS
    assert protocol.bag_topic("/already/absolute") == "/already/absolute"


def test_qos_profiles_are_built_from_one_place():
    assert stream_qos(7, reliable=False).depth == 7
    assert latched_qos().depth == LATCHED_DEPTH
    assert episode_burst_qos(3).depth == LATCHED_DEPTH  # a small fleet keeps the one-vehicle depth
    assert episode_burst_qos(144).depth == 288  # every STARTED and ended record of a batch
