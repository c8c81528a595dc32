"""The training methods of the head-to-head as data: each one's settings on top of its family's
recipe, the default budgets, CAPS's probe scale. No torch: the method names, their settings and
the hyperparameters a config.json records can be read anywhere (``h2h``'s plan lists them).

>>> list(METHODS)[:3]
['ppo', 'ppo_caps', 'ppo_gradcaps']
>>> method_hyperparams("sac")["algorithm"], method_hyperparams("ppo_filtered")["env_filter_beta"]
('SAC', 0.3)
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: The shipped PPO recipe (nominal_hover_ppo; the head-to-head's ``ppo``).
HYPERPARAMS = {
    "algorithm": "PPO",
    "n_envs": 8,
    "n_steps": 256,
    "batch_size": 512,
    "n_epochs": 10,
    "learning_rate": 3e-4,
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.0,
    "net_arch": [64, 64],
    "activation": "tanh",
    "log_std_init": -1.0,
    "train_horizon": 200,
}
#: The training methods of the head-to-head (docs/headtohead.md): each one's changes to the
#: PPO recipe (:data:`HYPERPARAMS`), or the SAC recipe :data:`SAC_HYPERPARAMS`. The same
#: env, reward, MLP 64-64 (tanh), seeds, evaluation and export for all; every value lands in
#: the policy's config.json.
SAC_HYPERPARAMS = {
    "algorithm": "SAC",
    "n_envs": 4,
    "learning_rate": 3e-4,
    "buffer_size": 200_000,
    "batch_size": 256,
    "tau": 0.005,
    "gamma": 0.99,
    "train_freq": 1,
    "gradient_steps": 2,
    "learning_starts": 2000,
    "ent_coef": "auto",
    "net_arch": [64, 64],
    "activation": "tanh",
    "train_horizon": 200,
}
#: Per-state-dimension sigma of CAPS's spatial term [x, z, theta, vx, vz, omega]: a
#: measurement-noise scale (5 cm, 0.05 rad, 0.1 m/s, 0.2 rad/s), as the method asks.
CAPS_SIGMA = [0.05, 0.05, 0.05, 0.1, 0.1, 0.2]
METHODS: dict[str, dict] = {
    "ppo": {},
    # PPO settings of a public re-implementation (Pendulum): lambda_T 0.01, lambda_S 0.05
    "ppo_caps": {"smoothing": {"kind": "caps", "lambda_t": 0.01, "lambda_s": 0.05, "sigma": CAPS_SIGMA}},
    # Grad-CAPS's PPO weight on Pendulum, the task class of the CAPS setting above
    "ppo_gradcaps": {"smoothing": {"kind": "gradcaps", "weight": 0.01}},
    # the RL Zoo's PPO gSDE settings
    "ppo_gsde": {"use_sde": True, "sde_sample_freq": 4, "log_std_init": -2.0, "ortho_init": False},
    # the suppressor's smoother (command mode, beta 0.3) inside the env, its output observed
    "ppo_filtered": {"env_filter_beta": 0.3},
    "sac": {"algorithm": "SAC"},
    # pink (beta 1) exploration noise, one stream per env, sequence length = the episode length
    "sac_pink": {"algorithm": "SAC", "exploration": "pink", "pink_seq_len": 200},
}
#: Environment steps per family when --timesteps is not given: on-policy PPO as the shipped
#: policy, off-policy SAC about a tenth (it updates on every step; minutes on 2 cores).
DEFAULT_TIMESTEPS = {"PPO": 600_000, "SAC": 60_000}


def method_hyperparams(method: str) -> dict:
    """The full hyperparameters of a training method (the family's recipe plus its changes)."""
    if method not in METHODS:
        raise ValueError(f"training method {method!r} unknown; expected one of {', '.join(METHODS)}")
    changes = dict(METHODS[method])
    base = SAC_HYPERPARAMS if changes.get("algorithm") == "SAC" else HYPERPARAMS
    return {**base, **changes, "method": method}


#: PPO as the field's benchmark runs it on Gymnasium tasks (ASAP's appendix: SB3's defaults,
#: one env): ``train --env ENV_ID``; shared/SMOOTHING_BENCHMARKS.md.
FIELD_PPO = {
    "algorithm": "PPO",
    "n_envs": 1,
    "n_steps": 2048,
    "batch_size": 64,
    "n_epochs": 10,
    "learning_rate": 3e-4,
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.0,
    "net_arch": [64, 64],
    "activation": "tanh",
    "log_std_init": 0.0,
}
#: The field's tasks: the keyword arguments of ``gymnasium.make`` and the published budget.
FIELD_TASKS: dict[str, dict] = {
    "Pendulum-v1": {"env_kwargs": {}, "timesteps": 500_000},
    "LunarLander-v3": {"env_kwargs": {"continuous": True}, "timesteps": 500_000},
    "Reacher-v5": {"env_kwargs": {}, "timesteps": 500_000},
    "Hopper-v5": {"env_kwargs": {}, "timesteps": 1_000_000},
    "Walker2d-v5": {"env_kwargs": {}, "timesteps": 1_000_000},
    "Ant-v5": {"env_kwargs": {}, "timesteps": 1_000_000},
}
#: The regularisers' published PPO weights per task (ASAP's appendix; shared/SMOOTHING_BENCHMARKS.md):
#: CAPS (lambda_T, lambda_S), Grad-CAPS lambda_T, ASAP (lambda_T, lambda_S, lambda_P), L2C2
#: (lambda_U, lambda_D).
FIELD_WEIGHTS: dict[str, dict[str, Any]] = {
    "Pendulum-v1": {
        "ppo_caps": (0.01, 0.05),
        "ppo_gradcaps": 0.01,
        "ppo_asap": (0.005, 0.03, 2.0),
        "ppo_l2c2": (1.0, 0.01),
    },
    "LunarLander-v3": {
        "ppo_caps": (0.001, 0.005),
        "ppo_gradcaps": 0.001,
        "ppo_asap": (0.005, 0.03, 2.0),
        "ppo_l2c2": (0.1, 0.001),
    },
    "Reacher-v5": {
        "ppo_caps": (0.1, 0.5),
        "ppo_gradcaps": 0.1,
        "ppo_asap": (0.1, 0.1, 2.0),
        "ppo_l2c2": (10.0, 0.1),
    },
    "Hopper-v5": {
        "ppo_caps": (0.1, 0.5),
        "ppo_gradcaps": 0.1,
        "ppo_asap": (0.07, 0.3, 2.0),
        "ppo_l2c2": (10.0, 0.1),
    },
    "Walker2d-v5": {
        "ppo_caps": (0.1, 0.5),
        "ppo_gradcaps": 0.1,
        "ppo_asap": (0.05, 0.3, 2.0),
        "ppo_l2c2": (10.0, 0.1),
    },
    "Ant-v5": {
        "ppo_caps": (0.1, 0.5),
        "ppo_gradcaps": 0.1,
        "ppo_asap": (0.05, 0.3, 2.0),
        "ppo_l2c2": (10.0, 0.1),
    },
}
#: CAPS's spatial sigma on every observation value (ASAP's setting).
FIELD_CAPS_SIGMA = 0.2
#: L2C2's sigma and value-term beta (ASAP's settings for every task).
FIELD_L2C2 = {"sigma": 1.0, "beta": 0.1}
#: The smoother's beta inside a filter-aware policy's training env (the middle of the deployment
#: betas 0.85 / 0.5 / 0.3 / 0.15; deployed at the same beta).
FIELD_FILTER_BETA = 0.5
#: The training methods on a Gymnasium task: the field's PPO base and the regularisers at their
#: per-task weights (:data:`FIELD_WEIGHTS`), every loss averaged over the action axes as the
#: field's code writes it (0.5 MSE).
FIELD_METHODS: dict[str, dict] = {
    "ppo": {},
    "ppo_caps": {"per_task": True},
    "ppo_gradcaps": {"per_task": True},
    "ppo_asap": {"per_task": True},
    "ppo_l2c2": {"per_task": True},
    # filter-aware: the suppressor's smoother inside the env, its applied command observed
    "ppo_filtered": {"env_filter_beta": FIELD_FILTER_BETA},
    # autoregressive exploration noise: AR(3), alpha 0.5, as ARP's MuJoCo example
    "ppo_arp": {"exploration": "ar", "ar_order": 3, "ar_alpha": 0.5},
}


def _field_term(method: str, weights: Any) -> dict[str, Any]:
    """The ``smoothing`` entry of ``method`` at its published ``weights``."""
    if method == "ppo_caps":
        lt, ls = weights
        return {"kind": "caps", "lambda_t": lt, "lambda_s": ls, "sigma": FIELD_CAPS_SIGMA}
    if method == "ppo_asap":
        lt, ls, lp = weights
        return {"kind": "asap", "lambda_t": lt, "lambda_s": ls, "lambda_p": lp}
    if method == "ppo_l2c2":
        lu, ld = weights
        return {"kind": "l2c2", "lambda_u": lu, "lambda_d": ld, **FIELD_L2C2}
    return {"kind": "gradcaps", "weight": weights}


#: Environment steps on a task outside :data:`FIELD_TASKS` when --timesteps is not given.
FIELD_DEFAULT_TIMESTEPS = 1_000_000


def field_hyperparams(method: str, env_id: str) -> dict:
    """The full hyperparameters of ``method`` on the Gymnasium task ``env_id``.

    >>> field_hyperparams("ppo", "Hopper-v5")["n_steps"]
    2048
    >>> field_hyperparams("ppo_caps", "Hopper-v5")["smoothing"]["lambda_s"]
    0.5
    """
    if method not in FIELD_METHODS:
        raise ValueError(
            f"training method {method!r} has no Gymnasium-task recipe yet; expected one of "
            f"{', '.join(FIELD_METHODS)}"
        )
    hp: dict[str, Any] = {**FIELD_PPO, "method": method, "env_id": env_id}
    hp.update({k: v for k, v in FIELD_METHODS[method].items() if k != "per_task"})
    if hp.get("exploration") == "ar":
        from policy_training.ar_noise import ar_coefficients, ar_sigma_z

        # the Gaussian's std is the conditional one (marginal std x sigma_Z): the marginal starts at
        # 1, as log_std_init 0 starts every other method
        sigma_z = ar_sigma_z(ar_coefficients(hp["ar_order"], hp["ar_alpha"]))
        hp["log_std_init"] = round(float(np.log(sigma_z)), 12)
    if FIELD_METHODS[method].get("per_task"):
        weights = FIELD_WEIGHTS.get(env_id, {}).get(method)
        if weights is None:
            raise ValueError(
                f"training method {method!r} has no published weight for {env_id!r}; tasks with one: "
                f"{', '.join(FIELD_WEIGHTS)}"
            )
        hp["smoothing"] = {**_field_term(method, weights), "reduce": "mean"}
    return hp


def field_timesteps(env_id: str) -> int:
    """The published budget of ``env_id`` (:data:`FIELD_DEFAULT_TIMESTEPS` for other tasks)."""
    return int(FIELD_TASKS.get(env_id, {}).get("timesteps", FIELD_DEFAULT_TIMESTEPS))


def field_env_kwargs(env_id: str) -> dict:
    """The ``gymnasium.make`` keyword arguments the field uses for ``env_id`` (continuous
    LunarLander); {} for other tasks."""
    return dict(FIELD_TASKS.get(env_id, {}).get("env_kwargs", {}))
