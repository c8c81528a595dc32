"""The graph's QoS profiles, each built in one place.

State and command streams are reliable and volatile (lockstep waits on every step; a late
joiner has no use for old steps); episode info is latched (transient local) so a recorder or
a late node learns the episode; a fleet sends one EpisodeInfo per rollout in a burst, so its
latched history is sized to the burst.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: Depth of the stream topics' readers (and of a foreign stack's suppressor topics): what a
#: reader that falls behind keeps queued.
STREAM_DEPTH = 100
#: Depth of the graph's stream writers: the samples a writer keeps to re-send what a reliable
#: reader missed. A reader stalled for a moment (a recorder starved of CPU, whose shared-memory
#: port then overflows) gets them re-sent only while the writer still holds them: with 100, a
#: recorder stopped for 0.3 s in a lockstep run (~1,300 steps/s) lost 55-220 steps for good;
#: with 1000 and the 50 ms heartbeat of :mod:`planar_quad_common.dds_profile` it lost none
#: (tests/graph/test_recording.py, the stalled recorder: it fails without either).
WRITER_DEPTH = 1000
#: Depth of a one-vehicle graph's latched episode info.
LATCHED_DEPTH = 10


def stream_qos(depth: int = STREAM_DEPTH, reliable: bool = True) -> QoSProfile:
    """KEEP_LAST ``depth``, volatile; reliable unless ``reliable`` is false (best effort)."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.VOLATILE,
    )


def latched_qos(depth: int = LATCHED_DEPTH) -> QoSProfile:
    """Reliable, transient local, KEEP_LAST ``depth``: a late subscriber gets the last ``depth``."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


def episode_burst_qos(rollouts_per_message: int) -> QoSProfile:
    """Latched episode info of a fleet: every slot's STARTED and ended record of one batch kept."""
    return latched_qos(max(LATCHED_DEPTH, 2 * rollouts_per_message))


STREAM_QOS = stream_qos()
#: What the graph's nodes publish their streams with (readers take :data:`STREAM_QOS`).
STREAM_WRITER_QOS = stream_qos(WRITER_DEPTH)
LATCHED_QOS = latched_qos()
#: /clock: reliable publisher, which best-effort ``use_sim_time`` subscribers also accept.
CLOCK_QOS = stream_qos(depth=10)
