"""Policy node: answers every non-terminal state with the raw command u_pi for the same step.

Deterministic inference; the command carries the (episode, step) and header of the state it
answers, so the suppressor and simulator can match it without guessing. The one-vehicle path
takes and sends serialized CDR (:mod:`planar_quad_common.cdr`): the same messages on the wire, without
building message objects on the lockstep's critical path.
"""

from __future__ import annotations

import struct

import numpy as np

from planar_quad_common import cdr, fleet_cdr, protocol
from planar_quad_common.node import CHAIN_ACK_TIMEOUT, ManagedNode, run_node
from planar_quad_common.params import ParamSpec, declare_params, one_of
from planar_quad_common.qos import STREAM_QOS, STREAM_WRITER_QOS
from planar_quad_msgs.msg import FleetCommand, FleetState, PlanarQuadState, RotorCommand
from policy_node.errors import error_reason
from policy_node.policies import POLICY_KINDS, load_policy, policy_label
from quad_sim.controllers import DEFAULT_LQR_Q, DEFAULT_LQR_R, policy_batch
from quad_sim.scenarios import get_scenario, scenario_name


def _weights(n: int):
    def check(v: object) -> str | None:
        vals = list(v) if not isinstance(v, str) else []
        ok = len(vals) == n and all(isinstance(x, float) and np.isfinite(x) and x >= 0 for x in vals)
        return None if ok else f"expected {n} finite non-negative floats"

    return check


PARAMS = [
    ParamSpec(
        "policy",
        "lqr",
        "Raw controller: lqr (discrete LQR on the scenario's design model) or torchscript "
        "(a TorchScript actor: policy_file, default the shipped PPO hover policy).",
        one_of(*POLICY_KINDS),
        True,
    ),
    ParamSpec(
        "policy_file",
        "",
        "TorchScript actor file (state (N,6) -> command (N,2)); empty = the shipped policy.",
        None,
        True,
    ),
    ParamSpec(
        "scenario",
        "nominal_hover",
        "Scenario whose design model the LQR controller is built for.",
        scenario_name,
        True,
    ),
    ParamSpec(
        "lqr_q", list(DEFAULT_LQR_Q), "LQR state weights [x, z, theta, vx, vz, omega].", _weights(6), True
    ),
    ParamSpec("lqr_r", list(DEFAULT_LQR_R), "LQR input weights [u_left, u_right] (> 0).", _weights(2), True),
    ParamSpec(
        "fleet",
        False,
        "Fleet mode: answer FleetState on quad/fleet/state with one batched evaluation, "
        "publishing FleetCommand on quad/fleet/cmd_raw (instead of quad/state -> quad/cmd_raw).",
        None,
        True,
    ),
]


class PolicyNode(ManagedNode):
    """Subscribes ``quad/state``, publishes ``quad/cmd_raw``."""

    def __init__(self) -> None:
        super().__init__("policy")
        self.p = declare_params(self, PARAMS)
        scenario = get_scenario(self.p["scenario"])
        self.policy = load_policy(
            self.p["policy"], scenario, self.p["policy_file"] or None, self.p["lqr_q"], self.p["lqr_r"]
        )
        if self.p["fleet"]:
            self.pub = self.create_publisher(FleetCommand, protocol.FLEET_RAW_COMMAND, STREAM_WRITER_QOS)
            self.sub = self.create_subscription(
                FleetState, protocol.FLEET_STATE, self._on_fleet_state, STREAM_QOS, raw=True
            )
        else:
            self.pub = self.create_publisher(RotorCommand, protocol.RAW_COMMAND, STREAM_WRITER_QOS)
            self.sub = self.create_subscription(
                PlanarQuadState, protocol.STATE, self._on_state, STREAM_QOS, raw=True
            )
        self.policy_errors = 0
        self.get_logger().info(
            f"policy={policy_label(self.policy)} scenario={scenario.key} fleet={self.p['fleet']}"
        )

    def on_stop(self, executor) -> None:
        """Let reliable subscribers (the suppressor, a recorder) acknowledge the last commands."""
        self.wait_for_acks([self.pub], CHAIN_ACK_TIMEOUT)

    def _on_fleet_state(self, raw: bytes) -> None:
        """One batched evaluation per FleetState, answered as bytes (:mod:`planar_quad_common.fleet_cdr`)."""
        try:
            if fleet_cdr.fleet_state_terminal(raw):
                return
            batch, step, rollouts, xs = cdr.split_fleet_state(raw)
        except (ValueError, IndexError, struct.error) as exc:
            self.get_logger().error(f"fleet state not answered: {exc}")
            return
        # (a copy: the states are a read-only view of the message's bytes)
        u = self._evaluate(
            lambda x: policy_batch(self.policy, x), np.array(xs), f"fleet batch {batch} step {step}"
        )
        if u is not None:
            self.pub.publish(fleet_cdr.encode_fleet_command(cdr.header_bytes(raw), batch, step, rollouts, u))

    def _on_state(self, raw: bytes) -> None:
        try:
            episode, step, terminal, state = cdr.decode_state_tuple(raw)
        except ValueError as exc:
            self.refuse_message("state", exc)
            return
        if terminal:
            return
        u = self._evaluate(self.policy, np.array(state), f"episode {episode} step {step}")
        if u is not None:
            self.pub.publish(cdr.encode_command(cdr.header_bytes(raw), episode, step, u))

    def _evaluate(self, fn, x: np.ndarray, what: str) -> np.ndarray | None:
        """The policy's answer, or None when it raised: the error is counted and logged (the
        first of a burst), nothing is sent, and the suppressor's watchdog or the plant's own
        timeout takes over; the next state is evaluated afresh."""
        try:
            u = fn(x)
        except Exception as exc:  # a TorchScript module raises RuntimeError, ValueError, ...
            self.policy_errors += 1
            if self.policy_errors == 1 or self.policy_errors % 1000 == 0:
                reason = error_reason(exc)
                self.get_logger().error(
                    f"the policy raised for {what} ({self.policy_errors} so far), no command sent: {reason}"
                )
            return None
        return u


def main(args: list[str] | None = None) -> int:
    return run_node(PolicyNode, args, prog="policy_node")


if __name__ == "__main__":
    raise SystemExit(main())
