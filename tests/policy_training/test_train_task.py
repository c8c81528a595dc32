"""``train --env``: a Gymnasium task trained with the field's recipe, written whole (SB3 zip,
TorchScript actor, config, curve) and run by the policy node's loader; bad tasks refused before
any training; ``train_methods --env`` resumable like the quadrotor's."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gym_sim.envs import make_plant_env
from policy_node.gym_policy import GymPolicy
from policy_training.method_table import FIELD_PPO, FIELD_TASKS, field_hyperparams, field_timesteps
from policy_training.train import main as train
from policy_training.train_methods import main as train_methods


def test_a_short_training_writes_a_policy_the_node_runs(tmp_path, capsys):
    out = tmp_path / "pendulum"
    assert (
        train(["--env", "Pendulum-v1", "--timesteps", "256", "--seed", "4", "--out", str(out), "--quiet"])
        == 0
    )
    config = json.loads((out / "config.json").read_text())
    assert config["env_id"] == "Pendulum-v1" and config["seed"] == 4 and config["timesteps"] == 256
    assert config["hyperparameters"]["n_steps"] == 2048 and (config["obs_dim"], config["act_dim"]) == (3, 1)
    zipped, script = (
        GymPolicy(out / "policy.zip", "sb3", 3, 1),
        GymPolicy(out / "policy.pt", "torchscript", 3, 1),
    )
    o = make_plant_env("Pendulum-v1").reset(seed=0)[0].astype(float)
    assert np.allclose(zipped(o), script(o), atol=1e-5)  # the same actor: float32 in both
    assert (out / "learning_curve.csv").is_file() and not any(tmp_path.glob(".*partial*"))


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["--env", "CartPole-v1"], "its action space is Discrete(2)"),
        (["--env", "Hoppr-v5"], "close: Hopper-v5"),
        (["--env", "Pendulum-v1", "--method", "sac"], "has no Gymnasium-task recipe yet"),
        (["--env", "HalfCheetah-v5", "--method", "ppo_caps"], "has no published weight for 'HalfCheetah-v5'"),
        (["--env", "Pendulum-v1", "--env-kwargs", "[1]"], "expected a JSON object"),
    ],
)
def test_bad_tasks_are_refused_before_any_training(tmp_path, capsys, argv, expected):
    with pytest.raises(SystemExit) as exc:
        train([*argv, "--out", str(tmp_path / "x")])
    assert exc.value.code == 2 and expected in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_the_field_recipe_is_sb3s_defaults_and_the_published_budgets():
    assert FIELD_PPO | {"method": "ppo", "env_id": "Hopper-v5"} == field_hyperparams("ppo", "Hopper-v5")
    assert (FIELD_PPO["n_steps"], FIELD_PPO["batch_size"], FIELD_PPO["n_epochs"], FIELD_PPO["n_envs"]) == (
        2048,
        64,
        10,
        1,
    )
    assert field_timesteps("Hopper-v5") == 1_000_000 and field_timesteps("Pendulum-v1") == 500_000
    assert FIELD_TASKS["LunarLander-v3"]["env_kwargs"] == {"continuous": True}


def test_train_methods_env_skips_complete_folders_and_refuses_bad_methods(tmp_path, capsys):
    """A complete policy folder is kept (nothing trained, nothing printed); every method asked
    for is checked against the task before any training."""
    from policy_node.folders import TASK_FILES

    done = tmp_path / "ppo_s1"
    done.mkdir()
    for f in TASK_FILES:
        (done / f).write_text(json.dumps({"timesteps": 1, "wall_s": 0.0}) if f == "config.json" else "x")
    argv = [
        "--env",
        "Pendulum-v1",
        "--methods",
        "ppo",
        "--seeds",
        "1",
        "--out",
        str(tmp_path),
        "--skip-existing",
    ]
    assert train_methods(argv) == 0
    assert capsys.readouterr().out == "" and (done / "policy.zip").read_text() == "x"
    with pytest.raises(SystemExit) as exc:
        train_methods(
            ["--env", "HalfCheetah-v5", "--methods", "ppo", "ppo_caps", "--out", str(tmp_path / "y")]
        )
    assert exc.value.code == 2 and "no published weight for 'HalfCheetah-v5'" in capsys.readouterr().err


def test_the_shipped_task_policies_are_complete_and_fit_their_env():
    from policy_node.folders import TASK_FILES, field_root, incomplete

    folders = sorted(p for p in field_root().glob("*/*_s[0-9]*") if p.is_dir())
    assert folders, f"no shipped Gymnasium-task policy under {field_root()}"
    for f in folders:
        assert incomplete(f, TASK_FILES) is None, incomplete(f, TASK_FILES)
        config = json.loads((f / "config.json").read_text())
        assert config["env_id"] == f.parent.name and f.name == f"{config['method']}_s{config['seed']}"
        assert config["timesteps"] == field_timesteps(config["env_id"])
        GymPolicy(f / "policy.zip", "sb3", config["obs_dim"], config["act_dim"])


def test_the_regularisers_take_the_published_weights_per_task():
    caps = field_hyperparams("ppo_caps", "Hopper-v5")["smoothing"]
    assert caps == {"kind": "caps", "lambda_t": 0.1, "lambda_s": 0.5, "sigma": 0.2, "reduce": "mean"}
    grad = field_hyperparams("ppo_gradcaps", "Pendulum-v1")["smoothing"]
    assert grad == {"kind": "gradcaps", "weight": 0.01, "reduce": "mean"}
    assert field_hyperparams("ppo_caps", "LunarLander-v3")["smoothing"]["lambda_t"] == 0.001


def test_a_regularised_training_logs_its_terms(tmp_path):
    import torch

    from policy_training.smoothing import half_squared

    out = tmp_path / "caps"
    assert (
        train(
            [
                "--env",
                "Hopper-v5",
                "--method",
                "ppo_caps",
                "--timesteps",
                "2048",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    config = json.loads((out / "config.json").read_text())
    assert config["method"] == "ppo_caps" and config["hyperparameters"]["smoothing"]["lambda_s"] == 0.5
    terms = config["smoothing_terms"]
    assert terms["updates"] == 1 and {"temporal", "spatial", "policy_gradient_loss_abs"} <= set(
        terms["last_update"]
    )
    a, b = torch.ones(4, 3), torch.zeros(4, 3)
    assert half_squared(a, b, "mean").item() == 0.5 and half_squared(a, b).item() == 1.5  # 0.5 MSE vs the sum
