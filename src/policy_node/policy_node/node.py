"""Policy node: answers every non-terminal state with the raw command u_pi for the same step.

Deterministic inference; the command carries the (episode, step) and header of the state it
answers, so the suppressor and simulator can match it without guessing. The one-vehicle path
takes and sends serialized CDR (:mod:`planar_quad_common.cdr`): the same messages on the wire, without
building message objects on the lockstep's critical path.
"""

from __future__ import annotations

import struct

import numpy as np
from rclpy.parameter import Parameter

from planar_quad_common import cdr, fleet_cdr, gym_cdr, protocol
from planar_quad_common.node import CHAIN_ACK_TIMEOUT, ManagedNode, run_node
from planar_quad_common.params import (
    SCHED_SLICE,
    ParamSpec,
    declare_params,
    float_list_check,
    number_in,
    one_of,
    zero_or_in,
)
from planar_quad_common.qos import STREAM_QOS, STREAM_WRITER_QOS
from planar_quad_msgs.msg import (
    ActionCommand,
    FleetCommand,
    FleetObservation,
    FleetState,
    Observation,
    PlanarQuadState,
    RotorCommand,
)
from policy_node.errors import error_reason
from policy_node.policies import POLICY_KINDS, policy_from_params, policy_label
from policy_node.policy_files import STATE_FIELDS
from quad_sim.controllers import DEFAULT_LQR_Q, DEFAULT_LQR_R, policy_batch, policy_command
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
        "Raw controller: lqr (discrete LQR on the scenario's design model), torchscript (a TorchScript "
        "actor: policy_file, default the shipped PPO hover policy), onnx (an ONNX model, run by "
        "onnxruntime without torch) or sb3 (a stable-baselines3 .zip, its deterministic action).",
        one_of(*POLICY_KINDS),
        True,
    ),
    ParamSpec(
        "policy_file",
        "",
        "Policy file of the format `policy` names (observations (N,k) -> commands (N,2)); empty = the "
        "shipped policy (torchscript only).",
        None,
        True,
    ),
    ParamSpec(
        "policy_file_trusted",
        False,
        "sb3 only. false (default): the .zip is read without running code from it (its JSON, an "
        "allowlist of the classes a policy is rebuilt from, weights-only tensors); true: SB3's own "
        "loader, which unpickles the file and so runs any code in it: only for a file you trust (e.g. "
        "one naming your own policy class).",
        None,
        True,
    ),
    ParamSpec(
        "obs_command_beta",
        0.0,
        "0: the policy observes the state only. In (0, 1]: it also observes its own previous commands, "
        "clipped to [-1, 1] and smoothed at this beta (the suppressor's smoother, restarted at every "
        "episode start), after the 6 state values: a ppo_filtered policy (torchscript, 8 inputs), run with "
        "the beta it was trained with (its config.json policy_params).",
        zero_or_in(1e-6, 1.0),
        True,
    ),
    ParamSpec(
        "obs_fields",
        list(STATE_FIELDS),
        "State fields the policy observes, in its input order (distinct names among x, z, theta, vx, vz, "
        "omega).",
        lambda v: (
            None
            if list(v) and len(set(v)) == len(v) and all(f in STATE_FIELDS for f in v)
            else f"expected distinct names among {', '.join(STATE_FIELDS)}"
        ),
        True,
    ),
    *(
        ParamSpec(name, Parameter.Type.DOUBLE_ARRAY, text, float_list_check, True)
        for name, text in (
            ("obs_offset", "Subtracted from the observed fields (one per obs_fields entry; unset: 0)."),
            (
                "obs_scale",
                "Multiplies the observed fields after the offset (one per obs_fields entry; unset: 1).",
            ),
            ("act_scale", "Multiplies the network's 2 outputs (unset: 1)."),
            ("act_offset", "Added to the scaled outputs (2 values; unset: 0)."),
            ("act_low", "Lower clip of the command (2 values, with act_high; unset: no clip)."),
            ("act_high", "Upper clip of the command (2 values, with act_low; unset: no clip)."),
        )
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
        "publishing FleetCommand on quad/fleet/cmd_raw (instead of quad/state -> quad/cmd_raw); "
        "with env_id FleetObservation on gym/fleet/obs -> gym/fleet/cmd_raw.",
        None,
        True,
    ),
    ParamSpec(
        "env_id",
        "",
        "A Gymnasium plant (gym_sim): its env id; the node then answers Observation on gym/obs with "
        "ActionCommand on gym/cmd_raw, running policy_file (torchscript, onnx or sb3) of the env's "
        "observation and action sizes. Empty: the quadrotor.",
        None,
        True,
    ),
    ParamSpec(
        "env_kwargs", "", "With env_id: gymnasium.make keyword arguments as JSON ('' for none).", None, True
    ),
    ParamSpec(
        "observe_command",
        False,
        "With env_id: the policy observes the command the plant applied at the previous step after "
        "the env's observation (a filter-aware policy; the plant runs with observe_command:=true too).",
        None,
        True,
    ),
    ParamSpec(
        "obs_norm_file",
        "",
        "With env_id: an SB3 VecNormalize.save file (vec_normalize.pkl) whose observation statistics "
        "normalise the observation before the network (read without running its code).",
        None,
        True,
    ),
    *(
        ParamSpec(name, Parameter.Type.DOUBLE_ARRAY, text, float_list_check, True)
        for name, text in (
            ("obs_mean", "With env_id: VecNormalize's observation mean (one per observation value)."),
            ("obs_var", "With env_id: VecNormalize's observation variance (with obs_mean)."),
        )
    ),
    ParamSpec(
        "obs_clip",
        10.0,
        "With obs_mean/obs_var: VecNormalize's clip_obs (> 0).",
        number_in(0.0, 1e9, lo_open=True),
        True,
    ),
    ParamSpec(
        "obs_epsilon",
        1e-8,
        "With obs_mean/obs_var: VecNormalize's epsilon (>= 0).",
        number_in(0.0, 1.0),
        True,
    ),
    SCHED_SLICE,
]


