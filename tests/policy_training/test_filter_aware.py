"""Filter-aware training on a Gymnasium task (``ppo_filtered``): the training env's observation is
the plant's with ``observe_command`` (the env's observation, then the applied command), the
trained policy declares it, and it runs through the graph behind its smoother equal to the
reference."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gym_sim.core import GymPlantConfig
from gym_sim.envs import make_plant_env
from planar_quad_common.seeding import reset_seed
from policy_training.gym_env import filter_aware_env
from policy_training.method_table import FIELD_FILTER_BETA, field_hyperparams
from suppressor_node.core import Suppressor, config_from_params


@pytest.mark.parametrize("env_id", ["Pendulum-v1", "Hopper-v5"])
def test_the_training_env_observes_what_the_plant_publishes(env_id):
    """The same actions through the training env and through the suppressor's core then the plant
    core: the same observations, rewards and applied commands, step for step."""
    beta = 0.5
    train = filter_aware_env(make_plant_env(env_id, {}), beta)
    rollout = GymPlantConfig(env_id, observe_command=True).rollout()
    sup = Suppressor(config_from_params({"beta": beta}, dim=rollout.spec.act_dim))
    sup.reset(0)
    o_train, _ = train.reset(seed=reset_seed(7, 0))
    o_plant = rollout.reset(7, 0)
    rng = np.random.default_rng(1)
    span = rollout.spec.act_dim
    assert np.array_equal(o_train, o_plant) and np.all(o_plant[-span:] == 0)
    for _ in range(40):
        a = 1.5 * rng.standard_normal(span)  # beyond the bounds now and then: the clip is observed
        o_train, r_train, term, trunc, _ = train.step(a)
        o_plant = rollout.apply(sup.step(a).u_app)
        assert np.array_equal(o_train, o_plant) and r_train == rollout.reward
        assert np.array_equal(o_plant[-span:], rollout.last_applied)
        if term or trunc:
            break
    assert train.observation_space.shape == (rollout.spec.obs_dim + span,)


def test_the_filter_aware_recipe_and_its_config(tmp_path):
    from policy_training.train import main as train

    hp = field_hyperparams("ppo_filtered", "Pendulum-v1")
    assert hp["env_filter_beta"] == FIELD_FILTER_BETA and hp["n_steps"] == 2048 and "smoothing" not in hp
    out = tmp_path / "filtered"
    argv = [
        "--env",
        "Pendulum-v1",
        "--method",
        "ppo_filtered",
        "--timesteps",
        "2048",
        "--out",
        str(out),
        "--quiet",
    ]
    assert train(argv) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["policy_params"]["observe_command"] is True and config["sim_params"] == {
        "observe_command": True
    }
    assert config["deployment"] == {"condition": f"smoother_{FIELD_FILTER_BETA:g}", "beta": FIELD_FILTER_BETA}
    assert config["obs_dim"] == 3  # the env's; the policy takes 3 + 1
    from policy_node.gym_node import gym_policy_from_params

    params = {**config["policy_params"], "policy_file": str(out / "policy.zip"), "env_id": "Pendulum-v1"}
    policy = gym_policy_from_params(params)
    assert policy.obs_dim == 4
    with pytest.raises(ValueError, match="takes observations of 4 values; the env of Pendulum-v1 observes 3"):
        gym_policy_from_params({**params, "observe_command": False})
