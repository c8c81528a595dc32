"""Reference runner: the graph's rollouts computed in one process with the same cores, no ROS.

For a (scenario, seed, episode) it gives the trajectory a lockstep run of the node graph must
reproduce to 1e-12. An optional input path (e.g. the suppressor core) sits between the policy
and the plant exactly where the suppressor node sits in the graph.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planar_quad_common.rollouts import FleetInputPath, InputPath
from quad_sim.controllers import Policy, lqr_policy, policy_batch, policy_command
from quad_sim.scenarios import SCENARIO_KEYS, Scenario, get_scenario
from quad_sim.sim_core import EpisodeSimulator, FleetSimulator


@dataclass
class Rollout:
    """One episode: states x_0..x_n (n+1, 6), policy commands and applied commands (n, 2)."""

    scenario: str
    seed: int
    episode: int
    states: np.ndarray
    u_pi: np.ndarray
    u_app: np.ndarray
    status: str = "completed"
    reason: str = ""
    extra: dict = field(default_factory=dict)


def rollout(
    scenario: Scenario,
    seed: int,
    episode: int,
    horizon: int,
    policy: Policy,
    input_path: InputPath | None = None,
    state_limit: float = 100.0,
) -> Rollout:
    """Run one episode in process, exactly as the lockstep graph does."""
    sim = EpisodeSimulator(scenario, seed, horizon, state_limit)
    states = [sim.reset(episode)]
    if input_path is not None:
        input_path.reset(episode)
    u_pis, u_apps = [], []
    status, reason = "completed", ""
    while not sim.done:
        u_pi = policy_command(policy, sim.state, sim.step)
        u_app = u_pi if input_path is None else np.asarray(input_path(u_pi, episode, sim.step), dtype=float)
        bad = sim.check_command(u_app)
        if bad is not None:
            status, reason = "aborted", bad
            break
        u_pis.append(u_pi)
        u_apps.append(u_app)
        states.append(sim.apply(u_app))
        bad = sim.out_of_bounds()
        if bad is not None:
            status, reason = "aborted", bad
            break
    empty = np.zeros((0, 2))
    return Rollout(
        scenario=scenario.key,
        seed=int(seed),
        episode=int(episode),
        states=np.asarray(states),
        u_pi=np.asarray(u_pis) if u_pis else empty,
        u_app=np.asarray(u_apps) if u_apps else empty,
        status=status,
        reason=reason,
    )


def run_reference(
    scenario: Scenario,
    seed: int,
    n_episodes: int,
    horizon: int,
    policy: Policy,
    input_path: InputPath | None = None,
    first_episode: int = 0,
    state_limit: float = 100.0,
) -> list[Rollout]:
    """Episodes ``first_episode .. first_episode + n_episodes - 1`` of one run."""
    return [
        rollout(scenario, seed, e, horizon, policy, input_path, state_limit)
        for e in range(first_episode, first_episode + n_episodes)
    ]


def rollout_fleet(
    scenario: Scenario,
    slots: list[tuple[int, int]],
    horizon: int,
    policy: Policy,
    input_path: FleetInputPath | None = None,
    state_limit: float = 100.0,
) -> list[Rollout]:
    """One batch of rollouts ``[(seed, episode), ...]`` in process, exactly as the graph's fleet
    mode runs them (one batched policy evaluation and one RK4 step for all slots per step)."""
    sim = FleetSimulator(scenario, horizon, state_limit)
    states = [sim.reset(slots)]
    if input_path is not None:
        input_path.reset(sim.slots)
    u_pis, u_apps = [], []
    while not sim.done:
        u_pi = policy_batch(policy, sim.states, sim.step)
        u_app = u_pi if input_path is None else np.asarray(input_path(u_pi, sim.step), dtype=float)
        u_pis.append(u_pi)
        u_apps.append(u_app)
        states.append(sim.apply(u_app))
    xs, up, ua = np.asarray(states), np.asarray(u_pis), np.asarray(u_apps)
    out = []
    for i, (seed, episode) in enumerate(sim.slots):
        n = sim.steps_completed(i)
        reason = sim.reasons.get(i, "")
        out.append(
            Rollout(
                scenario=scenario.key,
                seed=seed,
                episode=episode,
                states=xs[: n + 1, i],
                u_pi=up[:n, i].reshape(n, 2),
                u_app=ua[:n, i].reshape(n, 2),
                status="aborted" if reason else "completed",
                reason=reason,
            )
        )
    return out


def main(argv: list[str] | None = None) -> int:
    """CLI: ``ros2 run quad_sim reference --scenario NH --seed 0 --episodes 10 --out ref.npz``."""
    parser = argparse.ArgumentParser(prog="reference", description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="nominal_hover", help=f"one of {', '.join(SCENARIO_KEYS)}")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--horizon", type=int, default=80)
    parser.add_argument("--policy", default="lqr", choices=["lqr"], help="raw controller")
    parser.add_argument("--out", default=None, help="write states/u_pi/u_app arrays to this .npz")
    args = parser.parse_args(argv)
    try:
        scenario = get_scenario(args.scenario)
        if args.episodes < 1 or args.horizon < 1 or args.seed < 0:
            raise ValueError(
                f"--episodes and --horizon must be >= 1 and --seed >= 0, got "
                f"{args.episodes}, {args.horizon}, {args.seed}"
            )
    except ValueError as exc:
        print(f"reference: error: {exc}", file=sys.stderr)
        return 2
    runs = run_reference(scenario, args.seed, args.episodes, args.horizon, lqr_policy(scenario))
    final = [float(np.linalg.norm(r.states[-1])) for r in runs]
    summary = {
        "scenario": scenario.key,
        "seed": args.seed,
        "episodes": args.episodes,
        "horizon": args.horizon,
        "completed": sum(r.status == "completed" for r in runs),
        "mean_final_state_norm": float(np.mean(final)),
    }
    if args.out:
        arrays: dict[str, Any] = {f"states_{r.episode}": r.states for r in runs}
        arrays.update({f"u_pi_{r.episode}": r.u_pi for r in runs})
        arrays.update({f"u_app_{r.episode}": r.u_app for r in runs})
        np.savez(args.out, **arrays)
        summary["out"] = args.out
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
