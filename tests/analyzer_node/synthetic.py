"""Synthetic bags with known contents, written through the real BagWriter."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from ament_index_python.packages import get_package_share_directory
from rclpy.serialization import serialize_message

from analyzer_node.bag_io import BagWriter, load_msgdefs
from planar_quad_msgs.msg import EpisodeInfo, PlanarQuadState, RotorCommand

MSG_DIR = Path(get_package_share_directory("planar_quad_msgs")) / "msg"
TOPICS = {
    "/quad/state": "planar_quad_msgs/msg/PlanarQuadState",
    "/quad/cmd_raw": "planar_quad_msgs/msg/RotorCommand",
    "/quad/cmd": "planar_quad_msgs/msg/RotorCommand",
    "/quad/episode": "planar_quad_msgs/msg/EpisodeInfo",
}


def write_run(path: Path, states: np.ndarray, u_app: np.ndarray, u_pi: np.ndarray, *, scenario="nominal_hover",
              seed=0, beta=1.0, condition="white", noise=0.1, mode="injection", chunk_messages=256,
              close=True) -> BagWriter:
    """A bag of E episodes: states (E, T+1, 6), u_app and u_pi (E, T, 2), with EpisodeInfo."""
    w = BagWriter(path, TOPICS, load_msgdefs([MSG_DIR], "planar_quad_msgs"), chunk_messages=chunk_messages)
    t = 0
    n_ep, horizon = u_app.shape[0], u_app.shape[1]
    for e in range(n_ep):
        info = EpisodeInfo(scenario=scenario, seed=seed, episode=e, n_episodes=n_ep, horizon=horizon, dt=0.02,
                           noise_level=noise, noise_kind="white", beta=beta, condition=condition,
                           suppressor_mode=mode, status=EpisodeInfo.STATUS_STARTED)
        w.write("/quad/episode", t, serialize_message(info))
        for k in range(horizon + 1):
            s = PlanarQuadState(episode=e, step=k, terminal=k == horizon)
            s.header.frame_id = scenario
            s.state = states[e, k]
            t += 1
            w.write("/quad/state", t, serialize_message(s))
            if k < horizon:
                for topic, u in (("/quad/cmd_raw", u_pi[e, k]), ("/quad/cmd", u_app[e, k])):
                    c = RotorCommand(episode=e, step=k)
                    c.u = u
                    t += 1
                    w.write(topic, t, serialize_message(c))
        info.status, info.steps_completed = EpisodeInfo.STATUS_COMPLETED, horizon
        t += 1
        w.write("/quad/episode", t, serialize_message(info))
    if close:
        w.close()
    return w
