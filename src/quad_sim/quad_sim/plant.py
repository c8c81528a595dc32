"""The planar quadrotor as a plant of the graph's generic simulator node: its cores, message
types, topics and codecs (:class:`planar_quad_common.plant_drivers.Plant`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from planar_quad_common import cdr, fleet_cdr, protocol
from planar_quad_msgs.msg import EpisodeInfo, FleetCommand, FleetState, PlanarQuadState, RotorCommand
from quad_sim.model import ACTION_DIM
from quad_sim.scenarios import Scenario
from quad_sim.sim_core import EpisodeSimulator, FleetSimulator


class QuadPlant:
    """One scenario of the planar quadrotor."""

    act_dim = ACTION_DIM
    episode_info_type = EpisodeInfo
    types = {"state": PlanarQuadState, "command": RotorCommand, "fleet_state": FleetState}
    types["fleet_command"] = FleetCommand
    topics = {
        "state": protocol.STATE,
        "command": protocol.COMMAND,
        "fleet_state": protocol.FLEET_STATE,
        "fleet_command": protocol.FLEET_COMMAND,
        "episode": protocol.EPISODE,
    }

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.key = scenario.key
        self.dt = scenario.dt
        self.u_rest = np.asarray(scenario.u_op, dtype=float)

    def episode_core(self, p: dict[str, Any]) -> EpisodeSimulator:
        return EpisodeSimulator(self.scenario, p["seed"], p["horizon"], p["state_limit"])

    def fleet_core(self, p: dict[str, Any]) -> FleetSimulator:
        return FleetSimulator(self.scenario, p["horizon"], p["state_limit"])

    def initial_state(self, seed: int, episode: int) -> np.ndarray:
        return self.scenario.initial_state(seed, episode)

    def handshake_state(self) -> PlanarQuadState:
        msg = PlanarQuadState(episode=protocol.HANDSHAKE_EPISODE, step=0, terminal=False)
        msg.header.frame_id = self.key
        msg.state = np.asarray(self.scenario.x_op, dtype=float)
        return msg

    def fleet_handshake(self) -> FleetState:
        msg = FleetState(
            batch=protocol.HANDSHAKE_BATCH, step=0, terminal=False, seed=[0], episode=[0], active=[True]
        )
        msg.header.frame_id = self.key
        msg.state = np.asarray(self.scenario.x_op, dtype=float).tolist()
        return msg

    def encode_state(self, hdr: bytes, core: EpisodeSimulator, terminal: bool) -> bytes:
        return cdr.encode_state(hdr, core.episode, core.step, terminal, core.state.tolist())

    def decode_command(self, raw: bytes) -> tuple[int, int, tuple[float, ...]]:
        return cdr.decode_command_tuple(raw)

    def encode_fleet_state(
        self, hdr: bytes, batch: int, core: FleetSimulator, terminal: bool, rollouts: bytes
    ) -> bytes:
        return fleet_cdr.encode_fleet_state(
            hdr, batch, core.step, terminal, rollouts, core.active, core.states
        )
