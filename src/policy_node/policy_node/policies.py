"""Which raw controller to run: the LQR baseline or a TorchScript policy (the shipped PPO
actor by default). One factory for the node, the reference runner and the analyzer."""

from __future__ import annotations

from pathlib import Path

from quad_sim.controllers import DEFAULT_LQR_Q, DEFAULT_LQR_R, LinearFeedbackPolicy, Policy, lqr_policy
from quad_sim.scenarios import Scenario

POLICY_KINDS = ("lqr", "torchscript")
#: The shipped trained policy, relative to this package's share directory (or source tree).
SHIPPED_POLICY = Path("policies") / "nominal_hover_ppo" / "policy.pt"


def shipped_policy_path() -> Path:
    """Path of the shipped PPO actor: installed share directory first, then the source tree."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        share = Path(get_package_share_directory("policy_node"))
        if (share / SHIPPED_POLICY).is_file():
            return share / SHIPPED_POLICY
    except (ImportError, KeyError, ValueError, LookupError, PackageNotFoundError):
        pass
    return Path(__file__).resolve().parents[1] / SHIPPED_POLICY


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
