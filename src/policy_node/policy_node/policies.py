"""Which raw controller to run: the LQR baseline or a TorchScript policy (the shipped PPO
actor by default). One factory for the node, the reference runner and the analyzer."""

from __future__ import annotations

from pathlib import Path

from quad_sim.controllers import DEFAULT_LQR_Q, DEFAULT_LQR_R, LinearFeedbackPolicy, Policy, lqr_policy
from quad_sim.scenarios import Scenario

POLICY_KINDS = ("lqr", "torchscript")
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
) -> Policy:
    """``lqr``: the scenario's LQR baseline; ``torchscript``: the file given, or the shipped policy."""
    if kind == "lqr":
        return lqr_policy(scenario, lqr_q, lqr_r)
    if kind == "torchscript":
        from policy_node.torch_policy import TorchPolicy

        return TorchPolicy(policy_file or shipped_policy_path())
    raise ValueError(f"policy kind {kind!r} unknown; expected one of {', '.join(POLICY_KINDS)}")


def policy_label(policy: Policy) -> str:
    """Short name for reports."""
    if isinstance(policy, LinearFeedbackPolicy):
        return "lqr"
    return f"torchscript:{Path(getattr(policy, 'path', '?')).name}"
