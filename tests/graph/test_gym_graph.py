"""A Gymnasium env as the graph's plant: gym_sim with the policy node, the suppressor and the
recorder, lockstep and fleet; every run equal to the in-process reference (largest difference 0)."""

from __future__ import annotations

import numpy as np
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


def test_an_sb3_policy_with_vecnormalize_acts_through_the_graph_as_sb3_predicts(tmp_path):
    """PPO trained briefly on Pendulum-v1 with VecNormalize, saved as .zip + statistics: the
    graph's applied commands are SB3's own predict(deterministic=True) on the recorded
    observations (SB3 clips to the action space, as the plant does)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from analyzer_node.gym_bags import read_gym_bag
    from gym_sim.envs import make_plant_env

    venv = VecNormalize(DummyVecEnv([lambda: make_plant_env("Pendulum-v1")]), norm_obs=True, norm_reward=True)
    model = PPO("MlpPolicy", venv, seed=1, device="cpu", n_steps=256, batch_size=64, n_epochs=2)
    model.learn(1024)
    model.save(tmp_path / "policy.zip")
    venv.save(tmp_path / "vec_normalize.pkl")
    spec = GraphRunSpec(
        env_id="Pendulum-v1",
        seed=5,
        n_episodes=2,
        horizon=60,
        policy_params={
            "policy": "sb3",
            "policy_file": str(tmp_path / "policy.zip"),
            "obs_norm_file": str(tmp_path / "vec_normalize.pkl"),
        },
    )
    result = run_graph(spec, tmp_path / "run", timeout=120)
    assert result.ok, (result.exit_codes, result.logs)
    stats = VecNormalize.load(
        str(tmp_path / "vec_normalize.pkl"), DummyVecEnv([lambda: make_plant_env("Pendulum-v1")])
    )
    stats.training = False
    sb3 = PPO.load(tmp_path / "policy.zip", device="cpu")
    for ep in read_gym_bag(result.bag)[0]:
        obs = ep.observations[:-1]
        # one observation at a time, as the graph's vehicle form evaluates them (a float32 batch
        # of another size may round differently)
        want = np.array([sb3.predict(stats.normalize_obs(o[None]), deterministic=True)[0][0] for o in obs])
        assert np.array_equal(np.clip(ep.u_app, -2.0, 2.0), want.astype(float))
        assert not np.array_equal(obs, stats.normalize_obs(obs))  # the statistics did something


def test_the_smoothness_of_a_recorded_hopper_episode_is_the_formula(tmp_path):
    """ASAP's score of a recorded Hopper-v5 episode equals a direct numpy evaluation of
    ``2/T sum_{k < T/2} (k/T) |FFT(a)_k|``, mean over the axes, on the clipped applied command."""
    from analyzer_node.gym_bags import read_gym_bag
    from analyzer_node.gym_metrics import episode_metrics

    files = sb3_policy("Hopper-v5", tmp_path / "policy")
    spec = GraphRunSpec(
        env_id="Hopper-v5",
        seeds=[0],
        n_episodes=2,
        horizon=120,
        fleet_size=2,
        policy_params={"policy": "sb3", "policy_file": str(files["sb3"])},
        suppressor={"beta": 0.8, "noise_kind": "white", "noise_std": 1.0},
    )
    result = run_graph(spec, tmp_path / "run", timeout=120)
    assert result.ok, (result.exit_codes, result.logs)
    for ep in read_gym_bag(result.bag)[0]:
        a = np.clip(ep.u_app, -1.0, 1.0)
        t = len(a)
        direct = np.mean(
            [
                2.0
                / t
                * sum(
                    (k / t) * abs(np.sum(a[:, j] * np.exp(-2j * np.pi * k * np.arange(t) / t)))
                    for k in range(t // 2)
                )
                for j in range(a.shape[1])
            ]
        )
        m = episode_metrics(ep.rewards, ep.u_app, [-1.0] * 3, [1.0] * 3)
        assert m["smoothness"] == pytest.approx(direct, rel=1e-12)
        assert m["clipped_fraction"] > 0  # the noise pushes some commands past the bounds


def test_realtime_mode_runs_at_the_envs_own_period(tmp_path):
    """Realtime: the simulator ticks at the env's control period (Pendulum-v1: 0.05 s, here 10x
    faster) with a zero-order hold; the episodes complete and say their timing mode."""
    from analyzer_node.gym_bags import read_gym_bag

    files = sb3_policy("Pendulum-v1", tmp_path / "policy")
    spec = GraphRunSpec(
        env_id="Pendulum-v1",
        seed=1,
        n_episodes=2,
        horizon=30,
        timing_mode="realtime",
        policy_params={"policy": "sb3", "policy_file": str(files["sb3"])},
        suppressor={"beta": 0.5},
        sim_params={"realtime_factor": 10.0},
    )
    result = run_graph(spec, tmp_path / "run", timeout=120)
    assert result.ok, (result.exit_codes, result.logs)
    episodes, _ = read_gym_bag(result.bag)
    assert len(episodes) == 2 and all(e.status == "completed" and len(e.u_app) == 30 for e in episodes)
    assert "mode=realtime dt=0.05" in result.logs["quad_sim"]


def test_the_amplifier_of_a_gym_bag_is_identified_by_the_foreign_bag_path(tmp_path):
    """A Gymnasium plant's bag read as any robot's bag: its observations and applied commands by
    field path (``analyze --state /gym/obs:observation --command /gym/cmd:u``), the amplifier
    ``x+ = A x + B u + c`` identified from them."""
    import json

    from analyzer_node.analyze_cli import main as analyze

    files = sb3_policy("Pendulum-v1", tmp_path / "policy")
    spec = GraphRunSpec(
        env_id="Pendulum-v1",
        seed=2,
        n_episodes=4,
        horizon=100,
        policy_params={"policy": "sb3", "policy_file": str(files["sb3"])},
        suppressor={"beta": 0.7, "noise_kind": "white", "noise_std": 0.5},
    )
    result = run_graph(spec, tmp_path / "run", timeout=120)
    assert result.ok, (result.exit_codes, result.logs)
    out = tmp_path / "analysis"
    args = [str(result.bag), "--out", str(out), "--bootstrap", "50", "--no-figures"]
    args += ["--state", "/gym/obs:observation", "--command", "/gym/cmd:u", "--raw-command", "/gym/cmd_raw:u"]
    assert analyze([*args, "--episodes", "window:101"]) == 0
    bag = json.loads((out / "report.json").read_text())["bags"][0]
    assert bag["episodes"] == 4 and abs(bag["steps"] - 400) <= 4  # the windows cut the stream by count
    amp = bag["amplifier"]
    assert "error" not in amp, amp
    assert len(amp["a"]) == 3 and len(amp["a"][0]) == 3
