"""The suppressor node's command channels, one per message family, chosen once at start-up.

A channel owns its topics and its filter state: :class:`VehicleChannel` takes one command per
message (RotorCommand, Float64MultiArray, Twist, through :mod:`suppressor_node.adapters`);
:class:`FleetChannel` takes a FleetCommand with many rollouts, each slot filtered with its own
state and noise stream. The node (:mod:`suppressor_node.node`) owns parameters, QoS, the
watchdog and the safe command, and calls :meth:`Channel.publish_safe` when one is due.
"""

from __future__ import annotations

import struct
from typing import Any

import numpy as np
from geometry_msgs.msg import TwistStamped
from rclpy.qos import QoSProfile

from planar_quad_common import cdr, fleet_cdr, protocol
from planar_quad_common.node import ManagedNode
from planar_quad_common.qos import LATCHED_QOS, latched_qos
from planar_quad_msgs.msg import EpisodeInfo, FleetCommand, SuppressorStatus
from suppressor_node.adapters import Adapter
from suppressor_node.core import FleetSuppressor, Suppressor, SuppressorConfig
from suppressor_node.guard import CommandGuard
from suppressor_node.watchdog import Watchdog

#: Latched history of the fleet's episode info: every slot's record of several batches.
FLEET_EPISODE_DEPTH = 1000


class SuppressorHost(ManagedNode):
    """What a channel uses of the suppressor node (:class:`suppressor_node.node.SuppressorNode`):
    its parameters, configuration, safe command and watchdog."""

    p: dict[str, Any]
    watchdog: Watchdog

    def config(self) -> SuppressorConfig:
        raise NotImplementedError

    def safe_command(self) -> np.ndarray:
        raise NotImplementedError


class Channel:
    """What both channels share: the node, refusal counters and the last valid command."""

    core: Suppressor | FleetSuppressor

    def __init__(self, node: SuppressorHost) -> None:
        self.node = node
        self.last_step: int | None = None
        self.last_valid: np.ndarray | None = None
        self.rejected = 0
        self.duplicates = 0

    def can_publish_safe(self) -> bool:
        """True once a command was answered, so a safe command has counters to carry."""
        return True

    def publish_safe(self, safe: np.ndarray) -> None:
        """The watchdog is active: send ``safe`` in place of the missing command."""
        raise NotImplementedError


