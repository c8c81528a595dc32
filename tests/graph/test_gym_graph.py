"""A Gymnasium env as the graph's plant: gym_sim with the policy node, the suppressor and the
recorder, lockstep and fleet; every run equal to the in-process reference (largest difference 0)."""

from __future__ import annotations

import pytest
from gym_policies import sb3_policy

from planar_quad_eval.graph.gym_reference import gym_differences, gym_reference_rollouts
from planar_quad_eval.graph.run import run_graph
from planar_quad_eval.graph.spec import GraphRunSpec

pytestmark = pytest.mark.graph

CASES = [
    # env, env_kwargs, horizon, fleet_size, suppressor, sensor noise
    ("Pendulum-v1", {}, 40, 0, {"beta": 0.5}, None),
    ("Pendulum-v1", {}, 40, 4, {"beta": 0.3, "noise_kind": "white", "noise_std": 0.1}, [0.05]),
    ("Hopper-v5", {}, 60, 0, None, None),
    ("Hopper-v5", {}, 60, 3, {"beta": 0.5, "noise_kind": "white", "noise_std": 0.05}, [0.01]),
    ("LunarLander-v3", {"continuous": True}, 50, 3, {"beta": 0.7}, None),
]


@pytest.mark.parametrize(
    "env_id, env_kwargs, horizon, fleet_size, suppressor, obs_noise",
    CASES,
    ids=[
        "pendulum-lockstep",
        "pendulum-fleet-noise",
        "hopper-lockstep-bare",
        "hopper-fleet-noise",
        "lunar-fleet",
    ],
)
def test_gym_graph_equals_reference(tmp_path, env_id, env_kwargs, horizon, fleet_size, suppressor, obs_noise):
    files = sb3_policy(env_id, tmp_path / "policy", env_kwargs)
    spec = GraphRunSpec(
        env_id=env_id,
        env_kwargs=env_kwargs,
        seeds=[3, 4] if fleet_size else None,
        seed=3,
        n_episodes=3,
        horizon=horizon,
        fleet_size=fleet_size,
        policy_params={"policy": "sb3", "policy_file": str(files["sb3"])},
        suppressor=suppressor,
        sim_params={"obs_noise_std": obs_noise} if obs_noise else {},
        condition="gym",
    )
    result = run_graph(spec, tmp_path / "run", timeout=180)
    assert result.ok, (result.exit_codes, result.problems, result.logs)
    ref = gym_reference_rollouts(spec)
    assert len(ref) == len(spec.rollouts())
    diff = gym_differences(result.bag, ref)
    assert diff == dict.fromkeys(diff, 0.0), diff
    assert all(r.status == "completed" for r in ref)
