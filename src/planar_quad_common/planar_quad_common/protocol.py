"""The graph's protocol constants, once: topic names, handshake counters, status codes. No rclpy.

The values mirror the constants of the ``planar_quad_msgs`` definitions (checked in the
tests), so code without the message packages (offline analysis, bag readers) reads the same
numbers. Topic names are the nodes' defaults, relative so that namespaces and remapping
apply; a bag records them absolute (:func:`bag_topic`).
"""

from __future__ import annotations

from typing import Final

#: Largest value of the messages' uint32 counters (episode, step, seed, batch).
U32_MAX: Final = 2**32 - 1

#: PlanarQuadState.HANDSHAKE_EPISODE: the start-up probe's episode, part of no rollout.
HANDSHAKE_EPISODE: Final = U32_MAX
#: FleetState.HANDSHAKE_BATCH: the fleet start-up probe's batch.
HANDSHAKE_BATCH: Final = U32_MAX

#: EpisodeInfo.status values.
STATUS_STARTED: Final = 0
STATUS_COMPLETED: Final = 1
STATUS_ABORTED: Final = 2
STATUS_NAMES: Final = {STATUS_STARTED: "started", STATUS_COMPLETED: "completed", STATUS_ABORTED: "aborted"}

#: SuppressorStatus.mode values.
MODE_COMMAND: Final = 0
MODE_INJECTION: Final = 1

# Default topic names (relative: remappable and namespaced like any ROS topic).
STATE: Final = "quad/state"
COMMAND: Final = "quad/cmd"
RAW_COMMAND: Final = "quad/cmd_raw"
SUPPRESSOR_STATUS: Final = "quad/suppressor/status"
EPISODE: Final = "quad/episode"
FLEET_STATE: Final = "quad/fleet/state"
FLEET_COMMAND: Final = "quad/fleet/cmd"
FLEET_RAW_COMMAND: Final = "quad/fleet/cmd_raw"
CLOCK: Final = "/clock"
# A Gymnasium plant's topics (gym_sim, and the policy node and suppressor on its message types).
GYM_OBS: Final = "gym/obs"
GYM_COMMAND: Final = "gym/cmd"
GYM_RAW_COMMAND: Final = "gym/cmd_raw"
GYM_SUPPRESSOR_STATUS: Final = "gym/suppressor/status"
GYM_EPISODE: Final = "gym/episode"
GYM_FLEET_OBS: Final = "gym/fleet/obs"
GYM_FLEET_COMMAND: Final = "gym/fleet/cmd"
GYM_FLEET_RAW_COMMAND: Final = "gym/fleet/cmd_raw"
RECORDER_READY: Final = "recorder/ready"


def bag_topic(name: str) -> str:
    """The absolute name a topic has in a bag recorded at the root namespace."""
    return name if name.startswith("/") else "/" + name


#: The graph's topics and their types, as a bag of a run at the root namespace names them.
GRAPH_TOPICS: Final[dict[str, str]] = {
    bag_topic(STATE): "planar_quad_msgs/msg/PlanarQuadState",
    bag_topic(RAW_COMMAND): "planar_quad_msgs/msg/RotorCommand",
    bag_topic(COMMAND): "planar_quad_msgs/msg/RotorCommand",
    bag_topic(SUPPRESSOR_STATUS): "planar_quad_msgs/msg/SuppressorStatus",
    bag_topic(EPISODE): "planar_quad_msgs/msg/EpisodeInfo",
    CLOCK: "rosgraph_msgs/msg/Clock",
    bag_topic(FLEET_STATE): "planar_quad_msgs/msg/FleetState",
    bag_topic(FLEET_RAW_COMMAND): "planar_quad_msgs/msg/FleetCommand",
    bag_topic(FLEET_COMMAND): "planar_quad_msgs/msg/FleetCommand",
}
#: A Gymnasium plant's graph topics and their types, as a bag at the root namespace names them.
GYM_GRAPH_TOPICS: Final[dict[str, str]] = {
    bag_topic(GYM_OBS): "planar_quad_msgs/msg/Observation",
    bag_topic(GYM_RAW_COMMAND): "planar_quad_msgs/msg/ActionCommand",
    bag_topic(GYM_COMMAND): "planar_quad_msgs/msg/ActionCommand",
    bag_topic(GYM_SUPPRESSOR_STATUS): "planar_quad_msgs/msg/SuppressorStatus",
    bag_topic(GYM_EPISODE): "planar_quad_msgs/msg/EpisodeInfo",
    CLOCK: "rosgraph_msgs/msg/Clock",
    bag_topic(GYM_FLEET_OBS): "planar_quad_msgs/msg/FleetObservation",
    bag_topic(GYM_FLEET_RAW_COMMAND): "planar_quad_msgs/msg/FleetCommand",
    bag_topic(GYM_FLEET_COMMAND): "planar_quad_msgs/msg/FleetCommand",
}
