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


FLEET_TOPICS = {
    "/quad/fleet/state": "planar_quad_msgs/msg/FleetState",
    "/quad/fleet/cmd_raw": "planar_quad_msgs/msg/FleetCommand",
    "/quad/fleet/cmd": "planar_quad_msgs/msg/FleetCommand",
    "/quad/episode": "planar_quad_msgs/msg/EpisodeInfo",
}


def write_fleet_run(path: Path, slots: list[tuple[int, int]], states: np.ndarray, u_app: np.ndarray,
                    u_pi: np.ndarray, *, batch_size: int, scenario="nominal_hover", beta=1.0, condition="white",
                    noise=0.1, mode="injection", aborted: dict[int, int] | None = None) -> None:
    """A fleet bag: rollouts ``slots`` (states (R, T+1, 6), u (R, T, 2)) in batches of
    ``batch_size``; ``aborted`` maps a slot index to the step its rollout ended at."""
    from planar_quad_msgs.msg import FleetCommand, FleetState

    aborted = aborted or {}
    w = BagWriter(path, FLEET_TOPICS, load_msgdefs([MSG_DIR], "planar_quad_msgs"))
    horizon = u_app.shape[1]
    t = 0

    def info(i: int, status: int, steps: int) -> bytes:
        seed, e = slots[i]
        return serialize_message(EpisodeInfo(
            scenario=scenario, seed=seed, episode=e, n_episodes=len(slots), horizon=horizon, dt=0.02,
            noise_level=noise, noise_kind="white", beta=beta, condition=condition, suppressor_mode=mode,
            status=status, steps_completed=steps))

    for b, lo in enumerate(range(0, len(slots), batch_size)):
        idx = list(range(lo, min(lo + batch_size, len(slots))))
        seeds, eps = [slots[i][0] for i in idx], [slots[i][1] for i in idx]
        for i in idx:
            t += 1
            w.write("/quad/episode", t, info(i, EpisodeInfo.STATUS_STARTED, 0))
        for k in range(horizon + 1):
            s = FleetState(batch=b, step=k, terminal=k == horizon, seed=seeds, episode=eps,
                           active=[aborted.get(i, horizon + 1) > k for i in idx])
            s.state = states[idx, k].ravel().tolist()
            t += 1
            w.write("/quad/fleet/state", t, serialize_message(s))
            if k < horizon:
                for topic, u in (("/quad/fleet/cmd_raw", u_pi), ("/quad/fleet/cmd", u_app)):
                    c = FleetCommand(batch=b, step=k, seed=seeds, episode=eps)
                    c.u = u[idx, k].ravel().tolist()
                    t += 1
                    w.write(topic, t, serialize_message(c))
        for i in idx:
            t += 1
            end = aborted.get(i)
            w.write("/quad/episode", t, info(i, EpisodeInfo.STATUS_ABORTED if end is not None
                                             else EpisodeInfo.STATUS_COMPLETED, horizon if end is None else end))
    w.close()
