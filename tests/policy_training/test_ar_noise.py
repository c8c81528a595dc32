"""Autoregressive exploration (``ppo_arp``): the AR(p) coefficients and innovation std on closed
forms, the per-env histories, and the VecEnv wrapper that turns PPO's Gaussian draw into the
autoregressive one (policy_training.ar_noise, policy_training.trainers.ARExploration)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from policy_training.ar_noise import ARNoise, ar_coefficients, ar_sigma_z


def test_coefficients_and_innovation_std_on_closed_forms():
    assert ar_coefficients(3, 0.5).tolist() == [1.5, -0.75, 0.125]  # (1 - z/2)^3
    assert ar_coefficients(1, 0.8).tolist() == [0.8]
    assert ar_sigma_z(np.array([0.8])) == pytest.approx(np.sqrt(1 - 0.64))  # AR(1): sqrt(1 - phi^2)
    with pytest.raises(ValueError, match="alpha 1.0"):
        ar_coefficients(3, 1.0)


def test_the_process_is_stationary_with_a_unit_marginal_and_restarts_per_env():
    phi = ar_coefficients(3, 0.5)
    noise = ARNoise(2, 1, phi, ar_sigma_z(phi))
    rng = np.random.default_rng(0)
    xs = np.array([noise.step(rng.standard_normal((2, 1)))[:, 0] for _ in range(60_000)])[1000:]
    n_eff = len(xs) / 30  # strongly correlated: about 30 steps per independent value at alpha 0.5
    assert abs(xs[:, 0].var() - 1.0) < 5 * np.sqrt(2 / n_eff)
    assert np.corrcoef(xs[1:, 0], xs[:-1, 0])[0, 1] > 0.9  # smooth: its lag-1 correlation
    noise.restart(np.array([True, False]))
    assert np.all(noise.history[0] == 0) and np.any(noise.history[1] != 0)


class _ZeroMeanPolicy:
    """A stand-in of an SB3 policy with mean 0 and std 1 (what ARExploration reads)."""

    def __init__(self):
        import torch

        self.log_std = torch.zeros(1)

    def obs_to_tensor(self, obs):
        import torch

        return torch.as_tensor(obs, dtype=torch.float32), True


def test_the_wrapper_applies_the_autoregressive_command(monkeypatch):
    """Mean 0, std 1: the applied command follows ``u_t = sum_k phi_k u_{t-k} + a'_t`` (clipped),
    the history restarting at an episode end."""
    import torch
    from stable_baselines3.common.vec_env import DummyVecEnv

    from gym_sim.envs import make_plant_env
    from policy_training import trainers

    monkeypatch.setattr(trainers, "mean_action", lambda policy, obs: torch.zeros(obs.shape[0], 1))
    applied: list[np.ndarray] = []
    venv = DummyVecEnv([lambda: make_plant_env("Pendulum-v1", {})])
    real = venv.step_async
    venv.step_async = lambda u: (applied.append(np.array(u)), real(u))[1]
    phi = ar_coefficients(3, 0.5)
    wrapper = trainers.ARExploration(venv, phi, ar_sigma_z(phi))
    wrapper.attach(_ZeroMeanPolicy())
    assert wrapper.action_space.high[0] == pytest.approx(200.0)  # 100x Pendulum's range: SB3 never clips
    wrapper.reset()
    draws = np.random.default_rng(3).normal(scale=0.3, size=(30, 1, 1))
    for a in draws:
        wrapper.step(a)
    u = [d[0, 0] for d in draws]
    expected = []
    for t in range(30):
        expected.append(sum(phi[k] * expected[t - 1 - k] for k in range(3) if t - 1 - k >= 0) + u[t])
    assert np.allclose([x[0, 0] for x in applied], np.clip(expected, -2, 2))


def test_a_short_arp_training_runs_and_records_its_noise(tmp_path):
    from policy_training.train import main as train

    out = tmp_path / "arp"
    argv = [
        "--env",
        "Pendulum-v1",
        "--method",
        "ppo_arp",
        "--timesteps",
        "2048",
        "--out",
        str(out),
        "--quiet",
    ]
    assert train(argv) == 0
    hp = json.loads((out / "config.json").read_text())["hyperparameters"]
    assert (hp["exploration"], hp["ar_order"], hp["ar_alpha"]) == ("ar", 3, 0.5)
    assert hp["log_std_init"] == pytest.approx(np.log(ar_sigma_z(ar_coefficients(3, 0.5))))
