"""``field_eval``: the field benchmark through the graph. Every trained policy of a Gymnasium
task (the training methods x seeds of ``train_methods --env``) under the deployment conditions,
with no noise, action-side noise and sensor noise, on the same fixed episodes; our rows beside
ASAP's Table 2, CIs over training seeds, changes paired by seed.

    ros2 run planar_quad_eval field_eval --env Pendulum-v1 --out DIR
        [--policies DIR] [--methods ppo ppo_caps ...] [--train-seeds 0 1 ...] [--episodes 10]
        [--horizon 0] [--action-noise 0.1] [--sensor-noise 0.05] [--betas ...] [--noises ...]
        [--quick] [--jobs 2] [--backend local|ray [--address ADDR]] [--seeds 0]

``--policies`` defaults to the shipped folder of the task (``policies/field/<env>``). Writes
DIR/report.md, DIR/report.json and DIR/field_pareto.png; bags under DIR/bags. Exit 1 when a graph
run failed or differs from the in-process reference, 2 on a refused command line, 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from analyzer_node.reporting.jsonio import write_json
from planar_quad_eval.graph.backends import make_backend
from planar_quad_eval.graph.contracts import Backend
from planar_quad_eval.graph.execute import execute_with_bar
from planar_quad_eval.protocols import common
from planar_quad_eval.protocols.field.plan import FieldPlan, find_policies, make_field_plan
from planar_quad_eval.protocols.field.report import markdown, pareto_figure
from planar_quad_eval.protocols.field.summary import summarise
from planar_quad_eval.protocols.gym.plan import NOISES
from planar_quad_eval.protocols.gym.summary import run_record

QUICK = dict(episodes=2, horizon=60, betas=(0.5,))
QUICK_HELP = "2 episodes x 60 steps per policy, the smoother at beta 0.5 only"


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--env", required=True, help="Gymnasium env id, e.g. Pendulum-v1")
    ap.add_argument("--policies", type=Path, default=None, help="folder of <method>_s<seed>/ policies")
    ap.add_argument("--methods", nargs="+", default=None, help="the methods to evaluate (default: all found)")
    ap.add_argument(
        "--train-seeds", type=common.seed, nargs="+", default=None, help="training seeds (default: all)"
    )
    ap.add_argument("--episodes", type=int, default=None, help="episodes per evaluation seed (default 10)")
    ap.add_argument(
        "--horizon", type=int, default=None, help="steps per episode at most (default: the env's)"
    )
    ap.add_argument(
        "--action-noise", type=float, default=0.1, help="action-side noise std, share of half range"
    )
    ap.add_argument("--sensor-noise", type=float, default=0.05, help="sensor noise std on every observation")
    ap.add_argument("--betas", type=float, nargs="+", default=None, help="the smoother's betas")
    ap.add_argument(
        "--noises", nargs="+", choices=NOISES, default=None, help=f"noise settings (default {NOISES})"
    )


def policies_root(args: argparse.Namespace) -> Path:
    from policy_node.folders import field_root

    return args.policies if args.policies is not None else field_root() / args.env


def problems(args: argparse.Namespace) -> list[str]:
    """What in the command line cannot run, each naming the value."""
    from gym_sim.envs import describe, make_plant_env

    out = []
    for name in ("episodes", "horizon"):
        v = getattr(args, name)
        if v is not None and v < (1 if name == "episodes" else 0):
            out.append(
                f"--{name} {v}: expected a positive number" + (" (0: the env's)" if name == "horizon" else "")
            )
    if not 0 <= args.action_noise < 10 or not 0 <= args.sensor_noise < 1e6:
        out.append(f"--action-noise {args.action_noise} / --sensor-noise {args.sensor_noise}: expected >= 0")
    if args.betas and not all(0 < b <= 1 for b in args.betas):
        out.append(f"--betas {args.betas}: expected values in (0, 1]")
    try:
        describe(make_plant_env(args.env, {}), args.env)
    except ValueError as exc:
        return [*out, str(exc)]
    root = policies_root(args)
    found = find_policies(root, args.methods, args.train_seeds)
    if not found:
        what = f" of methods {args.methods}" if args.methods else ""
        seeds = f" and seeds {args.train_seeds}" if args.train_seeds else ""
        out.append(
            f"no complete policy folder <method>_s<seed>/ in {root}{what}{seeds}: train them with "
            f"`ros2 run policy_training train_methods --env {args.env} --out {root}`"
        )
    elif args.methods:
        absent = sorted(set(args.methods) - {p.method for p in found})
        if absent:
            out.append(f"--methods {' '.join(absent)}: no complete policy of it in {root}")
    return out


def plan_of(args: argparse.Namespace) -> FieldPlan:
    kw: dict[str, Any] = dict(QUICK) if args.quick else {}
    if args.seeds:
        kw["eval_seeds"] = list(args.seeds)
    for name in ("episodes", "horizon"):
        if getattr(args, name) is not None:
            kw[name] = getattr(args, name)
    if args.betas:
        kw["betas"] = tuple(args.betas)
    from policy_training.method_table import field_env_kwargs

    return make_field_plan(
        env_id=args.env,
        env_kwargs=field_env_kwargs(args.env),
        policies=find_policies(policies_root(args), args.methods, args.train_seeds),
        action_noise=args.action_noise,
        sensor_noise=args.sensor_noise,
        noises=tuple(args.noises or NOISES),
        jobs=args.jobs,
        **kw,
    )


def run_field_eval(plan: FieldPlan, out: Path, quick: bool, backend: Backend) -> tuple[dict[str, Any], int]:
    """Run on ``backend``, summarise and write the report into ``out``; (the report, exit status)."""
    out.mkdir(parents=True, exist_ok=True)
    rows, wall = execute_with_bar(plan, out / "bags", backend, f"field_eval graph runs ({plan.env_id})")
    rep = summarise(plan, rows)
    rep.update({"plan": plan.to_json(), **run_record(plan, rows, wall, quick)})
    rep["figures"] = pareto_figure(rep, out)
    write_json(out / "report.json", rep)
    (out / "report.md").write_text(markdown(rep))
    return rep, common.status_of("field_eval", rows)


def main(argv: list[str] | None = None) -> int:
    args = common.parse("field_eval", __doc__, QUICK_HELP, argv, add_arguments)
    refused = common.refusals(args, problems)
    if refused:
        return common.error("field_eval", *refused)

    def body(backend: Backend) -> int:
        rep, status = run_field_eval(plan_of(args), args.out, args.quick, backend)
        print(
            f"wrote {args.out / 'report.md'}: {rep['episodes']} episodes from {rep['graph_runs']} graph runs "
            f"in {rep['graph_wall_s']} s"
        )
        return status

    return common.on_backend("field_eval", args, make_backend, body)


if __name__ == "__main__":
    sys.exit(main())
