"""``gym_eval``: a user's policy for any Gymnasium env through the graph, without a filter and
under the deployment conditions, with no noise, action-side noise and sensor noise.

    ros2 run planar_quad_eval gym_eval --env Hopper-v5 --policy-file FILE --out DIR
        [--policy-format sb3|onnx|torchscript] [--env-kwargs JSON] [--obs-norm-file vec_normalize.pkl]
        [--observe-command]
        [--episodes 10] [--horizon 0] [--action-noise 0.1] [--sensor-noise 0.05] [--betas ...]
        [--quick] [--jobs 2] [--backend local|ray [--address ADDR]] [--seeds 0 1 2]

Writes DIR/report.md, DIR/report.json and DIR/gym_pareto.png (return against Sm); bags under
DIR/bags. Exit 1 when a graph run failed or differs from the in-process reference, 2 on a
refused command line (an unknown env, a policy file that does not fit it), 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

from analyzer_node.reporting.jsonio import write_json
from planar_quad_eval.graph.backends import make_backend
from planar_quad_eval.graph.contracts import Backend
from planar_quad_eval.graph.execute import execute_with_bar
from planar_quad_eval.protocols import common
from planar_quad_eval.protocols.gym.plan import NOISES, SMOOTHER_BETAS, GymPlan, make_plan
from planar_quad_eval.protocols.gym.report import markdown, pareto_figure
from planar_quad_eval.protocols.gym.summary import linear_loops, run_record, summarise

QUICK = dict(seeds=[0], episodes=2, horizon=60, betas=(0.5,))
QUICK_HELP = "1 seed x 2 episodes x 60 steps, the smoother at beta 0.5 only"


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--env", required=True, help="Gymnasium env id (Box spaces), e.g. Hopper-v5")
    ap.add_argument("--policy-file", type=Path, required=True, help="the policy to evaluate")
    ap.add_argument("--policy-format", choices=["sb3", "onnx", "torchscript"], default="sb3")
    ap.add_argument("--env-kwargs", default="", help="gymnasium.make keyword arguments as JSON")
    ap.add_argument("--obs-norm-file", type=Path, default=None, help="SB3 VecNormalize.save statistics")
    ap.add_argument(
        "--observe-command",
        action="store_true",
        help="the policy observes the command applied at the previous step (a filter-aware policy)",
    )
    ap.add_argument("--episodes", type=int, default=None, help="episodes per seed (default 10)")
    ap.add_argument(
        "--horizon", type=int, default=None, help="steps per episode at most (default: the env's limit)"
    )
    ap.add_argument(
        "--action-noise", type=float, default=0.1, help="action-side white noise std, share of the half range"
    )
    ap.add_argument(
        "--sensor-noise", type=float, default=0.05, help="sensor noise std on every observation value"
    )
    ap.add_argument(
        "--betas",
        type=float,
        nargs="+",
        default=None,
        help=f"the smoother's betas (default {SMOOTHER_BETAS})",
    )


def problems(args: argparse.Namespace) -> list[str]:
    """What in the command line cannot run, each naming the value (the env and the policy are
    loaded here, before any graph run)."""
    from gym_sim.envs import parse_env_kwargs
    from policy_node.gym_node import gym_policy_from_params

    out = []
    for name in ("episodes", "horizon"):
        v = getattr(args, name)
        if v is not None and v < (1 if name == "episodes" else 0):
            out.append(
                f"--{name} {v}: expected a positive number"
                + (" (0: the env's limit)" if name == "horizon" else "")
            )
    if not 0 <= args.action_noise < 10 or not 0 <= args.sensor_noise < 1e6:
        out.append(
            f"--action-noise {args.action_noise} / --sensor-noise {args.sensor_noise}: expected values >= 0"
        )
    if args.betas and not all(0 < b <= 1 for b in args.betas):
        out.append(f"--betas {args.betas}: expected values in (0, 1]")
    try:
        kwargs = parse_env_kwargs(args.env_kwargs)
        gym_policy_from_params(
            {
                "policy": args.policy_format,
                "policy_file": str(args.policy_file),
                "env_id": args.env,
                "env_kwargs": json.dumps(kwargs),
                "obs_norm_file": str(args.obs_norm_file or ""),
                "observe_command": args.observe_command,
            }
        )
    except ValueError as exc:
        out.append(str(exc))
    return out


def plan_of(args: argparse.Namespace) -> GymPlan:
    from gym_sim.envs import parse_env_kwargs

    kw: dict[str, Any] = dict(QUICK) if args.quick else {}
    kw |= common.seeds_of(args)
    for name in ("episodes", "horizon"):
        if getattr(args, name) is not None:
            kw[name] = getattr(args, name)
    if args.betas:
        kw["betas"] = tuple(args.betas)
    return make_plan(
        env_id=args.env,
        env_kwargs=parse_env_kwargs(args.env_kwargs),
        policy_file=str(args.policy_file.resolve()),
        policy_format=args.policy_format,
        obs_norm_file=str(args.obs_norm_file.resolve()) if args.obs_norm_file else "",
        action_noise=args.action_noise,
        sensor_noise=args.sensor_noise,
        observe_command=args.observe_command,
        noises=NOISES,
        jobs=args.jobs,
        **kw,
    )


def run_gym_eval(plan: GymPlan, out: Path, quick: bool, backend: Backend) -> tuple[dict[str, Any], int]:
    """Run on ``backend``, summarise and write the report into ``out``; (the report, exit status)."""
    out.mkdir(parents=True, exist_ok=True)
    rows, wall = execute_with_bar(plan, out / "bags", backend, f"gym_eval graph runs ({plan.env_id})")
    rep = summarise(plan, rows, n_boot=200 if quick else 2000)
    rep.update({"plan": asdict(plan), **run_record(plan, rows, wall, quick), "linear": linear_loops(plan)})
    rep["figures"] = pareto_figure(rep, out)
    write_json(out / "report.json", rep)
    (out / "report.md").write_text(markdown(rep))
    return rep, common.status_of("gym_eval", rows)


def main(argv: list[str] | None = None) -> int:
    args = common.parse("gym_eval", __doc__, QUICK_HELP, argv, add_arguments)
    refused = common.refusals(args, problems)
    if refused:
        return common.error("gym_eval", *refused)

    def body(backend: Backend) -> int:
        rep, status = run_gym_eval(plan_of(args), args.out, args.quick, backend)
        print(
            f"wrote {args.out / 'report.md'}: {rep['episodes']} episodes from {rep['graph_runs']} graph runs "
            f"in {rep['graph_wall_s']} s"
        )
        return status

    return common.on_backend("gym_eval", args, make_backend, body)


if __name__ == "__main__":
    sys.exit(main())
