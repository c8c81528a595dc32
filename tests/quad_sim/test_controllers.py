"""LQR baseline core: a real DLQR solution that stabilises every scenario."""

import control
import numpy as np
import pytest

from quad_sim.controllers import DEFAULT_LQR_Q, DEFAULT_LQR_R, lqr_gain, lqr_policy
from quad_sim.model import jacobians_rk4
from quad_sim.reference import run_reference
from quad_sim.scenarios import SCENARIOS


@pytest.mark.parametrize("key", list(SCENARIOS))
def test_lqr_gain_solves_the_dare_and_stabilises_the_plant(key):
    s = SCENARIOS[key]
    k = lqr_gain(s)
    a, b = jacobians_rk4(np.zeros(6), np.zeros(2), s.design, s.dt)
    q, r = np.diag(DEFAULT_LQR_Q), np.diag(DEFAULT_LQR_R)
    x = control.dare(a, b, q, r)[0]
    assert np.allclose(k, np.linalg.solve(r + b.T @ x @ b, b.T @ x @ a), atol=1e-9)
    ap, bp = jacobians_rk4(np.zeros(6), np.zeros(2), s.plant, s.dt)
    assert max(abs(np.linalg.eigvals(ap - bp @ k))) < 1.0  # true plant, design gain


@pytest.mark.parametrize("key", list(SCENARIOS))
def test_lqr_recovers_hover_from_seeded_initial_states(key):
    s = SCENARIOS[key]
    runs = run_reference(s, seed=0, n_episodes=12, horizon=400, policy=lqr_policy(s))
    assert all(r.status == "completed" for r in runs)
    final = np.array([np.linalg.norm(r.states[-1]) for r in runs])
    assert final.max() < 1e-2, final


def test_bad_weights_are_refused():
    s = SCENARIOS["nominal_hover"]
    with pytest.raises(ValueError, match="6 finite non-negative"):
        lqr_gain(s, q=[1.0] * 5)
    with pytest.raises(ValueError, match="> 0"):
        lqr_gain(s, r=[0.0, 1.0])
