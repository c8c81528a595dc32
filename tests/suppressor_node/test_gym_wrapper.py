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
    from policy_training.gym_env import ObservedCommand, PlanarQuadHoverEnv

    env = ObservedCommand(SuppressorWrapper(PlanarQuadHoverEnv(horizon=10, seed=3), beta=0.3))
    obs, _ = env.reset()
    assert obs.shape == (8,) and np.all(obs[6:] == 0)  # no command yet: hover
    obs, *_ = env.step(np.array([0.5, -0.5]))
    assert np.allclose(obs[6:], [0.5, -0.5])  # the filter starts from its first input
    obs, *_ = env.step(np.array([0.0, 0.0]))
    assert np.allclose(obs[6:], [0.35, -0.35], atol=1e-7)


@pytest.mark.parametrize(
    ("params", "expected"),
    [  # issue 32 item 9: each was accepted (or failed without the parameter's name)
        ({"noise_std": 1e308}, r"noise_std=1e\+308 refused: expected a value in \[0.0, 1000000.0\]"),
        ({"seed": 2**40}, r"seed=1099511627776 refused: expected an integer in \[0, 4294967295\]"),
        ({"seed": 1.7}, r"seed=1.7 refused: expected an integer, got a floating-point number"),
        ({"beta": "high"}, r"beta='high' refused: expected a floating-point number, got a string"),
        ({"beta": 0.5, "filter_chain": "[{type: clamp, min: -1, max: 1}]"}, "refused together"),
        ({"safe_command": [1.0]}, r"safe_command=\[1.0\] refused: expected 2 values"),
    ],
)
def test_the_wrapper_refuses_what_the_node_refuses_naming_the_parameter(params, expected):
    with pytest.raises(ValueError, match=expected):
        SuppressorWrapper(Recorder(), **params)


def test_a_non_finite_or_wrong_length_action_is_refused_and_never_poisons_the_filter(caplog):
    """A NaN action made u_app [1.0, nan], then nan for the rest of the episode."""
    env = SuppressorWrapper(Recorder(), beta=0.5)
    env.reset()
    env.step(np.array([1.0, 0.0]))
    for bad in ([np.nan, 0.0], [np.inf, 1.0], [1.0, 2.0, 3.0]):
        env.step(np.array(bad))
        assert np.array_equal(env.unwrapped.got[-1], [1.0, 0.0])  # the last valid applied command
    env.step(np.array([0.0, 0.0]))
    assert np.array_equal(env.unwrapped.got[-1], [0.5, 0.0])  # the filter went on from [1, 0]
    assert env.rejected == 3 and sum("refused action" in r.message for r in caplog.records) == 1
    env.reset()
    env.step(np.array([np.nan, np.nan]))
    assert np.array_equal(env.unwrapped.got[-1], [0.0, 0.0])  # nothing valid yet: safe_command
