"""Which raw controller to run: the LQR baseline or a policy file (TorchScript, the shipped PPO
actor by default; ONNX; a stable-baselines3 save) behind an observation/action spec. One
factory for the node, the reference runner and the analyzer (:func:`policy_from_params` maps the
node's parameters to it)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from policy_node.policy_files import POLICY_FORMATS, STATE_FIELDS, PolicyIO, check_format
from quad_sim.controllers import DEFAULT_LQR_Q, DEFAULT_LQR_R, LinearFeedbackPolicy, Policy, lqr_policy
from quad_sim.scenarios import Scenario

POLICY_KINDS = ("lqr", *POLICY_FORMATS)
#: The node parameters of the observation/action spec (:class:`policy_node.policy_files.PolicyIO`).
IO_PARAMS = ("obs_fields", "obs_offset", "obs_scale", "act_scale", "act_offset", "act_low", "act_high")
#: The shipped trained policy, relative to this package's share directory (or source tree).
SHIPPED_POLICY = Path("policies") / "nominal_hover_ppo" / "policy.pt"
#: The policy trained on each plant (same PPO recipe, ``train --scenario``): the matched
#: controller of each scenario. Payload mismatch keeps the nominal policy, its mismatch by design.
MATCHED_POLICIES = {
    "nominal_hover": "nominal_hover_ppo",
    "heavy_payload": "heavy_payload_ppo",
    "agile_pitch": "agile_pitch_ppo",
    "payload_mismatch": "nominal_hover_ppo",
}
#: Which policy each scenario runs under a policy set: ``nominal`` (one policy for every
#: plant) or ``matched`` (:data:`MATCHED_POLICIES`).
POLICY_SETS = ("nominal", "matched")


def shipped_policy_path(name: str = "nominal_hover_ppo") -> Path:
    """Path of a shipped PPO actor: installed share directory first, then the source tree."""
    rel = Path("policies") / name / "policy.pt"
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        share = Path(get_package_share_directory("policy_node"))
        if (share / rel).is_file():
            return share / rel
    except (ImportError, KeyError, ValueError, LookupError, PackageNotFoundError):
        pass
    return Path(__file__).resolve().parents[1] / rel


def policy_file_for(policy_set: str, scenario_key: str) -> Path:
    """The shipped policy file a scenario runs under ``policy_set``."""
    if policy_set not in POLICY_SETS:
        raise ValueError(f"policy set {policy_set!r} unknown; expected one of {', '.join(POLICY_SETS)}")
    return shipped_policy_path(
        MATCHED_POLICIES[scenario_key] if policy_set == "matched" else "nominal_hover_ppo"
    )


def load_policy(
    kind: str,
    scenario: Scenario,
    policy_file: str | Path | None = None,
    lqr_q: list[float] | tuple[float, ...] = DEFAULT_LQR_Q,
    lqr_r: list[float] | tuple[float, ...] = DEFAULT_LQR_R,
    io: PolicyIO | None = None,
    trusted: bool = False,
) -> Policy:
    """``lqr``: the scenario's LQR baseline; ``torchscript``: the file given, or the shipped
    policy; ``onnx``, ``sb3``: the file given; each file behind ``io`` (None: identity).
    ``trusted``: an SB3 save is loaded by SB3's own loader, which runs the file's code."""
    if kind == "lqr":
        return lqr_policy(scenario, lqr_q, lqr_r)
    if kind not in POLICY_FORMATS:
        raise ValueError(f"policy kind {kind!r} unknown; expected one of {', '.join(POLICY_KINDS)}")
    if not policy_file and kind != "torchscript":
        raise ValueError(f"policy {kind} needs a policy_file (the {kind} file to run)")
    path = Path(policy_file or shipped_policy_path())
    io = io or PolicyIO()
    if kind == "torchscript" and io.identity:  # autograd Jacobians, as every shipped result used
        from policy_node.torch_policy import TorchPolicy

        check_format(path, kind)
        return TorchPolicy(path)
    from policy_node.policy_files import FilePolicy

    return FilePolicy(path, kind, io, trusted)


def io_from_params(params: dict[str, Any]) -> PolicyIO:
    """The spec of the node parameters :data:`IO_PARAMS` (unset ones: identity)."""
    values = {k: tuple(params[k]) for k in IO_PARAMS if params.get(k) not in (None, [], ())}
    values.setdefault("obs_fields", STATE_FIELDS)
    return PolicyIO(**values)


def policy_from_params(params: dict[str, Any], scenario: Scenario) -> Policy:
    """The policy a policy node runs with these parameters (missing ones: the node's defaults):
    the one mapping, used by the node and by whoever rebuilds its output (reference runner)."""
    kind = params.get("policy", "lqr")
    given = sorted(k for k in ("policy_file", *IO_PARAMS) if params.get(k) not in (None, "", [], ()))
    if kind == "lqr" and [k for k in given if k != "obs_fields" or tuple(params[k]) != STATE_FIELDS]:
        raise ValueError(
            f"parameters policy=lqr and {', '.join(given)} refused together: the LQR baseline reads no "
            "file and observes the whole state; set policy to the file's format (torchscript, onnx, sb3)"
        )
    if params.get("obs_fields") is not None and not list(params["obs_fields"]):
        raise ValueError("parameter obs_fields=[] refused: expected at least one state field to observe")
    beta = float(params.get("obs_command_beta") or 0.0)
    if beta:
        return memory_policy(params, beta)
    policy = load_policy(
        kind,
        scenario,
        params.get("policy_file") or None,
        params.get("lqr_q", DEFAULT_LQR_Q),
        params.get("lqr_r", DEFAULT_LQR_R),
        io_from_params(params),
        bool(params.get("policy_file_trusted", False)),
    )
    fixed = getattr(getattr(policy, "net", None), "batch_size", None)
    if params.get("fleet") and fixed is not None:
        raise ValueError(
            f"policy_file {str(params.get('policy_file'))!r} has a fixed batch dimension of {fixed}; fleet "
            "mode answers a whole fleet in one batch: expected a free batch dimension (dynamic_axes)"
        )
    return policy


def memory_policy(params: dict[str, Any], beta: float) -> Policy:
    """A policy observing its smoothed past commands (:mod:`policy_node.memory`): a TorchScript
    file of 8 inputs and no observation/action spec."""
    from policy_node.memory import CommandMemoryPolicy

    kind = params.get("policy", "lqr")
    if kind != "torchscript" or not params.get("policy_file"):
        raise ValueError(
            f"obs_command_beta={beta} needs policy torchscript and its policy_file (a ppo_filtered actor), "
            f"got policy {kind!r}" + ("" if params.get("policy_file") else " without a policy_file")
        )
    spec = {k: params[k] for k in IO_PARAMS if params.get(k) not in (None, [], ()) and k != "obs_fields"}
    if spec or tuple(params.get("obs_fields") or STATE_FIELDS) != STATE_FIELDS:
        raise ValueError(f"obs_command_beta={beta} takes no observation/action spec; got {sorted(spec)}")
    return CommandMemoryPolicy(params["policy_file"], beta)


def policy_label(policy: Policy) -> str:
    """Short name for reports."""
    if isinstance(policy, LinearFeedbackPolicy):
        return "lqr"
    return f"{getattr(policy, 'format', 'torchscript')}:{Path(getattr(policy, 'path', '?')).name}"
