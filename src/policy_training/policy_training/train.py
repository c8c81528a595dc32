"""Train a hover policy with stable-baselines3 on the project's Gymnasium env (PPO, the shipped
recipe, or a training method of the head-to-head), export the actor to TorchScript, and write
its config and learning curve (``evaluate`` writes its evaluation).

    ros2 run policy_training train --out DIR [--method ppo] [--timesteps N] [--seed 0]
                                   [--scenario nominal_hover] [--replace]
    ros2 run policy_training train --env Hopper-v5 --out DIR [--seed 0] [--env-kwargs JSON]

``--method`` picks a training-time smoothing method of the head-to-head (:data:`METHODS`);
``--env`` trains on a Gymnasium task instead (:mod:`policy_training.train_task`).

The policy is written whole or not at all: into a staging folder beside DIR, moved to DIR at
the end (an existing DIR is refused, or replaced whole with ``--replace``); Ctrl-C or SIGTERM
removes the staging folder and exits 130 (143) with one line. Seeded and single-threaded, so a
rerun on the same machine gives the same weights. Needs
the development extra (ros2_ws/requirements-train.txt); the runtime needs torch only.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

from gym_sim.envs import parse_env_kwargs
from planar_quad_common.protocol import U32_MAX
from policy_node.folders import staged
from policy_training.exports import Actor, _learning_curve, export_actor, export_onnx, smoothing_terms  # noqa: F401
from policy_training.interrupt import interruptible
from policy_training.method_table import DEFAULT_TIMESTEPS, HYPERPARAMS, METHODS, method_hyperparams
from policy_training.models import build_model, make_env

#: The largest training seed (numpy's, which SB3 seeds: a uint32).
MAX_SEED = U32_MAX


def three_formats(out: Path, seed: int = 3) -> dict[str, Path]:
    """One PPO network (the project's env and MLP, untrained, seeded) saved by SB3 (.zip), its
    actor exported to TorchScript (.pt) and to ONNX (.onnx): the same policy in every format the
    policy node runs (tests, bench/policy_startup.py)."""
    from stable_baselines3 import PPO

    from policy_training.gym_env import PlanarQuadHoverEnv

    out.mkdir(parents=True, exist_ok=True)
    model = PPO(
        "MlpPolicy",
        PlanarQuadHoverEnv(horizon=20),
        seed=seed,
        device="cpu",
        policy_kwargs={"net_arch": HYPERPARAMS["net_arch"], "log_std_init": HYPERPARAMS["log_std_init"]},
    )
    files = {"sb3": out / "policy.zip", "torchscript": out / "policy.pt", "onnx": out / "policy.onnx"}
    model.save(files["sb3"])
    export_actor(model, files["torchscript"])
    export_onnx(files["torchscript"], files["onnx"])
    return files


def train(
    out: Path,
    timesteps: int | None,
    seed: int,
    scenario: str = "nominal_hover",
    quiet: bool = False,
    method: str = "ppo",
) -> dict:
    """Train, export and document one policy of ``method`` into ``out``; returns the config
    written (``timesteps`` None: the family's :data:`DEFAULT_TIMESTEPS`)."""
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import DummyVecEnv

    from policy_training.gym_env import TRAIN_SEED_BASE
    from quad_sim.scenarios import get_scenario

    scenario = get_scenario(scenario).key
    hp = method_hyperparams(method)
    timesteps = int(timesteps or DEFAULT_TIMESTEPS[hp["algorithm"]])
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    set_random_seed(seed)
    log_dir = out / "monitor"
    log_dir.mkdir(exist_ok=True)

    def make(i: int):
        env = make_env(scenario, hp["train_horizon"], TRAIN_SEED_BASE + 100 * seed + i, hp)
        return Monitor(env, str(log_dir / f"env{i}"))

    venv = DummyVecEnv([lambda i=i: make(i) for i in range(hp["n_envs"])])
    model = build_model(hp, venv, seed)
    t0 = time.monotonic()
    model.learn(total_timesteps=timesteps, progress_bar=not quiet)
    wall = time.monotonic() - t0
    export_actor(model, out / "policy.pt")
    config = _config(scenario, method, seed, timesteps, hp, wall, model)
    (out / "config.json").write_text(json.dumps(config, indent=2))
    _learning_curve(
        log_dir,
        out / "learning_curve.png",
        out / "learning_curve.csv",
        get_scenario(scenario).title.lower(),
        method,
    )
    return config


def _config(scenario: str, method: str, seed: int, timesteps: int, hp: dict, wall: float, model) -> dict:
    """The config.json of a trained policy: everything that made it, and how to run it."""
    import stable_baselines3

    from policy_training.gym_env import TRAIN_SEED_BASE

    config = {
        "scenario": scenario,
        "method": method,
        "seed": seed,
        "timesteps": timesteps,
        "train_seed_base": TRAIN_SEED_BASE,
        "hyperparameters": hp,
        "wall_s": round(wall, 1),
        "versions": {
            "torch": torch.__version__,
            "stable_baselines3": stable_baselines3.__version__,
            "numpy": np.__version__,
            "python": platform.python_version(),
        },
        "reward": "1 - dt * (x' diag(10,10,1,1,1,0.1) x + u'u); "
        "terminated outside |x|,|z|<=3 m, |theta|<=1.2 rad",
        "observation": "state [x, z, theta, vx, vz, omega], unscaled",
        "action": "mean of the Gaussian, unclipped",
    }
    if method == "ppo":  # the shipped policy's config, key for key
        del config["method"], config["hyperparameters"]["method"]
    if hp["algorithm"] == "SAC":
        config["action"] = "tanh of the Gaussian's mean (SAC's deterministic action)"
    if hp.get("env_filter_beta"):
        config["observation"] += (
            f", then the previous applied command y_(t-1) of the smoother at beta {hp['env_filter_beta']} "
            "(0 at an episode start); run with the policy node's obs_command_beta"
        )
        config["policy_params"] = {"obs_command_beta": hp["env_filter_beta"]}
    terms = smoothing_terms(model)
    if terms:
        config["smoothing_terms"] = terms
    return config


def check_task(env_id: str, method: str, env_kwargs: str | None) -> None:
    """ValueError naming the value unless ``method`` has a recipe for Gymnasium tasks and
    ``env_id`` makes a plant with ``env_kwargs`` (JSON; None: the field's)."""
    from gym_sim.envs import make_plant_env
    from policy_training.method_table import field_env_kwargs, field_hyperparams

    field_hyperparams(method, env_id)
    kwargs = field_env_kwargs(env_id) if env_kwargs is None else parse_env_kwargs(env_kwargs)
    make_plant_env(env_id, kwargs).close()


def _parser() -> argparse.ArgumentParser:
    """The command line of :func:`main`."""
    ap = argparse.ArgumentParser(prog="train", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument(
        "--method",
        default="ppo",
        help=f"training method, one of {', '.join(METHODS)} (default ppo, the shipped recipe)",
    )
    ap.add_argument(
        "--timesteps",
        type=int,
        default=None,
        help="environment steps (default: "
        + ", ".join(f"{k} {v}" for k, v in DEFAULT_TIMESTEPS.items())
        + ")",
    )
    ap.add_argument("--seed", type=int, default=0, help=f"training seed in [0, {MAX_SEED}] (default 0)")
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument(
        "--scenario",
        default="nominal_hover",
        help="plant to train on (key or abbreviation, e.g. HP); the policy is matched to it",
    )
    ap.add_argument(
        "--env",
        default=None,
        help="a Gymnasium env id (e.g. Hopper-v5) to train on instead of the quadrotor: the field's "
        "recipe and the task's published budget (policy_training.method_table.FIELD_TASKS)",
    )
    ap.add_argument(
        "--env-kwargs",
        default=None,
        help="with --env: gymnasium.make keyword arguments as JSON (default: the field's, e.g. "
        '{"continuous": true} for LunarLander-v3)',
    )
    ap.add_argument(
        "--replace", action="store_true", help="replace an existing --out folder whole at the end"
    )
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = _parser()
    args = ap.parse_args(argv)
    from planar_quad_common.outputs import output_folder_refusal
    from quad_sim.scenarios import get_scenario

    try:
        if args.env is None:
            get_scenario(args.scenario)
            method_hyperparams(args.method)
        else:
            check_task(args.env, args.method, args.env_kwargs)
    except ValueError as e:
        ap.error(str(e))
    if args.timesteps is not None and args.timesteps < 1:
        ap.error(f"--timesteps {args.timesteps}: expected a positive number of environment steps")
    if not 0 <= args.seed <= MAX_SEED:
        ap.error(f"--seed {args.seed}: expected an integer in [0, {MAX_SEED}] (numpy's seed range)")
    if args.out.is_dir() and any(args.out.iterdir()) and not args.replace:
        ap.error(f"output folder {str(args.out)!r} exists and is not empty (--replace replaces it whole)")
    refused = output_folder_refusal(args.out.parent, must_be_empty=False) or (
        f"output folder {str(args.out)!r} is a file, not a folder" if args.out.is_file() else None
    )
    if refused:
        ap.error(refused)
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        print(
            "train: error: stable-baselines3 is missing; install ros2_ws/requirements-train.txt",
            file=sys.stderr,
        )
        return 2
    with interruptible("train") as stopped:
        with staged(args.out) as tmp:
            if args.env is None:
                cfg = train(
                    tmp, args.timesteps, args.seed, args.scenario, quiet=args.quiet, method=args.method
                )
            else:
                from policy_training.train_task import train_task

                kwargs = None if args.env_kwargs is None else parse_env_kwargs(args.env_kwargs)
                cfg = train_task(tmp, args.env, args.timesteps, args.seed, args.method, kwargs, args.quiet)
        print(json.dumps({"out": str(args.out), "wall_s": cfg["wall_s"]}))
        return 0
    print(f"train: interrupted ({stopped.signal}); nothing written to {args.out}", file=sys.stderr)
    return stopped.exit_code


if __name__ == "__main__":
    sys.exit(main())