class VehicleChannel(Channel):
    """One command per message on ``quad/cmd_raw`` -> ``quad/cmd``, with a status per step."""

    def __init__(
        self, node: SuppressorHost, adapter: Adapter, dim: int, qos: QoSProfile, pub_qos: QoSProfile
    ) -> None:
        super().__init__(node)
        self.adapter = adapter
        self.dim = dim
        self.core = Suppressor(node.config())
        self.guard = CommandGuard(self.core, node.safe_command)
        self.pub = node.create_publisher(adapter.msg_type, adapter.topic("command"), pub_qos)
        self.pub_status = node.create_publisher(SuppressorStatus, adapter.topic("status"), pub_qos)
        self.sub = node.create_subscription(
            adapter.msg_type, adapter.topic("raw"), self._on_raw, qos, raw=adapter.raw
        )
        self.sub_info = node.create_subscription(
            EpisodeInfo, adapter.topic("episode"), self._on_episode, LATCHED_QOS
        )
        self.last_counters: tuple[int, int] | None = None
        self.last_template: Any = None
        self.started = -1  # the episode the plant last said it started
        self.burst = 0
        self.core.reset(0)

    @property  # type: ignore[override]
    def last_valid(self) -> np.ndarray | None:
        """The last valid applied command (the guard's: what a refused command is answered by)."""
        return self.guard.last_valid if "guard" in vars(self) else None

    @last_valid.setter
    def last_valid(self, value: np.ndarray | None) -> None:
        if "guard" in vars(self):
            self.guard.last_valid = value

    def _start_episode(self, episode: int) -> None:
        self.guard.start_episode(episode)
        self.last_step = None

    def _on_episode(self, msg: EpisodeInfo) -> None:
        if msg.status == protocol.STATUS_STARTED:
            self.started = int(msg.episode)
            self.node.watchdog.episode_started(self.last_template is not None)
            # Commands with counters say their episode themselves, and they are authoritative:
            # episode info on another topic can arrive early or late relative to them (executor
            # order, DDS repair). Only uncounted types (Float64MultiArray, Twist) reset from it,
            # and only forward, so a late STARTED of an earlier episode never restarts the filter.
            if self.adapter.counted:
                return
            if msg.episode > self.core.episode or self.core.episode == protocol.HANDSHAKE_EPISODE:
                self._start_episode(int(msg.episode))
        elif msg.episode in (self.core.episode, self.started):
            # Between episodes no command is due: the watchdog rests. The episode the plant last
            # started counts too: with the policy dead, the filter's episode is an older one.
            self.node.watchdog.rest()

    def _on_raw(self, msg: Any) -> None:
        self.node.watchdog.raw_arrived()
        try:
            vec, counters = self.adapter.unpack(msg)
        except ValueError as exc:
            self._refused(f"refused raw command message: {exc}")
            return
        if counters is not None:
            episode, step = counters
            # The simulator repeats its start-up probe (same counters) until one answer gets
            # through: every repeat is answered afresh, never dropped as a duplicate step.
            if episode != self.core.episode or episode == protocol.HANDSHAKE_EPISODE:
                self._start_episode(episode)
            if self.last_step is not None and step <= self.last_step:
                self.duplicates += 1  # a repeat or out-of-order step is not filtered twice
                return
            jump = step - self.core.next_step
            if jump > self.node.p["max_step_skip"]:
                self._refuse_jump(msg, counters, jump)
                return
        else:
            step = self.core.next_step
            counters = (self.core.episode, step)
        reason = self.guard.bad_vector(vec)
        if reason is not None:
            self._hold(msg, counters, step, reason)
            return
        if self.burst:
            self.node.get_logger().info(f"valid raw commands again after {self.burst} refused")
            self.burst = 0
        res, u_app, ok = self.guard.apply(vec, step)
        self.last_step = step
        if not ok:
            self._refused(
                f"non-finite applied command {res.u_app.tolist()} for (episode {counters[0]}, step "
                f"{counters[1]}); holding the last valid applied command"
            )
        self._publish(u_app, msg, counters, res.u_pi, res.eta, res.u_raw)
        if counters[0] == protocol.HANDSHAKE_EPISODE:
            self.node.watchdog.rest()  # a start-up probe: no further command is due, the watchdog rests

    def _refuse_jump(self, msg: Any, counters: tuple[int, int], jump: int) -> None:
        """A step counter far ahead of the episode: refused, the held command answers it, and the
        filter and noise stream stay where they were (the next valid step goes on from there)."""
        self._refused(
            f"refused raw command (episode {counters[0]}, step {counters[1]}): it jumps {jump} steps past "
            f"the next expected step {self.core.next_step}; expected at most max_step_skip="
            f"{self.node.p['max_step_skip']}"
        )
        self._send_held(msg, counters)

    def _send_held(self, msg: Any, counters: tuple[int, int]) -> None:
        nan = np.full(self.dim, np.nan)
        self._publish(self.guard.held(), msg, counters, nan, nan, nan)

    def _hold(self, msg: Any, counters: tuple[int, int], step: int, reason: str) -> None:
        """A refused vector: the last valid applied command (or the safe one) goes out instead."""
        self._refused(
            f"refused raw command (episode {counters[0]}, step {step}): {reason}; "
            "holding the last valid applied command"
        )
        self.guard.refuse(step)
        self._send_held(msg, counters)
        self.last_step = step

    def _refused(self, warning: str) -> None:
        """Count a refused raw command; the first of a burst is logged."""
        self.rejected += 1
        self.burst += 1
        if self.burst == 1:
            self.node.get_logger().warning(warning)

    def _publish(
        self,
        u_app: np.ndarray,
        template: Any,
        counters: tuple[int, int],
        u_pi: np.ndarray,
        eta: np.ndarray,
        u_raw: np.ndarray,
        watchdog: bool = False,
    ) -> None:
        self.last_counters = counters
        self.last_template = template
        stamp = None
        if self.adapter.msg_type is TwistStamped and (watchdog or self.node.p["stamp_policy"] == "now"):
            stamp = self.node.get_clock().now().to_msg()  # what the node sends on its own: now
        self.node.publish(self.pub, self.adapter.pack(u_app, template, counters, stamp))
        if self.node.p["publish_status"]:
            mode = protocol.MODE_COMMAND if self.core.config.mode == "command" else protocol.MODE_INJECTION
            vectors = [np.asarray(v, dtype=float).tolist() for v in (u_pi, eta, u_raw, u_app)]
            self.node.publish(
                self.pub_status,
                cdr.encode_status(
                    self.adapter.header_bytes(template),
                    int(counters[0]),
                    int(counters[1]),
                    mode,
                    float(self.core.config.beta),
                    vectors,
                    watchdog,
                    self.rejected,
                ),
            )

    def publish_safe(self, safe: np.ndarray) -> None:
        self.core.sent_instead(safe)
        self.last_valid = safe.copy()
        nan = np.full(self.dim, np.nan)
        self._publish(
            safe,
            self.last_template,
            self.last_counters or (self.core.episode, 0),
            nan,
            nan,
            nan,
            watchdog=True,
        )


