"""Suppressor node: subscribes the raw command, publishes the applied command and a status.

Wires :mod:`suppressor_node.core` to topics (remappable: ``cmd_in``, ``cmd_out``, ``status``,
``episode``). Never forwards a NaN/Inf or wrong-length command: it is counted, logged once per
burst, and the last valid applied command (or the safe command) is sent in its place. If raw
commands stop for ``watchdog_timeout`` during an episode (counted from the last raw command or
from the episode's start, whichever is later) it publishes ``safe_command`` with the counters of the
last answered step (so a lockstep plant does not mistake it for a fresh step) and says so in
its status.
"""

from __future__ import annotations

import math
import time

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from planar_quad_msgs.msg import EpisodeInfo, FleetCommand, FleetState, PlanarQuadState, SuppressorStatus
from quad_sim import cdr
from quad_sim.ros_util import (
    LATCHED_QOS,
    ManagedNode,
    ParamSpec,
    declare_params,
    int_at_least,
    number_in,
    one_of,
    run_node,
)
from suppressor_node.adapters import ADAPTERS
from suppressor_node.core import MODES, NOISE_KINDS, FleetSuppressor, Suppressor, SuppressorConfig, config_from_params

#: message_type of fleet mode: FleetCommand on quad/fleet/cmd_raw -> quad/fleet/cmd.
FLEET = "fleet_command"


def _floats(v: object) -> str | None:
    if isinstance(v, str):
        return "expected a list of finite floats"
    ok = all(isinstance(x, float) and np.isfinite(x) for x in v)  # type: ignore[attr-defined]
    return None if ok else "expected a list of finite floats"


PARAMS = [
    ParamSpec("beta", 1.0, "Smoothing factor in (0, 1]; 1 = unsuppressed. Applies from the next step.",
              number_in(0.0, 1.0, lo_open=True)),
    ParamSpec("mode", "command", "command: smooth u_pi + eta; injection: smooth only eta. Next episode.",
              one_of(*MODES)),
    ParamSpec("noise_kind", "none", "Source noise: none, white (Gaussian) or ou (AR(1)). Next episode.",
              one_of(*NOISE_KINDS)),
    ParamSpec("noise_std", 0.0, "Noise standard deviation in command units (>= 0). Next episode.", number_in(0.0, None)),
    ParamSpec("noise_correlation", 0.0, "ou: per-step correlation rho in [0, 1). Next episode.",
              number_in(0.0, 1.0, hi_open=True)),
    ParamSpec("seed", 0, "Noise seed; eta of (seed, episode) is the same in paired conditions. Next episode.",
              int_at_least(0)),
    ParamSpec("enabled", True, "false: pass u_pi through untouched (no noise, no smoothing)."),
    ParamSpec("watchdog_timeout", 0.5, "Seconds without a raw command before safe_command is sent (0 = off).",
              number_in(0.0, None)),
    ParamSpec("safe_command", Parameter.Type.DOUBLE_ARRAY, "Command sent while the watchdog is active "
              "(action_dim values; unset = zeros, e.g. hover thrust for rotor_command).", _floats),
    ParamSpec("safe_command_period", 0.02, "Seconds between safe commands while the watchdog is active.",
              number_in(0.0, None, lo_open=True), True),
    ParamSpec("message_type", "rotor_command", "rotor_command, float64_multi_array, twist, or fleet_command "
              "(FleetCommand on quad/fleet/cmd_raw -> quad/fleet/cmd; each slot filtered with its own state and "
              "its own noise stream (seed, episode) taken from the message; no status topic).",
              one_of(*ADAPTERS, FLEET), True),
    ParamSpec("action_dim", 2, "Command length (fixed by rotor_command = 2 and twist = 6).",
              int_at_least(1), True),
    ParamSpec("qos_reliability", "reliable", "QoS reliability of the command topics (match your stack).",
              one_of("reliable", "best_effort"), True),
    ParamSpec("qos_depth", 100, "KEEP_LAST depth of the command topics (the graph's STREAM_QOS depth).",
              int_at_least(1), True),
    ParamSpec("publish_status", True, "Publish SuppressorStatus for every step."),
]


