"""Each training method's env and SB3 model (:mod:`policy_training.train` trains, exports and
documents); the settings are :mod:`policy_training.method_table`'s."""

from __future__ import annotations

from torch import nn


def make_env(scenario: str, horizon: int, seed: int, hp: dict):
    """The training env of a method: the hover env, with the suppressor (its own core, through
    the Gymnasium wrapper) and the observed smoothed command for ``ppo_filtered``."""
    from policy_training.gym_env import PlanarQuadHoverEnv

    env = PlanarQuadHoverEnv(scenario, horizon=horizon, seed=seed)
    if hp.get("env_filter_beta"):
        from policy_training.gym_env import ObservedCommand
        from suppressor_node.gym_wrapper import SuppressorWrapper

        env = ObservedCommand(SuppressorWrapper(env, beta=hp["env_filter_beta"]))
    return env


#: The SAC hyperparameters handed to SB3 as they are.
SAC_KEYS = ("learning_rate", "buffer_size", "batch_size", "tau", "gamma", "train_freq", "gradient_steps")
SAC_KEYS += ("learning_starts", "ent_coef")


def build_model(hp: dict, venv, seed: int):
    """The SB3 algorithm object of a method's hyperparameters on ``venv``."""
    from stable_baselines3 import PPO, SAC

    from policy_training.trainers import PinkSAC, SmoothPPO

    kwargs = {"policy_kwargs": {"net_arch": hp["net_arch"], "activation_fn": nn.Tanh}}
    if hp["algorithm"] == "SAC":
        cls = PinkSAC if hp.get("exploration") == "pink" else SAC
        extra = {"pink_seq_len": hp["pink_seq_len"]} if cls is PinkSAC else {}
        keys = SAC_KEYS
        return cls(
            "MlpPolicy",
            venv,
            seed=seed,
            device="cpu",
            verbose=0,
            **{k: hp[k] for k in keys},
            **kwargs,
            **extra,
        )
    kwargs["policy_kwargs"]["log_std_init"] = hp["log_std_init"]
    if "ortho_init" in hp:
        kwargs["policy_kwargs"]["ortho_init"] = hp["ortho_init"]
    if hp.get("use_sde"):
        kwargs.update(use_sde=True, sde_sample_freq=hp["sde_sample_freq"])
    cls = SmoothPPO if "smoothing" in hp else PPO
    if cls is SmoothPPO:
        kwargs["smoothing"] = hp["smoothing"]
    keys = (
        "n_steps",
        "batch_size",
        "n_epochs",
        "learning_rate",
        "gamma",
        "gae_lambda",
        "clip_range",
        "ent_coef",
    )
    return cls("MlpPolicy", venv, seed=seed, device="cpu", verbose=0, **{k: hp[k] for k in keys}, **kwargs)
