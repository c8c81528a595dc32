"""The plant node's fleet mode, for any plant: N rollouts per fleet message, lockstep.

Each message carries every slot's (seed, episode), state and activity; a slot whose rollout
ended (bounds, bad command, the env's own end) stays in the batch, inactive, until the whole
batch is done.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Iterable

import numpy as np

from planar_quad_common import cdr, fleet_cdr, protocol
from planar_quad_common.plant_drivers import Driver
from planar_quad_common.plant_node import PlantNode
from planar_quad_common.qos import STREAM_QOS, STREAM_WRITER_QOS, episode_burst_qos
from planar_quad_common.rollouts import fleet_slots, sim_time, stamp_parts


class FleetDriver(Driver):
    """N rollouts per fleet state/command message (the plant's fleet topics), lockstep."""

    def __init__(self, node: PlantNode) -> None:
        super().__init__(node)
        seeds = list(self.p["seeds"] or [self.p["seed"]])
        self.batches = fleet_slots(seeds, self.episodes, self.p["fleet_size"])
        self.fleet = self.plant.fleet_core(self.p)
        self.batch = -1
        # Every slot's EpisodeInfo goes out in one burst at batch start and end: keep them all.
        self.info_qos = episode_burst_qos(self.p["fleet_size"])
        types, topics = self.plant.types, self.plant.topics
        self.pub_state = node.create_publisher(types["fleet_state"], topics["fleet_state"], STREAM_WRITER_QOS)
        self.sub_cmd = node.create_subscription(
            types["fleet_command"], topics["fleet_command"], self._on_cmd, STREAM_QOS, raw=True
        )
        self._rollouts: tuple[int, bytes] = (-1, b"")

    @property
    def n_rollouts(self) -> int:
        return sum(len(b) for b in self.batches)

    def set_state_limit(self, limit: float) -> None:
        self.fleet.state_limit = limit

    def publish_handshake(self) -> None:
        self.pub_state.publish(self.plant.fleet_handshake())

    def start(self) -> None:
        self._watch(self._watchdog)
        self._start_next_batch()

    def _start_next_batch(self) -> None:
        self.batch += 1
        if self.batch >= len(self.batches):
            self.node.finish()
            return
        self.fleet.reset(self.batches[self.batch])
        self.running = True
        for i, (seed, episode) in enumerate(self.fleet.slots):
            self.node.publish_info(
                protocol.STATUS_STARTED, "", seed, episode, 0, x0=self.fleet.initial_state(i)
            )
        self._publish_state()

    def _end_slots(self, slots: Iterable[int]) -> None:
        for i in slots:
            seed, episode = self.fleet.slots[i]
            status, reason = self.fleet.outcome(int(i))
            self.node.publish_info(status, reason, seed, episode, self.fleet.steps_completed(i))
            if status == protocol.STATUS_ABORTED:
                self.aborted.append((episode, reason))
                self.node.get_logger().warning(f"rollout (seed {seed}, episode {episode}) aborted: {reason}")
            else:
                self.completed += 1

    def _on_cmd(self, raw: bytes) -> None:
        try:
            batch, step, _, u = fleet_cdr.split_fleet_command(raw, self.plant.act_dim)
        except (ValueError, IndexError, struct.error) as exc:
            self.node.refuse_message("fleet command", exc)
            return
        if batch == protocol.HANDSHAKE_BATCH:
            self.node.handshake_answered()
            return
        if not self.running or batch != self.batch or step != self.fleet.step:
            self.stale += 1
            return
        n, d = len(self.fleet.slots), self.plant.act_dim
        if u.size != d * n:
            self.stale += 1
            self.node.get_logger().warning(
                f"fleet command for batch {batch} step {step} has {u.size} "
                f"values, expected {d * n} ({d} per slot); ignored"
            )
            return
        was_active = self.fleet.active.copy()
        self.fleet.apply(np.array(u, dtype=float))  # (a copy: u is a view of the message)
        self._end_slots(np.flatnonzero(was_active & ~self.fleet.active))
        if self.fleet.done:
            self.running = False
            still = np.flatnonzero(self.fleet.active)
            self.fleet.finish()  # the horizon ends the slots still running
            self._publish_state(terminal=True)
            self._end_slots(still)
            self._start_next_batch()
        else:
            self._publish_state()

    def _watchdog(self) -> None:
        if not self._timed_out():
            return
        self.running = False
        reason = (
            f"no fleet command for batch {self.batch} step {self.fleet.step} within "
            f"cmd_timeout={self.p['cmd_timeout']} s"
        )
        active = np.flatnonzero(self.fleet.active)
        for i in active:
            self.fleet.abort(int(i), reason)
        self._end_slots(active)
        self._start_next_batch()

    def _publish_state(self, terminal: bool = False) -> None:
        """The batch's FleetState (and /clock), as bytes (:mod:`planar_quad_common.fleet_cdr`)."""
        f = self.fleet
        sec, nanosec = stamp_parts(sim_time(self.batch, f.step, f.horizon, self.plant.dt))
        if self._rollouts[0] != self.batch:  # the batch's seed and episode arrays, once per batch
            self._rollouts = (
                self.batch,
                fleet_cdr.rollouts([s for s, _ in f.slots], [e for _, e in f.slots]),
            )
        raw = self.plant.encode_fleet_state(
            cdr.header(sec, nanosec, self.plant.key), self.batch, f, terminal, self._rollouts[1]
        )
        self.t_sent = time.monotonic()
        self.pub_state.publish(raw)
        if self.p["publish_clock"]:
            self.node.pub_clock.publish(cdr.encode_clock(sec, nanosec))


def make_driver(node: PlantNode) -> Driver:
    """The driver the node's parameters ask for; ValueError for a combination that cannot run."""
    from planar_quad_common.plant_drivers import LockstepDriver, RealtimeDriver
    from planar_quad_common.plant_node import check_counters

    check_counters(node.p, node.plant.dt)
    if node.p["fleet_size"]:
        if node.p["timing_mode"] != "lockstep":
            raise ValueError(
                f"parameter fleet_size={node.p['fleet_size']} refused: fleet mode needs "
                f"timing_mode lockstep, got {node.p['timing_mode']!r}"
            )
        return FleetDriver(node)
    return LockstepDriver(node) if node.p["timing_mode"] == "lockstep" else RealtimeDriver(node)
