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

from collections.abc import Callable

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult

from planar_quad_common.node import CHAIN_ACK_TIMEOUT, run_node
from planar_quad_common.params import declare_params
from planar_quad_common.qos import WRITER_DEPTH, stream_qos
from suppressor_node import diagnostics
from suppressor_node.adapters import ADAPTERS
from suppressor_node.chain import parse_chain, ramp_toward
from suppressor_node.channels import Channel, FleetChannel, SuppressorHost, VehicleChannel
from suppressor_node.core import SuppressorConfig, beta_chain_clash, config_from_params
from suppressor_node.filters import StageError
from suppressor_node.params import FLEETS, PARAMS
from suppressor_node.watchdog import Watchdog


class SuppressorNode(SuppressorHost):
    """Input-side suppressor between any policy and any plant (see the module docstring)."""

    #: In front of a robot, flooded by a foreign stack: memory bounded by the QoS depth.
    executor_kind = "single"

    def __init__(self) -> None:
        super().__init__("suppressor")
        self.declare()
        self.configure_channel()

    def declare(self, locked: Callable[[], bool] | None = None) -> None:
        """Declare and validate the parameters (what exists before a lifecycle configure;
        ``locked``: read-only parameters are refused only while it says so)."""
        self.p = declare_params(self, PARAMS, self._on_change, locked)
        self.watchdog = Watchdog(self.get_logger())
        self.channel: Channel | None = None

    def configure_channel(self) -> None:
        """Topics, the core, the timers: what a lifecycle ``configure`` builds."""
        clash = beta_chain_clash(self.p["beta"], self.p["filter_chain"])
        if clash is not None:
            raise ValueError(clash)
        reliable = self.p["qos_reliability"] == "reliable"
        qos = stream_qos(self.p["qos_depth"], reliable=reliable)
        # Its writers keep WRITER_DEPTH samples or more to re-send what a stalled reader missed.
        pub_qos = stream_qos(max(self.p["qos_depth"], WRITER_DEPTH), reliable=reliable)
        if self.p["message_type"] in FLEETS:
            family = FLEETS[self.p["message_type"]]
            self.dim = 2 if family == "quad" else self.p["action_dim"]
            self._check_safe_command()
            self.channel = FleetChannel(self, qos, pub_qos, self.dim, family)
            described = f"type={self.p['message_type']} dim={self.dim}"
            seeded = "noise seed per slot from the message"
        else:
            adapter = ADAPTERS[self.p["message_type"]]
            if adapter.fixed_dim is not None and self.p["action_dim"] not in (adapter.fixed_dim, 2):
                # 2 is the default; anything else was asked for explicitly
                raise ValueError(
                    f"parameter action_dim={self.p['action_dim']} refused: message_type "
                    f"{adapter.name} has {adapter.fixed_dim} components"
                )
            self.dim = adapter.fixed_dim or self.p["action_dim"]
            self._check_safe_command()
            self.channel = VehicleChannel(self, adapter, self.dim, qos, pub_qos)
            described = f"type={adapter.name} dim={self.dim}"
            seeded = f"seed={self.p['seed']}"
        if self.p["message_type"] in FLEETS and self.p["timeout_action"] != "safe":
            raise ValueError(
                f"parameter timeout_action={self.p['timeout_action']} refused: {self.p['message_type']} "
                "sends safe_command only (hold and ramp are per vehicle)"
            )
        self.watchdog_timer = self.create_timer(self.p["safe_command_period"], self._watchdog)
        self._reported_rejections = 0
        self.pub_diag = None
        if self.p["diagnostics_period"] > 0:
            self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
            self.diag_timer = self.create_timer(self.p["diagnostics_period"], self._diagnostics)
        self.get_logger().info(
            f"{described} mode={self.p['mode']} beta={self.p['beta']} "
            f"noise={self.p['noise_kind']}({self.p['noise_std']}, rho={self.p['noise_correlation']}) {seeded}"
        )

    # --- parameters ------------------------------------------------------------------
    def _check_safe_command(self) -> None:
        """Default ``safe_command`` to zeros of the command length; refuse another length."""
        if self.p["safe_command"] is None:
            self.p["safe_command"] = [0.0] * self.dim
        if len(self.p["safe_command"]) != self.dim:
            raise ValueError(
                f"parameter safe_command={list(self.p['safe_command'])} refused: expected {self.dim} values"
            )
        if not getattr(self, "_dims_checked", False):
            self.add_on_set_parameters_callback(self._check_dims)
            self._dims_checked = True

    def on_stop(self, executor) -> None:
        """Let reliable subscribers (the plant, a recorder) acknowledge the last commands, for at
        most CHAIN_ACK_TIMEOUT seconds (a reader that died never does)."""
        if self.channel is not None:
            pubs = [getattr(self.channel, n, None) for n in ("pub", "pub_status")]
            self.wait_for_acks([p for p in pubs if p is not None], CHAIN_ACK_TIMEOUT)

    def teardown_channel(self) -> None:
        """Undo :meth:`configure_channel` (a lifecycle ``cleanup``): topics and timers gone."""
        ch, self.channel = self.channel, None
        for ent in (getattr(ch, "sub", None), getattr(ch, "sub_info", None)):
            if ent is not None:
                self.destroy_subscription(ent)
        for ent in (
            getattr(ch, "pub", None),
            getattr(ch, "pub_status", None),
            getattr(self, "pub_diag", None),
        ):
            if ent is not None:
                self.destroy_publisher(ent)
        for name in ("watchdog_timer", "diag_timer"):
            if getattr(self, name, None) is not None:
                self.destroy_timer(getattr(self, name))
                setattr(self, name, None)
        self.pub_diag = None
        self.watchdog = Watchdog(self.get_logger())

    def _check_dims(self, params) -> SetParametersResult:
        names = {prm.name: prm.value for prm in params}
        chain = names.get("filter_chain", self.p["filter_chain"])
        clash = beta_chain_clash(names.get("beta", self.p["beta"]), chain)
        if clash is not None and ("beta" in names or "filter_chain" in names):
            return SetParametersResult(successful=False, reason=clash)
        for prm in params:
            if prm.value is None:
                continue  # a deletion: refused by name by the parameters' own check
            if prm.name == "safe_command" and len(prm.value) != self.dim:
                return SetParametersResult(
                    successful=False,
                    reason=(f"parameter safe_command={list(prm.value)} refused: expected {self.dim} values"),
                )
            if prm.name == "filter_chain" and getattr(self, "dim", None) is not None:
                try:
                    parse_chain(prm.value, self.dim, self.p["step_period"])
                except StageError as exc:
                    return SetParametersResult(
                        successful=False, reason=f"parameter filter_chain refused: {exc}"
                    )
        return SetParametersResult(successful=True)

    def config(self) -> SuppressorConfig:
        """The core's configuration from the current parameters."""
        return config_from_params(self.p, self.dim)

    def safe_command(self) -> np.ndarray:
        return np.asarray(self.p["safe_command"], dtype=float)

    def _on_change(self, values: dict) -> None:
        self.p.update(values)
        if self.channel is None:  # a lifecycle node not configured yet: configure reads self.p
            return
        cfg = self.config()
        self.channel.core.reconfigure(
            beta=cfg.beta, mode=cfg.mode, noise=cfg.noise, seed=cfg.seed, enabled=cfg.enabled, chain=cfg.chain
        )
        adapter = getattr(self.channel, "adapter", None)
        if "filter_chain" in values and adapter is not None and not adapter.counted:
            self.channel.core.apply_chain_now()  # no episodes to wait for: at once

    # --- watchdog --------------------------------------------------------------------
    def _watchdog(self) -> None:
        """Every ``safe_command_period``: the safe command goes out while raw ones are missing."""
        if self.channel is None or not self.channel.can_publish_safe():
            return
        if self.watchdog.safe_command_due(self.p["watchdog_timeout"], self.p["safe_command"]):
            cmd = self._timeout_command()
            if cmd is not None:
                self.channel.publish_safe(cmd)

    def _timeout_command(self) -> np.ndarray | None:
        """What goes out this period while raw commands are missing (``timeout_action``)."""
        assert self.channel is not None
        safe, last = self.safe_command(), self.channel.last_valid
        action = self.p["timeout_action"]
        if action == "safe" or last is None or np.ndim(last) != 1:
            return safe
        if action == "hold":
            return np.array(last, dtype=float)
        if np.array_equal(last, safe):
            return None  # ramped down: nothing more until raw commands return
        return ramp_toward(last, safe, self.channel.core.smoother, self.p["safe_command_period"])

    def _diagnostics(self) -> None:
        """One DiagnosticArray on /diagnostics: what the node runs with and how it is doing."""
        ch = self.channel
        if ch is None or self.pub_diag is None:
            return
        new = ch.rejected - self._reported_rejections
        self._reported_rejections = ch.rejected
        chain = ch.core.smoother
        level, message, values = diagnostics.report(
            self.p,
            chain.describe(),
            chain.hits(),
            (ch.rejected, new, ch.duplicates),
            diagnostics.watchdog_state(
                self.p["watchdog_timeout"], self.watchdog.active, self.watchdog.t_due is not None
            ),
        )
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        st = DiagnosticStatus(level=bytes([level]), name=f"{self.get_fully_qualified_name()}: suppressor")
        st.message = message
        st.values = [KeyValue(key=k, value=v) for k, v in values]
        arr.status = [st]
        self.pub_diag.publish(arr)


def main(args: list[str] | None = None) -> int:
    return run_node(SuppressorNode, args, prog="suppressor")


if __name__ == "__main__":
    raise SystemExit(main())
