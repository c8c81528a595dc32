"""Synthetic bags with known contents, written through the real BagWriter."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from ament_index_python.packages import get_package_share_directory
from rclpy.serialization import serialize_message

from analyzer_node.bag import BagWriter, load_msgdefs
from planar_quad_msgs.msg import EpisodeInfo, PlanarQuadState, RotorCommand

MSG_DIR = Path(get_package_share_directory("planar_quad_msgs")) / "msg"
TOPICS = {
    "/quad/state": "planar_quad_msgs/msg/PlanarQuadState",
    "/quad/cmd_raw": "planar_quad_msgs/msg/RotorCommand",
    "/quad/cmd": "planar_quad_msgs/msg/RotorCommand",
    "/quad/episode": "planar_quad_msgs/msg/EpisodeInfo",
}


def episode_info(
    scenario: str,
    seed: int,
    episode: int,
    n_episodes: int,
    horizon: int,
    noise: float,
    beta: float,
    condition: str,
    mode: str,
    status: int,
    steps: int = 0,
) -> EpisodeInfo:
    """The EpisodeInfo the simulator would publish for one rollout of these labels."""
    return EpisodeInfo(
        scenario=scenario,
        seed=seed,
        episode=episode,
        n_episodes=n_episodes,
        horizon=horizon,
        dt=0.02,
        noise_level=noise,
        noise_kind="white",
        beta=beta,
        condition=condition,
        suppressor_mode=mode,
        status=status,
        steps_completed=steps,
    )


def typestore(*names: str):
    """rosbags' Kilted store with the given planar_quad_msgs types registered from their .msg."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_KILTED)
    for name in names:
        store.register(
            get_types_from_msg((MSG_DIR / f"{name}.msg").read_text(), f"planar_quad_msgs/msg/{name}")
        )
    return store


def write_run(
    path: Path,
    states: np.ndarray,
    u_app: np.ndarray,
    u_pi: np.ndarray,
    *,
    scenario="nominal_hover",
    seed=0,
    beta=1.0,
    condition="white",
    noise=0.1,
    mode="injection",
    chunk_messages=256,
    close=True,
) -> BagWriter:
    """A bag of E episodes: states (E, T+1, 6), u_app and u_pi (E, T, 2), with EpisodeInfo."""
    w = BagWriter(path, TOPICS, load_msgdefs([MSG_DIR], "planar_quad_msgs"), chunk_messages=chunk_messages)
    t = 0
    n_ep, horizon = u_app.shape[0], u_app.shape[1]
    for e in range(n_ep):
        info = episode_info(
            scenario, seed, e, n_ep, horizon, noise, beta, condition, mode, EpisodeInfo.STATUS_STARTED
        )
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


def _write_batch(
    w, t: int, b: int, idx: list[int], slots, states, u_app, u_pi, aborted: dict[int, int]
) -> int:
    """One batch's states and commands; returns the last log time used."""
    from planar_quad_msgs.msg import FleetCommand, FleetState

    horizon = u_app.shape[1]
    seeds, eps = [slots[i][0] for i in idx], [slots[i][1] for i in idx]
    for k in range(horizon + 1):
        s = FleetState(
            batch=b,
            step=k,
            terminal=k == horizon,
            seed=seeds,
            episode=eps,
            active=[aborted.get(i, horizon + 1) > k for i in idx],
        )
        s.state = states[idx, k].ravel().tolist()
        t += 1
        w.write("/quad/fleet/state", t, serialize_message(s))
        if k < horizon:
            for topic, u in (("/quad/fleet/cmd_raw", u_pi), ("/quad/fleet/cmd", u_app)):
                c = FleetCommand(batch=b, step=k, seed=seeds, episode=eps)
                c.u = u[idx, k].ravel().tolist()
                t += 1
                w.write(topic, t, serialize_message(c))
    return t


def write_fleet_run(
    path: Path,
    slots: list[tuple[int, int]],
    states: np.ndarray,
    u_app: np.ndarray,
    u_pi: np.ndarray,
    *,
    batch_size: int,
    scenario="nominal_hover",
    beta=1.0,
    condition="white",
    noise=0.1,
    mode="injection",
    aborted: dict[int, int] | None = None,
) -> None:
    """A fleet bag: rollouts ``slots`` (states (R, T+1, 6), u (R, T, 2)) in batches of
    ``batch_size``; ``aborted`` maps a slot index to the step its rollout ended at."""
    aborted = aborted or {}
    w = BagWriter(path, FLEET_TOPICS, load_msgdefs([MSG_DIR], "planar_quad_msgs"))
    horizon = u_app.shape[1]
    t = 0

    def info(i: int, status: int, steps: int) -> bytes:
        seed, e = slots[i]
        return serialize_message(
            episode_info(scenario, seed, e, len(slots), horizon, noise, beta, condition, mode, status, steps)
        )

    for b, lo in enumerate(range(0, len(slots), batch_size)):
        idx = list(range(lo, min(lo + batch_size, len(slots))))
        for i in idx:
            t += 1
            w.write("/quad/episode", t, info(i, EpisodeInfo.STATUS_STARTED, 0))
        t = _write_batch(w, t, b, idx, slots, states, u_app, u_pi, aborted)
        for i in idx:
            t += 1
            end = aborted.get(i)
            w.write(
                "/quad/episode",
                t,
                info(
                    i,
                    EpisodeInfo.STATUS_ABORTED if end is not None else EpisodeInfo.STATUS_COMPLETED,
                    horizon if end is None else end,
                ),
            )
    w.close()
