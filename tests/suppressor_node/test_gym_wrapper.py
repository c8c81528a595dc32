"""The suppressor as a Gymnasium ActionWrapper (suppressor_node.gym_wrapper), without ROS."""

import json

import gymnasium as gym
import numpy as np
import pytest

from suppressor_node.core import Suppressor, config_from_params
from suppressor_node.gym_wrapper import SuppressorWrapper


class Recorder(gym.Env):
    """An env that records the actions it is given (1-D Box of 2)."""

    observation_space = gym.spaces.Box(-1, 1, shape=(1,))
    action_space = gym.spaces.Box(-1, 1, shape=(2,))

    def __init__(self):
        self.got = []

    def reset(self, *, seed=None, options=None):
        return np.zeros(1, dtype=np.float32), {}

    def step(self, action):
        self.got.append(np.array(action, dtype=float))
        return np.zeros(1, dtype=np.float32), 0.0, False, False, {}


PARAMS = {
    "beta": 1.0,
    "mode": "command",
    "noise_kind": "white",
    "noise_std": 0.2,
    "seed": 7,
    "filter_chain": json.dumps(
        [
            {"type": "lowpass", "cutoff_hz": 3.0},
            {"type": "rate_limit", "max_increase": 4.0, "max_decrease": 4.0},
        ]
    ),
}


def test_the_env_receives_what_the_suppressor_core_gives_episode_by_episode():
    env = SuppressorWrapper(Recorder(), **PARAMS)
    core = Suppressor(config_from_params(PARAMS))
    rng = np.random.default_rng(0)
    for episode in range(3):
        env.reset()
        core.reset(episode)
        for step in range(30):
            a = rng.uniform(-1, 1, 2)
            env.step(a)
            want = core.step(a, step)
            assert np.array_equal(env.unwrapped.got[-1], want.u_app)
            assert np.array_equal(env.last.eta, want.eta) and np.array_equal(env.last.u_pi, a)
    assert env.episode == 2


def test_beta_smoother_and_injection_mode():
    env = SuppressorWrapper(Recorder(), beta=0.3)
    env.reset()
    env.step(np.array([1.0, 0.0]))
    env.step(np.array([0.0, 0.0]))
    assert np.allclose(env.unwrapped.got, [[1.0, 0.0], [0.7, 0.0]])  # u_app_0 = u_raw_0, then the Eq.
    inj = SuppressorWrapper(Recorder(), beta=0.3, mode="injection", noise_kind="white", noise_std=0.0)
    inj.reset()
    inj.step(np.array([1.0, 0.0]))
    inj.step(np.array([0.0, 0.0]))
    assert np.allclose(inj.unwrapped.got, [[1.0, 0.0], [0.0, 0.0]])  # the policy's path untouched


def test_bad_parameters_and_spaces_are_refused_by_name():
    with pytest.raises(ValueError, match="watchdog_timeout unknown"):
        SuppressorWrapper(Recorder(), watchdog_timeout=1.0)
    with pytest.raises(ValueError, match="beta"):
        SuppressorWrapper(Recorder(), beta=1.5)
    with pytest.raises(ValueError, match="stage 0"):
        SuppressorWrapper(Recorder(), filter_chain="[{type: lowpass, cutoff_hz: 40}]")

    class Discrete(Recorder):
        action_space = gym.spaces.Discrete(3)

    with pytest.raises(ValueError, match="1-D Box"):
        SuppressorWrapper(Discrete())


def test_it_wraps_a_gymnasium_env_and_the_ppo_filtered_observation_reads_it():
    from policy_node.gym_env import ObservedCommand, PlanarQuadHoverEnv

    env = ObservedCommand(SuppressorWrapper(PlanarQuadHoverEnv(horizon=10, seed=3), beta=0.3))
    obs, _ = env.reset()
    assert obs.shape == (8,) and np.all(obs[6:] == 0)  # no command yet: hover
    obs, *_ = env.step(np.array([0.5, -0.5]))
    assert np.allclose(obs[6:], [0.5, -0.5])  # the filter starts from its first input
    obs, *_ = env.step(np.array([0.0, 0.0]))
    assert np.allclose(obs[6:], [0.35, -0.35], atol=1e-7)
