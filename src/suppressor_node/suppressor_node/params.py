"""The suppressor node's parameters, declared by the node (:mod:`suppressor_node.node`) and
checked by the same rule wherever the core takes them without ROS (the Gymnasium wrapper):
one table, no rclpy."""

from __future__ import annotations

from planar_quad_common.param_rules import (
    SCHED_SLICE,
    ParamSpec,
    Unset,
    float_list_check,
    int_in,
    number_in,
    one_of,
    zero_or_in,
)
from planar_quad_common.protocol import U32_MAX
from suppressor_node.adapters import ADAPTERS, STAMP_POLICIES
from suppressor_node.core import MODES, NOISE_KINDS

#: message_type of fleet mode: FleetCommand on quad/fleet/cmd_raw -> quad/fleet/cmd.
FLEET = "fleet_command"
#: message_type of a Gymnasium plant's fleet mode: FleetCommand of action_dim values per slot on
#: gym/fleet/cmd_raw -> gym/fleet/cmd.
GYM_FLEET = "gym_fleet_command"
FLEETS = {FLEET: "quad", GYM_FLEET: "gym"}
#: Largest noise_std: beyond it the noise is no perturbation, and its draws overflow the filter.
MAX_NOISE_STD = 1e6
#: Shortest safe_command_period (its timer also runs the watchdog check).
MIN_SAFE_PERIOD = 0.001
#: Bounds of the node's parameters (docs/suppressor.md): what a robot's stack can need, and no
#: value that stalls the node or takes its memory (an action_dim of 1e8 took 1.2 GB).
MAX_SECONDS, MAX_ACTION_DIM, MAX_QOS_DEPTH, MAX_STEP_SKIP = 3600.0, 1024, 100_000, 10_000
#: What the watchdog sends while raw commands are missing (``timeout_action``).
TIMEOUT_ACTIONS = ("safe", "hold", "ramp")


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
        "Noise seed (uint32, as the messages carry); eta of (seed, episode) is the same in paired "
        "conditions. Next episode.",
        int_in(0, U32_MAX),
    ),
    ParamSpec("enabled", True, "false: pass u_pi through untouched (no noise, no smoothing)."),
    ParamSpec(
        "watchdog_timeout",
        0.5,
        "Seconds without a raw command before safe_command is sent, in [0, 3600] (0 = off).",
        number_in(0.0, MAX_SECONDS),
    ),
    ParamSpec(
        "safe_command",
        Unset.DOUBLE_ARRAY,
        "Command sent while the watchdog is active "
        "(action_dim values; unset = zeros, e.g. hover thrust for rotor_command).",
        float_list_check,
    ),
    ParamSpec(
        "safe_command_period",
        0.02,
        "Seconds between safe commands while the watchdog is active, in [0.001, 60] (the timer also "
        "checks the watchdog; a shorter period only burns CPU).",
        number_in(MIN_SAFE_PERIOD, 60.0),
        True,
    ),
    ParamSpec(
        "message_type",
        "rotor_command",
        "rotor_command, action_command (a Gymnasium plant's, action_dim values: gym/cmd_raw -> gym/cmd), "
        "float64_multi_array, twist, twist_stamped, fleet_command (FleetCommand on quad/fleet/cmd_raw -> "
        "quad/fleet/cmd; each slot filtered with its own state and its own noise stream (seed, episode) "
        "taken from the message; no status topic) or gym_fleet_command (the same on gym/fleet/..., "
        "action_dim values per slot).",
        one_of(*ADAPTERS, FLEET, GYM_FLEET),
        True,
    ),
    ParamSpec(
        "action_dim",
        2,
        f"Command length in [1, {MAX_ACTION_DIM}] (fixed by rotor_command = 2 and twist = 6).",
        int_in(1, MAX_ACTION_DIM),
        True,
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
        f"KEEP_LAST depth of the command topics' subscription in [1, {MAX_QOS_DEPTH}] (the graph's "
        "STREAM_QOS depth); its publishers keep at least 1000 samples for reliable re-sends.",
        int_in(1, MAX_QOS_DEPTH),
        True,
    ),
    ParamSpec(
        "max_step_skip",
        1000,
        f"Most steps a counted command may jump past the next expected step, in [0, {MAX_STEP_SKIP}]; a "
        "larger jump is refused as a bad counter (the noise stream draws every skipped step: 10000 "
        "steps take about 40 ms).",
        int_in(0, MAX_STEP_SKIP),
    ),
    ParamSpec("publish_status", True, "Publish SuppressorStatus for every step."),
    ParamSpec(
        "filter_chain",
        "",
        "The filter chain as a YAML list of stages (smoother, lowpass, rate_limit, deadband, clamp; "
        "suppressor_node.filters), e.g. [{type: smoother, tau: 0.1}, {type: clamp, min: -1, max: 1}]. "
        "Empty: the paper's smoother at beta. Next episode (types without episode counters: at once).",
    ),
    ParamSpec(
        "timeout_action",
        "safe",
        "What the watchdog sends while raw commands are missing: safe (safe_command every "
        "safe_command_period), hold (the last applied command), ramp (from the last applied command "
        "toward safe_command within the chain's first rate_limit, then nothing until raw commands "
        "return; without a rate_limit, safe_command once). One-vehicle types; fleet_command: safe.",
        one_of(*TIMEOUT_ACTIONS),
    ),
    ParamSpec(
        "diagnostics_period",
        1.0,
        "Seconds between diagnostic_msgs/DiagnosticArray reports on /diagnostics: 0 (none) or in "
        "[0.1, 3600].",
        zero_or_in(0.1, MAX_SECONDS),
        True,
    ),
    ParamSpec(
        "stamp_policy",
        "input",
        "twist_stamped: the stamp an answer carries, the input's (input) or the time of smoothing (now); "
        "commands the node sends on its own (watchdog) always carry the time of sending.",
        one_of(*STAMP_POLICIES),
    ),
    ParamSpec(
        "step_period",
        0.02,
        "Seconds per step, the period tau, cutoff_hz and per-second rate limits refer to (the plant's dt), "
        "in [1e-06, 60].",
        number_in(1e-6, 60.0),
        True,
    ),
    SCHED_SLICE,
]
