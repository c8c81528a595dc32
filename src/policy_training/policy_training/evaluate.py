"""Evaluate a raw controller in process (reference runner, noise 0) on every scenario and write
``eval.json`` and ``eval.png``: bounded state, final error, closed-loop spectral radius.

    ros2 run policy_training evaluate --policy torchscript [--policy-file F] --out DIR
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from policy_node.linearise import closed_loop, deployed_closed_loop, memory_fixed_point
from policy_node.policies import POLICY_KINDS, policy_from_params, policy_label
from quad_sim.model import ACTION_DIM
from quad_sim.reference import run_reference
from quad_sim.scenarios import DEFAULT_DT, SCENARIOS
from suppressor_node.conditions import DeploymentCondition


def evaluate(
    kind: str,
    policy_file: str | None,
    seed: int,
    episodes: int,
    horizon: int,
    params: dict | None = None,
    behind_beta: float | None = None,
) -> dict:
    """Per-scenario rollout figures of one controller (``params``: policy node parameters that
    override ``kind``/``policy_file``, e.g. a trained policy's ``obs_command_beta``;
    ``behind_beta``: run it behind the suppressor's smoother at that beta, command mode, as a
    ``ppo_filtered`` policy was trained)."""
    out: dict = {"policy": kind, "seed": seed, "episodes": episodes, "horizon": horizon, "scenarios": {}}
    path = None
    cond = (
        DeploymentCondition.unfiltered() if behind_beta is None else DeploymentCondition.smoother(behind_beta)
    )
    f = cond.state_space(ACTION_DIM, DEFAULT_DT)
    if behind_beta is not None:
        from suppressor_node.core import Suppressor

        out["behind_suppressor"] = {"mode": "command", "beta": behind_beta}
        path = Suppressor(cond.config(ACTION_DIM, DEFAULT_DT))
    params = {"policy": kind, "policy_file": policy_file or "", **(params or {})}
    if params != {"policy": kind, "policy_file": policy_file or ""}:
        out["policy_params"] = params
    for key, scenario in SCENARIOS.items():
        policy = policy_from_params(params, scenario)
        out["policy_label"] = policy_label(policy)
        runs = run_reference(scenario, seed, episodes, horizon, policy, path)
        states = np.stack([r.states for r in runs if r.status == "completed"] or [runs[0].states[:1]])
        norms = np.linalg.norm(states, axis=2)
        if getattr(policy, "jacobians", None) is not None or path is not None:  # the loop [x; y; z]
            a_cl, _ = deployed_closed_loop(scenario, policy, f)
            rho = float(max(abs(np.linalg.eigvals(a_cl))))
            u_op = (
                policy.net(scenario.x_op, memory_fixed_point(policy, np.asarray(scenario.x_op, float)))
                if hasattr(policy, "net")
                else np.asarray(policy(np.asarray(scenario.x_op, float)))
            )
        else:
            loop = closed_loop(scenario, policy)
            rho, u_op = loop.rho, loop.u_pi_op
        out["scenarios"][key] = {
            "completed": int(sum(r.status == "completed" for r in runs)),
            "initial_norm_mean": float(norms[:, 0].mean()),
            "final_norm_mean": float(norms[:, -1].mean()),
            "final_norm_max": float(norms[:, -1].max()),
            "max_abs_state": float(np.abs(states).max()),
            "max_abs_command": float(max(np.abs(r.u_pi).max() for r in runs)),
            "rho_a_cl": rho,
            "u_pi_at_operating_point": np.asarray(u_op).tolist(),
            "_norms": norms,
        }
    return out


def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(result["scenarios"]), figsize=(13, 3.2), sharey=True)
    for ax, (key, row) in zip(axes, result["scenarios"].items(), strict=True):
        norms = row["_norms"]
        t = np.arange(norms.shape[1]) * 0.02
        ax.plot(t, norms.T, color="tab:blue", lw=0.6, alpha=0.35)
        ax.plot(t, norms.mean(axis=0), color="k", lw=2, label="mean")
        ax.set_title(f"{key}\nrho(A_cl)={row['rho_a_cl']:.3f}", fontsize=9)
        ax.set_xlabel("t [s]")
    axes[0].set_ylabel("||x_t||")
    axes[0].legend()
    fig.suptitle(
        f"{result['policy_label']}: {result['episodes']} seeded episodes (seed {result['seed']}), noise 0"
        + (f", behind the smoother at beta {b['beta']}" if (b := result.get("behind_suppressor")) else "")
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="evaluate", description=__doc__.splitlines()[0])
    ap.add_argument("--policy", choices=POLICY_KINDS, default="torchscript")
    ap.add_argument("--policy-file", default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--episodes", type=int, default=48)
    ap.add_argument("--horizon", type=int, default=80)
    ap.add_argument(
        "--policy-dir",
        type=Path,
        default=None,
        help="a trained policy's folder (policy.pt and config.json, whose policy_params apply; a "
        "ppo_filtered policy runs behind its training smoother)",
    )
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    from planar_quad_common.outputs import output_folder_refusal
    from planar_quad_common.protocol import U32_MAX

    for flag, value in (("--episodes", args.episodes), ("--horizon", args.horizon)):
        if value < 1:
            ap.error(f"{flag} {value}: expected at least 1")
    if not 0 <= args.seed <= U32_MAX:
        ap.error(f"--seed {args.seed}: expected an integer in [0, {U32_MAX}]")
    refused = output_folder_refusal(args.out, must_be_empty=False)  # before the evaluation, not after
    if refused:
        ap.error(refused)
    params, behind = None, None
    if args.policy_dir is not None:
        cfg = args.policy_dir / "config.json"
        if not cfg.is_file():
            print(
                f"evaluate: error: {str(cfg)!r} does not exist; expected a trained policy's folder",
                file=sys.stderr,
            )
            return 2
        args.policy, args.policy_file = "torchscript", str(args.policy_dir / "policy.pt")
        try:
            config = json.loads(cfg.read_text())
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            print(f"evaluate: error: config {str(cfg)!r} cannot be read as JSON: {exc}", file=sys.stderr)
            return 2
        params = config.get("policy_params", {})
        behind = config.get("hyperparameters", {}).get("env_filter_beta")
    try:
        result = evaluate(
            args.policy, args.policy_file, args.seed, args.episodes, args.horizon, params, behind
        )
    except ValueError as exc:
        print(f"evaluate: error: {exc}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    plot(result, args.out / "eval.png")
    for row in result["scenarios"].values():
        row.pop("_norms")
    (args.out / "eval.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result["scenarios"], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
