"""Small policies for the Gymnasium-plant tests, made at test time (no download): an SB3 PPO of
the env's sizes, seeded and untrained, saved as .zip and its actor as TorchScript."""

from __future__ import annotations

from pathlib import Path


def sb3_policy(env_id: str, out: Path, env_kwargs: dict | None = None, seed: int = 0) -> dict[str, Path]:
    """``{"sb3": policy.zip, "torchscript": policy.pt}`` of a fresh PPO on ``env_id``."""
    from stable_baselines3 import PPO

    from gym_sim.envs import make_plant_env
    from policy_training.train import export_actor

    out.mkdir(parents=True, exist_ok=True)
    model = PPO("MlpPolicy", make_plant_env(env_id, env_kwargs or {}), seed=seed, device="cpu", n_steps=64)
    files = {"sb3": out / "policy.zip", "torchscript": out / "policy.pt"}
    model.save(files["sb3"])
    export_actor(model, files["torchscript"])
    return files
