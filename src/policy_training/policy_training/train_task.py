"""Train a policy on any Gymnasium task (``train --env ENV_ID``): the field's recipe
(:data:`policy_training.method_table.FIELD_PPO`, SB3's defaults as ASAP ran them), the task's
published budget, one env seeded with the training seed; saved as SB3's ``policy.zip`` (what the
policy node runs with ``policy:=sb3``) and as the TorchScript actor ``policy.pt``, with its
config and learning curve. Written into the staging folder :func:`policy_training.train.main`
hands it, so a policy is complete or absent.
"""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from policy_training.method_table import field_env_kwargs, field_hyperparams, field_timesteps


def build_task_model(hp: dict, venv: Any, seed: int):
    """The SB3 PPO of the field's recipe on ``venv`` (with a regulariser's term: SmoothPPO)."""
    from stable_baselines3 import PPO

    from policy_training.trainers import SmoothPPO

    keys = ("n_steps", "batch_size", "n_epochs", "learning_rate", "gamma", "gae_lambda", "clip_range")
    policy_kwargs = {"net_arch": hp["net_arch"], "activation_fn": nn.Tanh, "log_std_init": hp["log_std_init"]}
    extra = {"smoothing": hp["smoothing"]} if "smoothing" in hp else {}
    return (SmoothPPO if extra else PPO)(
        "MlpPolicy",
        venv,
        seed=seed,
        device="cpu",
        verbose=0,
        ent_coef=hp["ent_coef"],
        policy_kwargs=policy_kwargs,
        **{k: hp[k] for k in keys},
        **extra,
    )


def train_task(
    out: Path,
    env_id: str,
    timesteps: int | None,
    seed: int,
    method: str = "ppo",
    env_kwargs: dict[str, Any] | None = None,
    quiet: bool = False,
) -> dict:
    """Train, export and document one policy of ``method`` on ``env_id`` into ``out``."""
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import DummyVecEnv

    from gym_sim.envs import describe, make_plant_env
    from policy_training.exports import _learning_curve, export_actor, smoothing_terms

    hp = field_hyperparams(method, env_id)
    kwargs = field_env_kwargs(env_id) if env_kwargs is None else dict(env_kwargs)
    timesteps = int(timesteps or field_timesteps(env_id))
    spec = describe(make_plant_env(env_id, kwargs), env_id)  # refused here, before any training
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    set_random_seed(seed)
    log_dir = out / "monitor"
    log_dir.mkdir(exist_ok=True)

    def make():
        env = make_plant_env(env_id, kwargs)
        if hp.get("env_filter_beta"):
            from policy_training.gym_env import filter_aware_env

            env = filter_aware_env(env, hp["env_filter_beta"])
        return Monitor(env, str(log_dir / "env0"))

    venv = DummyVecEnv([make] * hp["n_envs"])
    ar = None
    if hp.get("exploration") == "ar":
        from policy_training.ar_noise import ar_coefficients, ar_sigma_z
        from policy_training.trainers import ARExploration

        phi = ar_coefficients(hp["ar_order"], hp["ar_alpha"])
        venv = ar = ARExploration(venv, phi, ar_sigma_z(phi))
    model = build_task_model(hp, venv, seed)
    if ar is not None:
        ar.attach(model.policy)  # its draws need the policy's mean and std
    t0 = time.monotonic()
    model.learn(total_timesteps=timesteps, progress_bar=not quiet)
    wall = time.monotonic() - t0
    head = model.strip_heads() if hasattr(model, "strip_heads") else None
    if head is not None:  # ASAP's predictor: kept beside the policy, not in what is served
        torch.save(head.state_dict(), out / "predictor_head.pt")
    model.save(out / "policy.zip")
    export_actor(model, out / "policy.pt")
    config = task_config(env_id, kwargs, method, seed, timesteps, hp, wall, spec.obs_dim, spec.act_dim)
    terms = smoothing_terms(model, out / "smoothing_terms.csv")
    if terms:
        config["smoothing_terms"] = terms
    (out / "config.json").write_text(json.dumps(config, indent=2))
    _learning_curve(log_dir, out / "learning_curve.png", out / "learning_curve.csv", env_id, method, "return")
    return config


def task_config(
    env_id: str,
    env_kwargs: dict[str, Any],
    method: str,
    seed: int,
    timesteps: int,
    hp: dict,
    wall: float,
    obs_dim: int,
    act_dim: int,
) -> dict:
    """The config.json of a trained Gymnasium-task policy: what made it and how to run it."""
    import gymnasium
    import stable_baselines3

    config: dict[str, Any] = {
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "method": method,
        "seed": seed,
        "timesteps": timesteps,
        "hyperparameters": hp,
        "wall_s": round(wall, 1),
        "obs_dim": obs_dim,
        "act_dim": act_dim,
        "versions": {
            "torch": torch.__version__,
            "stable_baselines3": stable_baselines3.__version__,
            "gymnasium": gymnasium.__version__,
            "numpy": np.__version__,
            "python": platform.python_version(),
        },
        "training_env": "one env, reset seeded once with the training seed (SB3's seeding), unnormalised",
        "observation": "the env's observation, unscaled",
        "action": "mean of the Gaussian, unclipped (the plant clips to its action space)",
        "policy_params": {"policy": "sb3", "policy_file": "policy.zip"},
    }
    beta = hp.get("env_filter_beta")
    if beta:  # filter-aware: deployed behind the smoother it was trained with, its command observed
        config["policy_params"]["observe_command"] = True
        config["sim_params"] = {"observe_command": True}
        config["deployment"] = {"condition": f"smoother_{beta:g}", "beta": beta}
        config["observation"] = (
            "the env's observation, unscaled, then the command applied at the previous step "
            "(the smoother's output clipped to the action space; zeros at an episode start)"
        )
    return config