class PolicyNode(ManagedNode):
    """Subscribes ``quad/state``, publishes ``quad/cmd_raw``."""

    def __init__(self) -> None:
        super().__init__("policy")
        self.p = declare_params(self, PARAMS)
        self.policy_errors = 0
        self.error_burst = 0
        if self.p["env_id"]:
            self._start_gym()
            return
        scenario = get_scenario(self.p["scenario"])
        # a file or a spec that does not fit is a ValueError (PolicyFileError): a start-up refusal
        self.policy = policy_from_params(self.p, scenario)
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
        self.get_logger().info(
            f"policy={policy_label(self.policy)} scenario={scenario.key} fleet={self.p['fleet']}"
        )

    def _start_gym(self) -> None:
        """A Gymnasium plant's observations in, its commands out (policy_node.gym_node)."""
        from policy_node.gym_node import gym_policy_from_params

        self.policy = gym_policy_from_params(self.p)
        if self.p["fleet"]:
            self.pub = self.create_publisher(FleetCommand, protocol.GYM_FLEET_RAW_COMMAND, STREAM_WRITER_QOS)
            self.sub = self.create_subscription(
                FleetObservation, protocol.GYM_FLEET_OBS, self._on_fleet_obs, STREAM_QOS, raw=True
            )
        else:
            self.pub = self.create_publisher(ActionCommand, protocol.GYM_RAW_COMMAND, STREAM_WRITER_QOS)
            self.sub = self.create_subscription(
                Observation, protocol.GYM_OBS, self._on_obs, STREAM_QOS, raw=True
            )
        d = self.policy.describe()
        self.get_logger().info(
            f"policy={d['format']} {d['file']} env={self.p['env_id']} obs {self.policy.obs_dim} act "
            f"{self.policy.act_dim} normalised={d['obs_normalization'] is not None} fleet={self.p['fleet']}"
        )

    def _on_obs(self, raw: bytes) -> None:
        try:
            r = gym_cdr.decode_observation(raw)
        except ValueError as exc:
            self.refuse_message("observation", exc)
            return
        if r.terminal:
            return
        u = self._evaluate(self.policy, r.observation, f"episode {r.episode} step {r.step}")
        if u is not None:
            self.pub.publish(gym_cdr.encode_action(cdr.header_bytes(raw), r.episode, r.step, u))

    def _on_fleet_obs(self, raw: bytes) -> None:
        """One batched evaluation of the active slots (the ended ones answer 0: the plant ignores them)."""
        try:
            r = gym_cdr.split_fleet_observation(raw)
        except ValueError as exc:
            self.refuse_message("fleet observation", exc)
            return
        if r.terminal:
            return
        active = r.active
        u = np.zeros((len(active), self.policy.act_dim))
        if active.any():
            got = self._evaluate(
                self.policy.batch, r.observation[active], f"fleet batch {r.batch} step {r.step}"
            )
            if got is None:
                return
            u[active] = got
        self.pub.publish(
            fleet_cdr.encode_fleet_command(cdr.header_bytes(raw), r.batch, r.step, r.rollouts, u)
        )

    def on_stop(self, executor) -> None:
        """Let reliable subscribers (the suppressor, a recorder) acknowledge the last commands."""
        self.wait_for_acks([self.pub], CHAIN_ACK_TIMEOUT)

    def _on_fleet_state(self, raw: bytes) -> None:
        """One batched evaluation per FleetState, answered as bytes (:mod:`planar_quad_common.fleet_cdr`)."""
        try:
            if fleet_cdr.fleet_state_terminal(raw):
                return
            batch, step, rollouts, xs = fleet_cdr.split_fleet_state(raw)
        except (ValueError, IndexError, struct.error) as exc:
            self.get_logger().error(f"fleet state not answered: {exc}")
            return
        # (a copy: the states are a read-only view of the message's bytes)
        u = self._evaluate(
            lambda x: policy_batch(self.policy, x, step, batch),
            np.array(xs),
            f"fleet batch {batch} step {step}",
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
        u = self._evaluate(
            lambda x: policy_command(self.policy, x, step, episode),
            np.array(state),
            f"episode {episode} step {step}",
        )
        if u is not None:
            self.pub.publish(cdr.encode_command(cdr.header_bytes(raw), episode, step, u))

    def _evaluate(self, fn, x: np.ndarray, what: str) -> np.ndarray | None:
        """The policy's answer, or None when it raised or answered a non-finite command: counted
        and logged (the first of each burst, then every 1000th), nothing is sent, and the
        suppressor's watchdog or the plant's own timeout takes over; the next state is evaluated
        afresh. A memory policy's bridged gap is logged as it happens."""
        gaps = getattr(self.policy, "gaps", 0)
        try:
            u = np.asarray(fn(x), dtype=float)
            if not np.all(np.isfinite(u)):
                raise ValueError(f"non-finite command {u.tolist()} (state {np.asarray(x).tolist()})")
        except Exception as exc:  # a TorchScript module raises RuntimeError, ValueError, ...
            self.policy_errors += 1
            self.error_burst += 1
            if self.error_burst == 1 or self.policy_errors % 1000 == 0:
                reason = error_reason(exc)
                self.get_logger().error(
                    f"the policy failed for {what} ({self.policy_errors} so far), no command sent: {reason}"
                )
            return None
        if self.error_burst:
            self.get_logger().info(f"answering again at {what} after {self.error_burst} unanswered")
            self.error_burst = 0
        if getattr(self.policy, "gaps", 0) != gaps:
            first, missed = self.policy.last_gap
            self.get_logger().warning(
                f"{what}: {missed} state(s) from step {first} never arrived; the command memory was "
                "advanced over them with the last command held, and the policy answers on"
            )
        return u


def main(args: list[str] | None = None) -> int:
    return run_node(PolicyNode, args, prog="policy_node")


if __name__ == "__main__":
    raise SystemExit(main())
