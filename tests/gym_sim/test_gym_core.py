"""gym_sim's cores: refusals at start-up naming what to fix, the episode's end and its reason,
the sensor noise's stream, the clip to the action space, the fleet's frozen slots."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import nan_env  # noqa: E402,F401  (registers NanEnv-v0)

from gym_sim.core import (  # noqa: E402
    END_ABORTED,
    END_HORIZON,
    END_TRUNCATED,
    GymEpisode,
    GymFleet,
    GymPlantConfig,
    noise_std,
)
from gym_sim.envs import describe, make_plant_env  # noqa: E402


def test_unknown_ids_and_spaces_are_refused_naming_them() -> None:
    with pytest.raises(
        ValueError, match=r"env_id 'Hoppr-v5' is not a registered Gymnasium env; close: Hopper-v5"
    ):
        make_plant_env("Hoppr-v5")
    with pytest.raises(ValueError, match=r"'CartPole-v1': its action space is Discrete\(2\)"):
        make_plant_env("CartPole-v1")
    with pytest.raises(ValueError, match="env_kwargs .* refused by Pendulum-v1"):
        make_plant_env("Pendulum-v1", {"no_such_argument": 1})


def test_a_missing_extra_names_what_to_install(monkeypatch) -> None:
    import gymnasium as gym

    def missing(*args, **kwargs):
        raise gym.error.DependencyNotInstalled(
            'MuJoCo is not installed, run `pip install "gymnasium[mujoco]"`'
        )

    monkeypatch.setattr(gym, "make", missing)
    with pytest.raises(
        ValueError, match=r'Hopper-v5.*not installed.*ros2_ws/setup.sh.*pip install "gymnasium\[mujoco\]"'
    ):
        make_plant_env("Hopper-v5")


def test_the_specs_of_the_field_tasks() -> None:
    want = {"Pendulum-v1": (3, 1, 0.05, 200), "Hopper-v5": (11, 3, 0.008, 1000)}
    for env_id, (obs, act, dt, limit) in want.items():
        s = describe(make_plant_env(env_id), env_id)
        assert (s.obs_dim, s.act_dim, s.dt, s.max_episode_steps) == (obs, act, pytest.approx(dt), limit)
    lunar = describe(make_plant_env("LunarLander-v3", {"continuous": True}), "LunarLander-v3")
    assert (lunar.obs_dim, lunar.act_dim, lunar.dt) == (8, 2, pytest.approx(0.02))


def test_an_episode_ends_at_the_horizon_or_the_envs_limit() -> None:
    sim = GymEpisode(GymPlantConfig("Pendulum-v1", horizon=7), seed=1)
    sim.reset(0)
    while sim.outcome() is None:
        sim.apply(np.array([0.1]))
    assert sim.step == 7 and sim.outcome() == (1, "horizon")
    sim = GymEpisode(GymPlantConfig("Pendulum-v1"), seed=1)  # horizon 0: the env's own 200
    sim.reset(0)
    while sim.outcome() is None:
        sim.apply(np.array([0.1]))
    assert sim.step == 200 and sim.r.end == END_TRUNCATED and sim.outcome() == (1, "truncated")


@pytest.mark.parametrize("what", ["observation", "reward"])
def test_nan_in_an_observation_or_a_reward_aborts_naming_it(what: str) -> None:
    sim = GymEpisode(GymPlantConfig("nan_env:NanEnv-v0", {"nan_at": 4, "what": what}), seed=0)
    sim.reset(0)
    while sim.outcome() is None:
        sim.apply(np.array([0.0]))
    status, reason = sim.outcome()
    assert sim.step == 4 and sim.r.end == END_ABORTED and status == 2
    assert (
        (f"{what} " in reason or f"{what} became" in reason)
        and "nan" in reason.lower()
        and "step 4" in reason
    )


def test_commands_of_the_wrong_length_or_not_finite_are_refused() -> None:
    sim = GymEpisode(GymPlantConfig("Pendulum-v1", horizon=5), seed=0)
    sim.reset(0)
    assert (
        sim.check_command(np.zeros(2)) == "command has shape (2,), expected (1,) (the env's action dimension)"
    )
    assert "not finite" in sim.check_command(np.array([np.nan]))
    with pytest.raises(ValueError, match="shape"):
        sim.apply(np.zeros(3))


def test_the_command_is_clipped_to_the_action_space_as_the_env_applies_it() -> None:
    cfg = GymPlantConfig("Pendulum-v1", horizon=3)
    a, b = GymEpisode(cfg, seed=2), GymEpisode(cfg, seed=2)
    a.reset(0), b.reset(0)
    assert np.array_equal(a.apply(np.array([5.0])), b.apply(np.array([2.0])))
    assert a.r.clipped == 1 and b.r.clipped == 0


def test_sensor_noise_is_seeded_per_episode_and_kept_apart() -> None:
    cfg = GymPlantConfig("Pendulum-v1", horizon=10, obs_noise_std=[0.1, 0.0, 0.5])
    a, b = GymEpisode(cfg, seed=3), GymEpisode(cfg, seed=3)
    oa, ob = a.reset(4), b.reset(4)
    assert np.array_equal(oa, ob) and not np.array_equal(oa, a.r.true_obs)
    assert a.r.noise[1] == 0.0 and np.array_equal(oa, a.r.true_obs + a.r.noise)
    clean = GymEpisode(GymPlantConfig("Pendulum-v1", horizon=10), seed=3)
    assert np.array_equal(clean.reset(4), a.r.true_obs)  # the noise never reaches the env
    with pytest.raises(ValueError, match=r"obs_noise_std=\[0.1, 0.2\]: expected one finite value >= 0 or 3"):
        noise_std([0.1, 0.2], 3)


def test_a_fleet_slot_equals_its_rollout_alone_and_freezes_at_its_end() -> None:
    cfg = GymPlantConfig("nan_env:NanEnv-v0", {"nan_at": 3}, horizon=6)
    fleet = GymFleet(cfg)
    fleet.reset([(0, 0), (0, 1)])
    alone = GymEpisode(GymPlantConfig("nan_env:NanEnv-v0", {"nan_at": 3}, horizon=6), seed=0)
    o1 = alone.reset(1)
    assert np.array_equal(fleet.observations()[1], o1)
    u = np.array([[0.1], [0.2]])
    while not fleet.done:
        fleet.apply(u)
    assert fleet.outcome(0)[0] == 2 and fleet.steps_completed(0) == 3
    assert fleet.rs[1].end == END_ABORTED  # both hit the NaN at step 3
    cfg = GymPlantConfig("Pendulum-v1", horizon=4)
    fleet = GymFleet(cfg)
    fleet.reset([(1, 0)])
    while not fleet.done:
        fleet.apply(np.zeros((1, 1)))
    assert fleet.rs[0].end == END_HORIZON and fleet.outcome(0) == (1, "horizon")
