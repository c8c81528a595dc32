"""A Gymnasium env as a plant of the graph's generic simulator node: its cores, message types
(Observation, ActionCommand, FleetObservation, FleetCommand), topics and codecs
(:class:`planar_quad_common.plant_drivers.Plant`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from gym_sim.core import END_NONE, GymEpisode, GymFleet, GymPlantConfig
from planar_quad_common import cdr, fleet_cdr, gym_cdr, protocol
from planar_quad_msgs.msg import ActionCommand, EpisodeInfo, FleetCommand, FleetObservation, Observation


class GymPlant:
    """One Gymnasium env (:class:`gym_sim.core.GymPlantConfig`) as the graph's plant."""

    episode_info_type = EpisodeInfo
    types = {"state": Observation, "command": ActionCommand, "fleet_state": FleetObservation}
    types["fleet_command"] = FleetCommand
    topics = {
        "state": protocol.GYM_OBS,
        "command": protocol.GYM_COMMAND,
        "fleet_state": protocol.GYM_FLEET_OBS,
        "fleet_command": protocol.GYM_FLEET_COMMAND,
        "episode": protocol.GYM_EPISODE,
    }

    def __init__(self, config: GymPlantConfig) -> None:
        self.config = config
        self.spec = config.spec
        self.key = config.env_id
        self.dt = config.spec.dt
        self.act_dim = config.spec.act_dim
        #: The command held before the first one arrives (realtime mode): 0 clipped to the space.
        self.u_rest = config.spec.clip(np.zeros(self.act_dim))

    def episode_core(self, p: dict[str, Any]) -> GymEpisode:
        return GymEpisode(self.config, p["seed"])

    def fleet_core(self, p: dict[str, Any]) -> GymFleet:
        return GymFleet(self.config)

    def initial_state(self, seed: int, episode: int) -> np.ndarray:
        return np.zeros(6)

    def handshake_state(self) -> bytes:
        """The start-up probe as bytes (the codec's: rosbags reads them, as a bag's analysis does)."""
        hdr = cdr.header(0, 0, self.key)
        return gym_cdr.encode_observation(
            hdr, protocol.HANDSHAKE_EPISODE, 0, False, END_NONE, 0.0, self._probe_observation()
        )

    def fleet_handshake(self) -> bytes:
        hdr = cdr.header(0, 0, self.key)
        return gym_cdr.encode_fleet_observation(
            hdr,
            protocol.HANDSHAKE_BATCH,
            0,
            False,
            fleet_cdr.rollouts([0], [0]),
            np.array([True]),
            np.array([END_NONE]),
            np.zeros(1),
            self._probe_observation()[None, :],
        )

    def _probe_observation(self) -> np.ndarray:
        """What the start-up probe carries: episode 0's reset observation (a valid input of the
        policy, so its answer is a real command through the whole chain)."""
        if not hasattr(self, "_probe"):
            r = self.config.rollout()
            self._probe = r.reset(0, 0).copy()
            r.env.close()
        return self._probe

    def encode_state(self, hdr: bytes, core: GymEpisode, terminal: bool) -> bytes:
        r = core.r
        extra = (r.true_obs, r.noise) if r.noisy else (None, None)
        return gym_cdr.encode_observation(hdr, r.episode, r.step, terminal, r.end, r.reward, r.obs, *extra)

    def decode_command(self, raw: bytes) -> tuple[int, int, np.ndarray]:
        return gym_cdr.decode_action(raw)

    def encode_fleet_state(
        self, hdr: bytes, batch: int, core: GymFleet, terminal: bool, rollouts: bytes
    ) -> bytes:
        rs = core.rs
        extra = (
            (np.stack([r.true_obs for r in rs]), np.stack([r.noise for r in rs]))
            if self.config.std.any()
            else (None, None)
        )
        ends = np.array([r.end for r in rs], dtype=np.uint8)
        return gym_cdr.encode_fleet_observation(
            hdr,
            batch,
            core.step,
            terminal,
            rollouts,
            core.active,
            ends,
            core.rewards,
            core.observations(),
            *extra,
        )