class SuppressorNode(ManagedNode):
    """Input-side suppressor between any policy and any plant."""

    def __init__(self) -> None:
        super().__init__("suppressor")
        self.p = declare_params(self, PARAMS, self._on_change)
        if self.p["message_type"] == FLEET:
            self._init_fleet()
            return
        self.fleet = None
        self.adapter = ADAPTERS[self.p["message_type"]]
        if self.adapter.fixed_dim is not None and self.p["action_dim"] != self.adapter.fixed_dim:
            if self.p["action_dim"] != 2:  # 2 is the default; anything else was asked for explicitly
                raise ValueError(f"parameter action_dim={self.p['action_dim']} refused: message_type "
                                 f"{self.adapter.name} has {self.adapter.fixed_dim} components")
        self.dim = self.adapter.fixed_dim or self.p["action_dim"]
        self._check_safe_command()
        self.core = Suppressor(self._config())
        qos = self._command_qos()
        self.pub = self.create_publisher(self.adapter.msg_type, "quad/cmd", qos)
        self.pub_status = self.create_publisher(SuppressorStatus, "quad/suppressor/status", qos)
        self.sub = self.create_subscription(self.adapter.msg_type, "quad/cmd_raw", self._on_raw, qos,
                                            raw=self.adapter.raw)
        self.sub_info = self.create_subscription(EpisodeInfo, "quad/episode", self._on_episode, LATCHED_QOS)
        self.last_step: int | None = None
        self.last_counters: tuple[int, int] | None = None
        self.last_valid: np.ndarray | None = None
        self.last_template = None
        self.rejected = 0
        self.burst = 0
        self.duplicates = 0
        self.t_last_raw: float | None = None  # since when a command is due (last raw or episode start); None: rests
        self.watchdog_active = False
        self.watchdog_timer = self.create_timer(self.p["safe_command_period"], self._watchdog)
        self.core.reset(0)
        self.get_logger().info(
            f"type={self.adapter.name} dim={self.dim} mode={self.p['mode']} beta={self.p['beta']} "
            f"noise={self.p['noise_kind']}({self.p['noise_std']}, rho={self.p['noise_correlation']}) seed={self.p['seed']}"
        )

    def _check_safe_command(self) -> None:
        """Default ``safe_command`` to zeros of the command length; refuse another length."""
        if self.p["safe_command"] is None:
            self.p["safe_command"] = [0.0] * self.dim
        if len(self.p["safe_command"]) != self.dim:
            raise ValueError(f"parameter safe_command={list(self.p['safe_command'])} refused: expected {self.dim} values")
        self.add_on_set_parameters_callback(self._check_dims)

    def _command_qos(self) -> QoSProfile:
        """QoS of the command topics, from ``qos_depth`` and ``qos_reliability``."""
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=self.p["qos_depth"], durability=DurabilityPolicy.VOLATILE,
            reliability=ReliabilityPolicy.RELIABLE if self.p["qos_reliability"] == "reliable"
            else ReliabilityPolicy.BEST_EFFORT,
        )

    def _init_fleet(self) -> None:
        self.dim = 2
        self._check_safe_command()
        self.fleet = FleetSuppressor(self._config())
        self.core = self.fleet
        qos = self._command_qos()
        self.pub = self.create_publisher(FleetCommand, "quad/fleet/cmd", qos)
        self.sub = self.create_subscription(FleetCommand, "quad/fleet/cmd_raw", self._on_fleet_raw, qos)
        self.batch: int | None = None
        self.last_step: int | None = None
        self.last_fleet: FleetCommand | None = None
        self.last_valid: np.ndarray | None = None
        self.rejected = 0
        self.duplicates = 0
        self.t_last_raw: float | None = None  # since when a command is due (last raw or episode start); None: rests
        self.watchdog_active = False
        self.watchdog_timer = self.create_timer(self.p["safe_command_period"], self._fleet_watchdog)
        self.ended: set[tuple[int, int]] = set()
        self.sub_info = self.create_subscription(EpisodeInfo, "quad/episode", self._on_fleet_episode, QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.get_logger().info(
            f"type={FLEET} mode={self.p['mode']} beta={self.p['beta']} "
            f"noise={self.p['noise_kind']}({self.p['noise_std']}, rho={self.p['noise_correlation']}); "
            "noise seed per slot from the message"
        )

    def _on_fleet_episode(self, msg: EpisodeInfo) -> None:
        """Once every rollout of the current batch has ended no command is due: the watchdog rests."""
        if msg.status == EpisodeInfo.STATUS_STARTED:
            self._command_due_from_now(self.last_fleet is not None)
            return
        self.ended.add((int(msg.seed), int(msg.episode)))
        if self.fleet.slots and all(slot in self.ended for slot in self.fleet.slots):
            self.t_last_raw = None

    def _on_fleet_raw(self, msg: FleetCommand) -> None:
        self._raw_arrived()
        n = len(msg.seed)
        slots = list(zip(msg.seed, msg.episode, strict=False))
        u = np.asarray(msg.u, dtype=float)
        if len(msg.episode) != n or u.size != 2 * n:
            self.rejected += 1
            self.get_logger().warning(f"refused fleet command (batch {msg.batch}, step {msg.step}): {n} seeds, "
                                      f"{len(msg.episode)} episodes and {u.size} values (expected 2 per slot)")
            return
        if msg.batch != self.batch or slots != self.fleet.slots or msg.batch == FleetState.HANDSHAKE_BATCH:
            self.batch = msg.batch
            self.fleet.reset(slots)
            self.ended.difference_update(slots)
            self.last_step = None
            self.last_valid = None
        if self.last_step is not None and msg.step <= self.last_step:
            self.duplicates += 1
            return
        u = u.reshape(n, 2)
        bad = ~np.all(np.isfinite(u), axis=1)
        if bad.any():
            # A slot whose rollout ended (or whose policy failed) is held; the others go on.
            self.rejected += int(bad.sum())
            held = self.last_valid if self.last_valid is not None else np.tile(self.p["safe_command"], (n, 1))
            u = np.where(bad[:, None], held, u)
        res = self.fleet.step(u, msg.step)
        u_app = np.where(bad[:, None], u, res.u_app)
        self.last_step = msg.step
        self.last_valid = u_app
        self._publish_fleet(msg, u_app)
        if msg.batch == FleetState.HANDSHAKE_BATCH:
            self.t_last_raw = None  # a start-up probe: no further command is due, the watchdog rests

    def _publish_fleet(self, template: FleetCommand, u_app: np.ndarray) -> None:
        out = FleetCommand()
        out.header = template.header
        out.batch, out.step, out.seed, out.episode = template.batch, template.step, template.seed, template.episode
        out.u = np.asarray(u_app, dtype=float).ravel().tolist()
        self.last_fleet = out
        self.pub.publish(out)

    def _fleet_watchdog(self) -> None:
        if self.last_fleet is None or not self._safe_command_due():
            return
        n = len(self.last_fleet.seed)
        self._publish_fleet(self.last_fleet, np.tile(np.asarray(self.p["safe_command"], dtype=float), (n, 1)))

    # --- parameters ------------------------------------------------------------------
    def _config(self) -> SuppressorConfig:
        return config_from_params(self.p, self.dim)

    def _check_dims(self, params) -> SetParametersResult:
        for prm in params:
            if prm.name == "safe_command" and len(prm.value) != getattr(self, "dim", len(prm.value)):
                return SetParametersResult(successful=False, reason=(
                    f"parameter safe_command={list(prm.value)} refused: expected {self.dim} values"))
        return SetParametersResult(successful=True)

    def _on_change(self, values: dict) -> None:
        self.p.update(values)
        if hasattr(self, "core"):
            cfg = self._config()
            self.core.reconfigure(beta=cfg.beta, mode=cfg.mode, noise=cfg.noise, seed=cfg.seed, enabled=cfg.enabled)

    # --- episodes --------------------------------------------------------------------
    def _start_episode(self, episode: int) -> None:
        self.core.reset(episode)
        self.last_step = None
        self.last_valid = None

    def _on_episode(self, msg: EpisodeInfo) -> None:
        if msg.status == EpisodeInfo.STATUS_STARTED:
            self._command_due_from_now(self.last_template is not None)
            # Commands with counters say their episode themselves, and they are authoritative:
            # episode info on another topic can arrive early or late relative to them (executor
            # order, DDS repair). Only uncounted types (Float64MultiArray, Twist) reset from it,
            # and only forward, so a late STARTED of an earlier episode never restarts the filter.
            if self.adapter.counted:
                return
            if msg.episode > self.core.episode or self.core.episode == PlanarQuadState.HANDSHAKE_EPISODE:
                self._start_episode(int(msg.episode))
        elif msg.episode == self.core.episode:
            self.t_last_raw = None  # between episodes no command is due: the watchdog rests

    # --- commands --------------------------------------------------------------------
    def _on_raw(self, msg) -> None:
        self._raw_arrived()
        try:
            vec, counters = self.adapter.unpack(msg)
        except ValueError as exc:
            self._refused(f"refused raw command message: {exc}")
            return
        if counters is not None:
            episode, step = counters
            # The simulator repeats its start-up probe (same counters) until one answer gets
            # through: every repeat is answered afresh, never dropped as a duplicate step.
            if episode != self.core.episode or episode == PlanarQuadState.HANDSHAKE_EPISODE:
                self._start_episode(episode)
            if self.last_step is not None and step <= self.last_step:
                self.duplicates += 1  # a repeat or out-of-order step is not filtered twice
                return
        else:
            step = self.core.next_step
            counters = (self.core.episode, step)
        reason = None
        if vec.shape != (self.dim,):
            reason = f"length {vec.size}, expected {self.dim}"
        elif not all(map(math.isfinite, vec.tolist())):
            reason = f"non-finite values {vec.tolist()}"
        if reason is not None:
            self._refused(f"refused raw command (episode {counters[0]}, step {step}): {reason}; "
                          "holding the last valid applied command")
            held = self.last_valid if self.last_valid is not None else np.asarray(self.p["safe_command"], dtype=float)
            eta = np.full(self.dim, np.nan)
            self._publish(held, msg, counters, np.full(self.dim, np.nan), eta, np.full(self.dim, np.nan))
            self.last_step = step
            self.core.next_step = step + 1
            return
        if self.burst:
            self.get_logger().info(f"valid raw commands again after {self.burst} refused")
            self.burst = 0
        res = self.core.step(vec, step)
        self.last_step = step
        self.last_valid = res.u_app
        self._publish(res.u_app, msg, counters, res.u_pi, res.eta, res.u_raw)
        if counters[0] == PlanarQuadState.HANDSHAKE_EPISODE:
            self.t_last_raw = None  # a start-up probe: no further command is due, the watchdog rests

    def _raw_arrived(self) -> None:
        """A raw command came: a command is due again from now, and an active watchdog releases."""
        self.t_last_raw = time.monotonic()
        if self.watchdog_active:
            self.watchdog_active = False
            self.get_logger().info("raw commands are back: watchdog released")

    def _refused(self, warning: str) -> None:
        """Count a refused raw command; the first of a burst is logged."""
        self.rejected += 1
        self.burst += 1
        if self.burst == 1:
            self.get_logger().warning(warning)

    def _publish(self, u_app, template, counters, u_pi, eta, u_raw, watchdog: bool = False) -> None:
        self.last_counters = counters
        self.last_template = template
        self.pub.publish(self.adapter.pack(u_app, template, counters))
        if self.p["publish_status"]:
            mode = SuppressorStatus.MODE_COMMAND if self.core.config.mode == "command" else SuppressorStatus.MODE_INJECTION
            self.pub_status.publish(cdr.encode_status(
                self.adapter.header_bytes(template), int(counters[0]), int(counters[1]), mode,
                float(self.core.config.beta), [np.asarray(v, dtype=float).tolist() for v in (u_pi, eta, u_raw, u_app)],
                watchdog, self.rejected))

    def _command_due_from_now(self, answered_before: bool) -> None:
        """An episode started: a command is due from now, so a resting watchdog counts from here
        and also catches a policy that died between episodes (once one command was answered,
        so the safe command has counters to carry)."""
        if self.t_last_raw is None and answered_before:
            self.t_last_raw = time.monotonic()

    def _safe_command_due(self) -> bool:
        """True once raw commands have been missing for ``watchdog_timeout`` (0 = off) while
        one is due; the first time, the watchdog becomes active and says so."""
        timeout = self.p["watchdog_timeout"]
        if timeout <= 0 or self.t_last_raw is None or time.monotonic() - self.t_last_raw <= timeout:
            return False
        if not self.watchdog_active:
            self.watchdog_active = True
            self.get_logger().warning(f"no raw command for {timeout} s: publishing safe_command {self.p['safe_command']}")
        return True

    def _watchdog(self) -> None:
        if not self._safe_command_due():
            return
        safe = np.asarray(self.p["safe_command"], dtype=float)
        nan = np.full(self.dim, np.nan)
        self._publish(safe, self.last_template, self.last_counters or (self.core.episode, 0), nan, nan, nan, watchdog=True)


def main(args: list[str] | None = None) -> int:
    return run_node(SuppressorNode, args, prog="suppressor")


if __name__ == "__main__":
    raise SystemExit(main())
