"""A Gymnasium plant's graph bags as episodes, no rclpy: every rollout's observations (as the
policy saw them, and the env's own when there was sensor noise), its policy and applied
commands, its rewards and how it ended, from the vehicle topics (``gym/obs``, ``gym/cmd_raw``,
``gym/cmd``) or the fleet ones (``gym/fleet/...``), with the episode records (``gym/episode``).
Read straight from the MCAP bytes (:func:`analyzer_node.bag.mcap_scan.scan_raw`) up to any
damage; what a rollout lacks is said, never guessed.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from analyzer_node.bag.mcap_scan import RawScan, scan_raw
from gym_sim.reference import GymRollout
from planar_quad_common import cdr, fleet_cdr, gym_cdr, protocol
from planar_quad_common.protocol import bag_topic

OBS, CMD, RAW = (bag_topic(t) for t in (protocol.GYM_OBS, protocol.GYM_COMMAND, protocol.GYM_RAW_COMMAND))
FLEET_OBS, FLEET_CMD, FLEET_RAW = (
    bag_topic(t) for t in (protocol.GYM_FLEET_OBS, protocol.GYM_FLEET_COMMAND, protocol.GYM_FLEET_RAW_COMMAND)
)
EPISODE = bag_topic(protocol.GYM_EPISODE)


#: One recorded rollout: the reference runner's record (episode info labels in ``extra``).
GymEpisode = GymRollout


class _Collect:
    """Per-rollout arrays keyed by step while the bag is read."""

    def __init__(self) -> None:
        self.obs: dict[tuple[int, int], dict[int, np.ndarray]] = defaultdict(dict)
        self.true: dict[tuple[int, int], dict[int, np.ndarray]] = defaultdict(dict)
        self.reward: dict[tuple[int, int], dict[int, float]] = defaultdict(dict)
        self.cmd: dict[str, dict[tuple[int, int], dict[int, np.ndarray]]] = {
            "raw": defaultdict(dict),
            "app": defaultdict(dict),
        }
        self.last: dict[tuple[int, int], int] = {}
        self.info: dict[tuple[int, int], Any] = {}
        #: The run seed of a vehicle-form bag (its first episode record's).
        self.seed: int | None = None

    def observation(
        self, key: tuple[int, int], step: int, obs: np.ndarray, true: np.ndarray, reward: float
    ) -> None:
        if key in self.last and step > self.last[key]:
            return  # a frozen slot after its end
        self.obs[key][step] = obs
        if true.size:
            self.true[key][step] = true
        if step:
            self.reward[key][step] = reward


def _on_episode(c: _Collect, topic: str, data: bytes) -> None:
    r = cdr.decode_episode_info(data)
    c.info[(r.seed, r.episode)] = r
    c.seed = r.seed if c.seed is None else c.seed


def _on_obs(c: _Collect, topic: str, data: bytes) -> None:
    o = gym_cdr.decode_observation(data)
    if o.episode == protocol.HANDSHAKE_EPISODE:
        return
    key = (c.seed or 0, o.episode)
    c.observation(key, o.step, o.observation, o.true_observation, o.reward)
    if o.terminal:
        c.last[key] = o.step


def _on_cmd(c: _Collect, topic: str, data: bytes) -> None:
    episode, step, u = gym_cdr.decode_action(data)
    if episode != protocol.HANDSHAKE_EPISODE:
        c.cmd["app" if topic == CMD else "raw"][(c.seed or 0, episode)][step] = u.copy()


def _on_fleet_obs(c: _Collect, topic: str, data: bytes) -> None:
    f = gym_cdr.split_fleet_observation(data)
    if f.batch == protocol.HANDSHAKE_BATCH:
        return
    noisy = f.true_observation.shape[0] > 0
    for i, key in enumerate(fleet_cdr.slots_of(f.rollouts)):
        true = f.true_observation[i] if noisy else np.zeros(0)
        c.observation(key, f.step, f.observation[i], true, float(f.reward[i]))
        if f.end[i] and key not in c.last:
            c.last[key] = f.step


def _on_fleet_cmd(c: _Collect, topic: str, data: bytes) -> None:
    batch, step, rollouts, u = fleet_cdr.split_fleet_command_any(data)
    if batch != protocol.HANDSHAKE_BATCH:
        for i, key in enumerate(fleet_cdr.slots_of(rollouts)):
            c.cmd["app" if topic == FLEET_CMD else "raw"][key][step] = u[i]


_READERS = {
    EPISODE: _on_episode,
    OBS: _on_obs,
    CMD: _on_cmd,
    RAW: _on_cmd,
    FLEET_OBS: _on_fleet_obs,
    FLEET_CMD: _on_fleet_cmd,
    FLEET_RAW: _on_fleet_cmd,
}


def read_gym_bag(bag: str | Path) -> tuple[list[GymEpisode], RawScan]:
    """Every rollout of a Gymnasium plant's bag, in (seed, episode) order, and the scan (whether
    the bag ended cleanly)."""
    scan = RawScan()
    c = _Collect()
    for rec in scan_raw(bag, scan):
        reader = _READERS.get(rec.topic)
        if reader is not None:
            reader(c, rec.topic, rec.data)
    return [_episode(c, key) for key in sorted(c.obs)], scan


def _stack(by_step: dict[int, Any], n: int, what: str, key: tuple[int, int]) -> np.ndarray:
    missing = [k for k in range(n) if k not in by_step]
    if missing:
        raise ValueError(
            f"rollout (seed {key[0]}, episode {key[1]}): {what} of step(s) {missing[:5]} not in the bag"
        )
    return np.asarray([by_step[k] for k in range(n)])


def _episode(c: _Collect, key: tuple[int, int]) -> GymEpisode:
    n = c.last.get(key, max(c.obs[key]))
    info = c.info.get(key)
    app = c.cmd["app"][key]
    raw = c.cmd["raw"][key] or app  # without a suppressor the policy's command is the applied one
    obs = _stack(c.obs[key], n + 1, "the observation", key)
    true = _stack(c.true[key], n + 1, "the true observation", key) if c.true[key] else obs
    d = next(iter(app.values())).size if app else 0
    return GymEpisode(
        env_id=info.scenario if info is not None else "",
        seed=key[0],
        episode=key[1],
        observations=obs,
        true_observations=true,
        u_pi=_stack(raw, n, "the policy command", key).reshape(n, d),
        u_app=_stack(app, n, "the applied command", key).reshape(n, d),
        rewards=np.asarray([c.reward[key][k] for k in range(1, n + 1)], dtype=float),
        status=protocol.STATUS_NAMES.get(info.status, "") if info is not None else "",
        reason=info.reason if info is not None else "",
        extra={} if info is None else {"beta": info.beta, "condition": info.condition},
    )
