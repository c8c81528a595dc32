"""The simulator's fleet mode: N rollouts per FleetState/FleetCommand message, lockstep.

Each message carries every slot's (seed, episode), state and activity; a slot whose rollout
ended (bounds, bad command) stays in the batch, inactive, until the whole batch is done.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable, Iterable

import numpy as np

from planar_quad_common import cdr, fleet_cdr, protocol
from planar_quad_common.qos import STREAM_QOS, STREAM_WRITER_QOS, episode_burst_qos
from planar_quad_msgs.msg import FleetCommand, FleetState
from quad_sim.sim_core import FleetSimulator, fleet_slots, sim_time
from quad_sim.sim_drivers import Driver, SimHost, stamp_parts


class FleetDriver(Driver):
    """N rollouts per FleetState/FleetCommand message (quad/fleet/state, quad/fleet/cmd), lockstep."""

    def __init__(self, node: SimHost) -> None:
        super().__init__(node)
        seeds = list(self.p["seeds"] or [self.p["seed"]])
        self.batches = fleet_slots(seeds, self.episodes, self.p["fleet_size"])
        self.fleet = FleetSimulator(self.scenario, self.p["horizon"], self.p["state_limit"])
        self.batch = -1
        # Every slot's EpisodeInfo goes out in one burst at batch start and end: keep them all.
        self.info_qos = episode_burst_qos(self.p["fleet_size"])
        self.pub_state = node.create_publisher(FleetState, protocol.FLEET_STATE, STREAM_WRITER_QOS)
        self.sub_cmd = node.create_subscription(
            FleetCommand, protocol.FLEET_COMMAND, self._on_cmd, STREAM_QOS, raw=True
        )
        self._rollouts: tuple[int, bytes] = (-1, b"")

    @property
    def n_rollouts(self) -> int:
        return sum(len(b) for b in self.batches)

    def set_state_limit(self, limit: float) -> None:
        self.fleet.state_limit = limit

    def publish_handshake(self) -> None:
        msg = FleetState(
            batch=protocol.HANDSHAKE_BATCH, step=0, terminal=False, seed=[0], episode=[0], active=[True]
        )
        msg.header.frame_id = self.scenario.key
        msg.state = np.asarray(self.scenario.x_op, dtype=float).tolist()
        self.pub_state.publish(msg)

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
        for (seed, episode), x0 in zip(self.fleet.slots, self.fleet.states, strict=True):
            self.node.publish_info(protocol.STATUS_STARTED, "", seed, episode, 0, x0=x0.copy())
        self._publish_state()

    def _end_slots(self, slots: Iterable[int], reason_of: Callable[[int], str]) -> None:
        for i in slots:
            seed, episode = self.fleet.slots[i]
            reason = reason_of(i)
            status = protocol.STATUS_ABORTED if reason else protocol.STATUS_COMPLETED
            self.node.publish_info(status, reason, seed, episode, self.fleet.steps_completed(i))
            if reason:
                self.aborted.append((episode, reason))
                self.node.get_logger().warning(f"rollout (seed {seed}, episode {episode}) aborted: {reason}")
            else:
                self.completed += 1

    def _on_cmd(self, raw: bytes) -> None:
        try:
            batch, step, _, u = fleet_cdr.split_fleet_command(raw)
        except (ValueError, IndexError, struct.error) as exc:
            self.node.refuse_message("fleet command", exc)
            return
        if batch == protocol.HANDSHAKE_BATCH:
            self.node.handshake_answered()
            return
        if not self.running or batch != self.batch or step != self.fleet.step:
            self.stale += 1
            return
        n = len(self.fleet.slots)
        if u.size != 2 * n:
            self.stale += 1
            self.node.get_logger().warning(
                f"fleet command for batch {batch} step {step} has {u.size} "
                f"values, expected {2 * n} (2 per slot); ignored"
            )
            return
        was_active = self.fleet.active.copy()
        self.fleet.apply(np.array(u, dtype=float))  # (a copy: u is a view of the message)
        ended = np.flatnonzero(was_active & ~self.fleet.active)
        self._end_slots(ended, lambda i: self.fleet.reasons[int(i)])
        if self.fleet.done:
            self.running = False
            self._publish_state(terminal=True)
            self._end_slots(np.flatnonzero(self.fleet.active), lambda i: "")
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
        self.fleet.active[:] = False
        self.fleet.ended_at[active] = self.fleet.step
        self._end_slots(active, lambda i: reason)
        self._start_next_batch()

    def _publish_state(self, terminal: bool = False) -> None:
        """The batch's FleetState (and /clock), as bytes (:mod:`planar_quad_common.fleet_cdr`)."""
        f = self.fleet
        sec, nanosec = stamp_parts(sim_time(self.batch, f.step, f.horizon, self.scenario.dt))
        if self._rollouts[0] != self.batch:  # the batch's seed and episode arrays, once per batch
            self._rollouts = (
                self.batch,
                fleet_cdr.rollouts([s for s, _ in f.slots], [e for _, e in f.slots]),
            )
        raw = fleet_cdr.encode_fleet_state(
            cdr.header(sec, nanosec, self.scenario.key),
            self.batch,
            f.step,
            terminal,
            self._rollouts[1],
            f.active,
            f.states,
        )
        self.t_sent = time.monotonic()
        self.pub_state.publish(raw)
        if self.p["publish_clock"]:
            self.node.pub_clock.publish(cdr.encode_clock(sec, nanosec))