#: The fleet topics of each family: raw commands in, applied commands out, the episode records.
FLEET_TOPICS = {
    "quad": (protocol.FLEET_RAW_COMMAND, protocol.FLEET_COMMAND, protocol.EPISODE),
    "gym": (protocol.GYM_FLEET_RAW_COMMAND, protocol.GYM_FLEET_COMMAND, protocol.GYM_EPISODE),
}


class FleetChannel(Channel):
    """FleetCommand on ``quad/fleet/cmd_raw`` -> ``quad/fleet/cmd`` (a Gymnasium plant's:
    ``gym/fleet/...``, ``dim`` values per slot); no status topic."""

    def __init__(
        self, node: SuppressorHost, qos: QoSProfile, pub_qos: QoSProfile, dim: int = 2, family: str = "quad"
    ) -> None:
        super().__init__(node)
        self.dim = dim
        self.core = self.fleet = FleetSuppressor(node.config())
        raw_topic, cmd_topic, episode_topic = FLEET_TOPICS[family]
        self.pub = node.create_publisher(FleetCommand, cmd_topic, pub_qos)
        self.sub = node.create_subscription(FleetCommand, raw_topic, self._on_raw, qos, raw=True)
        # as bytes, of which only status, seed and episode are read: a batch starts and ends with
        # one record per rollout (288 per CI-3 run)
        self.sub_info = node.create_subscription(
            EpisodeInfo, episode_topic, self._on_episode, latched_qos(FLEET_EPISODE_DEPTH), raw=True
        )
        self.batch: int | None = None
        self.last_fleet: tuple[bytes, int, int, bytes, int] | None = None
        self._rollouts: bytes = b""
        self._slots: list[tuple[int, int]] = []
        self.ended: set[tuple[int, int]] = set()

    def _on_episode(self, raw: bytes) -> None:
        """Once every rollout of the current batch has ended no command is due: the watchdog rests."""
        try:
            if raw[1] == 1:  # little-endian CDR, what every publisher on these machines writes
                status, ids = cdr.episode_info_status(raw), cdr.decode_episode_ids(raw)
            else:
                from rclpy.serialization import deserialize_message

                msg = deserialize_message(raw, EpisodeInfo)
                status, ids = msg.status, (msg.seed, msg.episode)
        except Exception as exc:  # truncated or garbled bytes: refused, counted, the node goes on
            self.node.refuse_message("episode info", exc)
            return
        if status == protocol.STATUS_STARTED:
            self.node.watchdog.episode_started(self.last_fleet is not None)
            return
        self.ended.add((int(ids[0]), int(ids[1])))
        if self.fleet.slots and all(slot in self.ended for slot in self.fleet.slots):
            self.node.watchdog.rest()

    def _on_raw(self, raw: bytes) -> None:
        self.node.watchdog.raw_arrived()
        try:
            batch, step, rollouts, view = fleet_cdr.split_fleet_command(raw, self.dim)
        except (ValueError, IndexError, struct.error) as exc:
            self.rejected += 1
            self.node.get_logger().warning(f"refused fleet command: {exc}")
            return
        u = np.array(view)  # (the message's bytes are read-only)
        if rollouts != self._rollouts:  # a new batch's seeds and episodes (or other ones)
            self._rollouts, self._slots = rollouts, fleet_cdr.slots_of(rollouts)
        slots, n = self._slots, len(self._slots)
        if batch != self.batch or slots != self.fleet.slots or batch == protocol.HANDSHAKE_BATCH:
            self.batch = batch
            self.fleet.reset(slots)
            self.ended.difference_update(slots)
            self.last_step = None
            self.last_valid = None
        if self.last_step is not None and step <= self.last_step:
            self.duplicates += 1
            return
        jump = step - self.fleet.next_step
        if jump > self.node.p["max_step_skip"]:
            self.rejected += 1
            self.node.get_logger().warning(
                f"refused fleet command (batch {batch}, step {step}): it jumps {jump} steps past the "
                f"next expected step; expected at most max_step_skip={self.node.p['max_step_skip']}"
            )
            return
        bad = ~np.all(np.isfinite(u), axis=1)
        if bad.any():
            # A slot whose rollout ended (or whose policy failed) is held; the others go on.
            self.rejected += int(bad.sum())
            held = self._held(n)
            u = np.where(bad[:, None], held, u)
        res = self.fleet.step(u, step)
        u_app = np.where(bad[:, None], u, res.u_app)
        bad_out = ~np.all(np.isfinite(u_app), axis=1)
        if bad_out.any():  # the boundary check, per slot (see CommandGuard.apply)
            self.rejected += int(bad_out.sum())
            self.node.get_logger().warning(
                f"non-finite applied command for {int(bad_out.sum())} slot(s) of batch {batch} step "
                f"{step}; holding their last valid applied command"
            )
            held = self._held(n)
            u_app = np.where(bad_out[:, None], held, u_app)
            self.fleet.sent_instead(u_app)
        self.last_step = step
        self.last_valid = u_app
        self._publish((cdr.header_bytes(raw), batch, step, rollouts, n), u_app)
        if batch == protocol.HANDSHAKE_BATCH:
            self.node.watchdog.rest()  # a start-up probe: no further command is due, the watchdog rests

    def _held(self, n: int) -> np.ndarray:
        """Per slot, what goes out in place of a refused command: the last valid, or the safe one."""
        return self.last_valid if self.last_valid is not None else np.tile(self.node.safe_command(), (n, 1))

    def _publish(self, template: tuple[bytes, int, int, bytes, int], u_app: np.ndarray) -> None:
        """``template``: (header, batch, step, rollouts, n) of the command answered."""
        hdr, batch, step, rollouts, _ = template
        self.last_fleet = template
        self.node.publish(self.pub, fleet_cdr.encode_fleet_command(hdr, batch, step, rollouts, u_app))

    def can_publish_safe(self) -> bool:
        return self.last_fleet is not None

    def publish_safe(self, safe: np.ndarray) -> None:
        assert self.last_fleet is not None
        u = np.tile(safe, (self.last_fleet[4], 1))
        if len(self.fleet.slots) == len(u):
            self.fleet.sent_instead(u)
            self.last_valid = u
        self._publish(self.last_fleet, u)
