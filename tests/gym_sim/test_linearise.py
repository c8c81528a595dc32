"""gym_sim.linearise on closed forms: Pendulum's step about the upright point, its observation's
Jacobian; a MuJoCo env's state round trip; envs without a settable state are said so."""

from __future__ import annotations

import numpy as np
import pytest

from gym_sim.envs import make_plant_env
from gym_sim.linearise import observe_state, plant_jacobians, state_of


def test_pendulum_about_upright_is_its_closed_form() -> None:
    env = make_plant_env("Pendulum-v1")
    env.reset(seed=0)
    g, m, length, dt = 10.0, 1.0, 1.0, 0.05
    j = plant_jacobians(env, np.zeros(2), np.zeros(1))
    k = 3 * g / (2 * length)
    a = np.array([[1 + k * dt * dt, dt], [k * dt, 1.0]])
    b = np.array([[3 / (m * length**2) * dt * dt], [3 / (m * length**2) * dt]])
    assert np.allclose(j.a, a, atol=1e-7) and np.allclose(j.b, b, atol=1e-7)
    assert np.allclose(j.h, [[0, 0], [1, 0], [0, 1]], atol=1e-7)
    assert j.contacts == 0 and j.note == ""


def test_a_mujoco_state_is_set_and_read_back_and_contacts_are_said() -> None:
    env = make_plant_env("Hopper-v5")
    env.reset(seed=1)
    x = state_of(env)
    assert x.shape == (12,)  # qpos 6, qvel 6
    assert np.array_equal(observe_state(env, x), env.unwrapped._get_obs())
    j = plant_jacobians(env, x, np.zeros(3))
    assert j.a.shape == (12, 12) and j.b.shape == (12, 3) and j.h.shape == (11, 12)
    assert np.all(np.isfinite(j.a)) and j.contacts == 0  # it starts in the air
    for _ in range(30):  # falls onto its foot
        env.step(np.zeros(3))
    j = plant_jacobians(env, state_of(env), np.zeros(3))
    assert j.contacts > 0 and "contact" in j.note  # the linear loop holds while the foot stays


def test_an_env_without_a_settable_state_is_refused_by_name() -> None:
    env = make_plant_env("LunarLander-v3", {"continuous": True})
    env.reset(seed=0)
    with pytest.raises(ValueError, match="LunarLander exposes no settable state"):
        state_of(env)
