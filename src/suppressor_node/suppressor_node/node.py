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

from typing import Any

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter

from planar_quad_common.node import run_node
from planar_quad_common.params import ParamSpec, declare_params, int_at_least, number_in, one_of
from planar_quad_common.qos import WRITER_DEPTH, stream_qos
from suppressor_node.adapters import ADAPTERS
from suppressor_node.channels import Channel, FleetChannel, SuppressorHost, VehicleChannel
from suppressor_node.core import MODES, NOISE_KINDS, SuppressorConfig, config_from_params
from suppressor_node.watchdog import Watchdog

#: message_type of fleet mode: FleetCommand on quad/fleet/cmd_raw -> quad/fleet/cmd.
FLEET = "fleet_command"
#: Largest noise_std: beyond it the noise is no perturbation, and its draws overflow the filter.
MAX_NOISE_STD = 1e6
#: Shortest safe_command_period (its timer also runs the watchdog check).
MIN_SAFE_PERIOD = 0.001


def _floats(v: Any) -> str | None:
    if isinstance(v, str):
        return "expected a list of finite floats"
    ok = all(isinstance(x, float) and np.isfinite(x) for x in v)
    return None if ok else "expected a list of finite floats"


PARAMS = [
    ParamSpec(
        "beta",
        1.0,
        "Smoothing factor in (0, 1]; 1 = unsuppressed. Applies from the next step.",
        number_in(0.0, 1.0, lo_open=True),
    ),
    ParamSpec(
        "mode",
        "command",
        "command: smooth u_pi + eta; injection: smooth only eta. Next episode.",
        one_of(*MODES),
    ),
    ParamSpec(
        "noise_kind",
        "none",
        "Source noise: none, white (Gaussian) or ou (AR(1)). Next episode.",
        one_of(*NOISE_KINDS),
    ),
    ParamSpec(
        "noise_std",
        0.0,
        "Noise standard deviation in command units, in [0, 1e6] (larger is no longer a perturbation, "
        "and its draws overflow the filter). Next episode.",
        number_in(0.0, MAX_NOISE_STD),
    ),
    ParamSpec(
        "noise_correlation",
        0.0,
        "ou: per-step correlation rho in [0, 1). Next episode.",
        number_in(0.0, 1.0, hi_open=True),
    ),
    ParamSpec(
        "seed",
        0,
        "Noise seed; eta of (seed, episode) is the same in paired conditions. Next episode.",
        int_at_least(0),
    ),
    ParamSpec("enabled", True, "false: pass u_pi through untouched (no noise, no smoothing)."),
    ParamSpec(
        "watchdog_timeout",
        0.5,
        "Seconds without a raw command before safe_command is sent (0 = off).",
        number_in(0.0, None),
    ),
    ParamSpec(
        "safe_command",
        Parameter.Type.DOUBLE_ARRAY,
        "Command sent while the watchdog is active "
        "(action_dim values; unset = zeros, e.g. hover thrust for rotor_command).",
        _floats,
    ),
    ParamSpec(
        "safe_command_period",
        0.02,
        "Seconds between safe commands while the watchdog is active, at least 0.001 (the timer also "
        "checks the watchdog; a shorter period only burns CPU).",
        number_in(MIN_SAFE_PERIOD, None),
        True,
    ),
    ParamSpec(
        "message_type",
        "rotor_command",
        "rotor_command, float64_multi_array, twist, or fleet_command "
        "(FleetCommand on quad/fleet/cmd_raw -> quad/fleet/cmd; each slot filtered with its own state and "
        "its own noise stream (seed, episode) taken from the message; no status topic).",
        one_of(*ADAPTERS, FLEET),
        True,
    ),
    ParamSpec(
        "action_dim", 2, "Command length (fixed by rotor_command = 2 and twist = 6).", int_at_least(1), True
    ),
    ParamSpec(
        "qos_reliability",
        "reliable",
        "QoS reliability of the command topics (match your stack).",
        one_of("reliable", "best_effort"),
        True,
    ),
    ParamSpec(
        "qos_depth",
        100,
        "KEEP_LAST depth of the command topics' subscription (the graph's STREAM_QOS depth); its "
        "publishers keep at least 1000 samples for reliable re-sends.",
        int_at_least(1),
        True,
    ),
    ParamSpec(
        "max_step_skip",
        1000,
        "Most steps a counted command may jump past the next expected step; a larger jump is refused "
        "as a bad counter (the noise stream would have to draw every skipped step).",
        int_at_least(0),
    ),
    ParamSpec("publish_status", True, "Publish SuppressorStatus for every step."),
]


class SuppressorNode(SuppressorHost):
    """Input-side suppressor between any policy and any plant (see the module docstring)."""

    #: In front of a robot, flooded by a foreign stack: memory bounded by the QoS depth.
    executor_kind = "single"

    def __init__(self) -> None:
        super().__init__("suppressor")
        self.p = declare_params(self, PARAMS, self._on_change)
        self.watchdog = Watchdog(self.get_logger())
        reliable = self.p["qos_reliability"] == "reliable"
        qos = stream_qos(self.p["qos_depth"], reliable=reliable)
        # Its writers keep WRITER_DEPTH samples or more to re-send what a stalled reader missed.
        pub_qos = stream_qos(max(self.p["qos_depth"], WRITER_DEPTH), reliable=reliable)
        if self.p["message_type"] == FLEET:
            self.dim = 2
            self._check_safe_command()
            self.channel: Channel = FleetChannel(self, qos, pub_qos)
            described = f"type={FLEET}"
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
        self.watchdog_timer = self.create_timer(self.p["safe_command_period"], self._watchdog)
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
        self.add_on_set_parameters_callback(self._check_dims)

    def _check_dims(self, params) -> SetParametersResult:
        for prm in params:
            if prm.name == "safe_command" and len(prm.value) != self.dim:
                return SetParametersResult(
                    successful=False,
                    reason=(f"parameter safe_command={list(prm.value)} refused: expected {self.dim} values"),
                )
        return SetParametersResult(successful=True)

    def config(self) -> SuppressorConfig:
        """The core's configuration from the current parameters."""
        return config_from_params(self.p, self.dim)

    def safe_command(self) -> np.ndarray:
        return np.asarray(self.p["safe_command"], dtype=float)

    def _on_change(self, values: dict) -> None:
        self.p.update(values)
        cfg = self.config()
        self.channel.core.reconfigure(
            beta=cfg.beta, mode=cfg.mode, noise=cfg.noise, seed=cfg.seed, enabled=cfg.enabled
        )

    # --- watchdog --------------------------------------------------------------------
    def _watchdog(self) -> None:
        """Every ``safe_command_period``: the safe command goes out while raw ones are missing."""
        if not self.channel.can_publish_safe():
            return
        if self.watchdog.safe_command_due(self.p["watchdog_timeout"], self.p["safe_command"]):
            self.channel.publish_safe(self.safe_command())


def main(args: list[str] | None = None) -> int:
    return run_node(SuppressorNode, args, prog="suppressor")


if __name__ == "__main__":
    raise SystemExit(main())
