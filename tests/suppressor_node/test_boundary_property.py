"""Issue 32, must show: random settings and random finite, non-finite and wrong-length commands
into the suppressor node (its own callback, in-process) and into the Gymnasium wrapper give the
same output stream, and no non-finite value ever leaves either."""

import json

import gymnasium as gym
import numpy as np
import pytest
from in_process import Captured, in_process
from std_msgs.msg import Float64MultiArray

from planar_quad_eval.graph.launcher import domain_lease
from suppressor_node.gym_wrapper import SuppressorWrapper
from suppressor_node.node import SuppressorNode

CASES = 24
STEPS = 150


class _Sink(gym.Env):
    """Records the actions it is given."""

    observation_space = gym.spaces.Box(-1, 1, shape=(1,))

    def __init__(self, dim: int) -> None:
        self.action_space = gym.spaces.Box(-1, 1, shape=(dim,))
        self.got: list[np.ndarray] = []

    def reset(self, *, seed=None, options=None):
        return np.zeros(1, dtype=np.float32), {}

    def step(self, action):
        self.got.append(np.array(action, dtype=float))
        return np.zeros(1, dtype=np.float32), 0.0, False, False, {}


def _settings(rng: np.random.Generator) -> dict:
    s: dict = {
        "mode": str(rng.choice(["command", "injection"])),
        "noise_kind": str(rng.choice(["none", "white", "ou"])),
        "noise_std": float(rng.choice([0.0, 0.1, 2.0, 1e6])),  # 1e6: draws that overflow the filter
        "noise_correlation": float(rng.uniform(0, 0.95)),
        "seed": int(rng.integers(0, 2**32 - 1)),
        "safe_command": [float(v) for v in rng.normal(size=2)],
    }
    if rng.random() < 0.5:
        s["beta"] = float(rng.uniform(0.01, 1.0))
    else:
        chain = [{"type": "smoother", "beta": float(rng.uniform(0.05, 1))}]
        if rng.random() < 0.5:
            chain.append({"type": "lowpass", "cutoff_hz": float(rng.uniform(0.5, 20))})
        if rng.random() < 0.5:
            chain.append({"type": "rate_limit", "max_increase": 5.0, "max_decrease": 5.0})
        s["filter_chain"] = json.dumps(chain)
    return s


def _actions(rng: np.random.Generator) -> list[list[float]]:
    out = []
    for _ in range(STEPS):
        r = rng.random()
        if r < 0.08:
            a = [float(rng.choice([np.nan, np.inf, -np.inf])), float(rng.normal())]
        elif r < 0.12:
            a = list(map(float, rng.normal(size=int(rng.choice([1, 3])))))
        elif r < 0.15:
            a = [float(v) for v in rng.normal(scale=1e300, size=2)]  # finite, overflows a smoother
        else:
            a = [float(v) for v in rng.normal(size=2)]
        out.append(a)
    return out


@pytest.mark.parametrize("case", range(CASES))
def test_the_wrapper_and_the_node_send_the_same_finite_commands(case, tmp_path):
    rng = np.random.default_rng(1000 + case)
    settings, actions = _settings(rng), _actions(rng)
    env = SuppressorWrapper(_Sink(2), **settings)
    env.reset()
    for a in actions:
        env.step(np.array(a))
    wrapped = np.array(env.unwrapped.got)
    params = {**settings, "message_type": "float64_multi_array", "action_dim": 2, "publish_status": False}
    with domain_lease() as domain, in_process(SuppressorNode, params, domain, tmp_path) as node:
        out = Captured("quad/cmd")
        node.channel.pub = out
        for a in actions:
            node.channel._on_raw(Float64MultiArray(data=a))
        sent = np.array([m.data for m in out.sent])
        rejected = node.channel.rejected
    assert np.all(np.isfinite(sent)) and np.all(np.isfinite(wrapped))
    assert sent.shape == (STEPS, 2)
    assert np.array_equal(sent, wrapped), np.flatnonzero(np.any(sent != wrapped, axis=1))[:5]
    assert env.rejected == rejected > 0
