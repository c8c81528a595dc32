"""Metric formulas of paper Sec. II-A on cases with known values."""

import numpy as np
import pytest

from analyzer_node import metrics


def test_covariance_excludes_x0_and_uses_1_over_t():
    states = np.zeros((1, 5, 2))
    states[0, 0] = [100.0, 100.0]  # x_0 must not count
    states[0, 1:, 0] = [1.0, -1.0, 1.0, -1.0]
    sigma = metrics.empirical_state_covariance(states)
    assert np.allclose(sigma[0], [[1.0, 0.0], [0.0, 0.0]])
    assert np.allclose(metrics.trace_state_covariance(states), [1.0])


def test_trace_equals_the_trace_of_the_covariance_matrix():
    states = np.random.default_rng(0).normal(size=(7, 41, 6)) * [1, 10, 0.1, 3, 3, 30]
    want = np.trace(metrics.empirical_state_covariance(states), axis1=1, axis2=2)
    np.testing.assert_allclose(metrics.trace_state_covariance(states), want, rtol=1e-13, atol=0)


def test_peak_norm_and_action_variance():
    states = np.zeros((2, 3, 2))
    states[0, 2] = [3.0, 4.0]
    states[1, 0] = [9.0, 9.0]  # x_0 excluded
    assert np.allclose(metrics.peak_state_norm(states), [5.0, 0.0])
    u = np.stack([np.array([[1.0, 0.0], [-1.0, 0.0]]), np.array([[2.0, 2.0], [2.0, 2.0]])])
    assert np.allclose(metrics.action_variance(u), [0.5, 0.0])
    assert metrics.reduction_pct(4.0, 1.0) == 75.0


def test_rms_figures_are_the_root_mean_square_over_t_1_to_T():
    x = np.zeros((1, 3, 6))
    x[0, 0] = 100.0  # x_0 is excluded
    x[0, 1] = [3.0, 4.0, 0.5, 0, 0, 0]
    x[0, 2] = [0.0, 0.0, -0.5, 2.0, 0, 0]
    assert metrics.state_rms(x)[0] == pytest.approx(np.sqrt((9 + 16 + 0.25 + 0.25 + 4) / 2))
    assert metrics.state_rms(x, metrics.POSITION)[0] == pytest.approx(np.sqrt(25 / 2))
    assert metrics.state_rms(x, (metrics.PITCH,))[0] == pytest.approx(0.5)
    u = np.array([[[1.0, -1.0], [3.0, 3.0]]])
    assert metrics.control_rms(u)[0] == pytest.approx(np.sqrt(20 / 4))
    out = metrics.block_metrics(x, u, None)
    assert set(out) == set(metrics.METRICS)


def test_ensemble_readings_are_across_rollouts():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(50, 4, 2))
    assert metrics.ensemble_trace_state_covariance(x) == pytest.approx(np.trace(np.cov(x[:, -1].T)))
    u = rng.normal(size=(50, 7, 2))
    assert metrics.ensemble_action_variance(u) == pytest.approx(np.mean(u.var(axis=0, ddof=1)))


def test_smoothness_figures_on_signals_with_known_values():
    t = 64
    const = np.ones((1, t, 2))
    assert metrics.du_rms(const)[0] == 0 and metrics.du_rms(const, 2)[0] == 0
    assert metrics.caps_smoothness(const)[0] == pytest.approx(0.0, abs=1e-15)  # all at f = 0
    k = np.arange(t)
    tone = np.stack([np.cos(2 * np.pi * 8 * k / t), np.zeros(t)], axis=1)[None]
    n = t // 2
    # one component of amplitude 1 at bin 8 on channel 0, nothing on channel 1
    assert metrics.caps_smoothness(tone)[0] == pytest.approx((2 / (n * t) * 8 * 1.0) / 2)
    alt = np.stack([(-1.0) ** k, np.zeros(t)], axis=1)[None]
    assert metrics.du_rms(alt)[0] == pytest.approx(np.sqrt(4 / 2)) and metrics.du_rms(alt, 2)[
        0
    ] == pytest.approx(np.sqrt(16 / 2))
    x = np.zeros((1, 3, 6))
    x[0, 1:, 0] = 1.0
    u = np.ones((1, 2, 2))
    assert metrics.tracking_cost(x, u)[0] == pytest.approx(10.0 + 2.0)


@pytest.mark.parametrize(("a", "k", "n"), [(1.0, 20, 80), (0.3, 7, 80), (2.0, 1, 81), (1.0, 39, 80)])
def test_caps_smoothness_against_its_closed_form(a, k, n):
    """CAPS's definition (first floor(N/2) bins, M_k = 2|X_k|/N): A cos(2 pi k t / N) gives
    4 A k / N^2, a constant 0; the Nyquist-inclusive variant agrees without a Nyquist part."""
    t = np.arange(n)
    u = np.stack([a * np.cos(2 * np.pi * k * t / n), np.full(n, 0.7)], axis=1)[None]
    # channel 0 the tone, channel 1 a constant (0): averaged over the two channels. The closed
    # form 4 A k / N^2 is 2 A k / (floor(N/2) N) at an even N; at an odd N the latter holds
    closed = 4 * a * k / n**2 if n % 2 == 0 else 2 * a * k / ((n // 2) * n)
    assert metrics.caps_smoothness(u)[0] == pytest.approx(closed / 2, rel=1e-12)
    assert metrics.caps_smoothness_nyquist(u)[0] == pytest.approx(metrics.caps_smoothness(u)[0], rel=1e-12)
    assert metrics.caps_smoothness(np.full((1, n, 2), 3.0))[0] == pytest.approx(0.0, abs=1e-15)


def test_a_pure_alternation_scores_0_for_caps_and_a_over_n_with_the_nyquist_bin():
    t = np.arange(80)
    u = (0.5 * (-1.0) ** t)[None, :, None]
    assert metrics.caps_smoothness(u)[0] == pytest.approx(0.0, abs=1e-15)
    assert metrics.caps_smoothness_nyquist(u)[0] == pytest.approx(0.5 / 40)
    assert metrics.mean_abs_du(u)[0] == pytest.approx(1.0)
    assert metrics.mean_abs_du(u, 2)[0] == pytest.approx(2.0)


def test_policy_spatial_smoothness_of_linear_and_constant_policies():
    s = np.random.default_rng(0).normal(size=(4000, 2))
    k = np.array([[3.0, 0.0], [0.0, 0.0]])
    # d ~ N(0, diag(sigma^2)) with sigma only on axis 0: ||K d|| / ||d|| = 3 exactly
    assert metrics.policy_spatial_smoothness(lambda x: x @ k.T, s, np.array([0.1, 0.0])) == pytest.approx(3.0)
    assert metrics.policy_spatial_smoothness(lambda x: np.zeros_like(x), s, np.array([0.1, 0.2])) == 0.0
    iso = metrics.policy_spatial_smoothness(lambda x: 2.0 * x, s, np.array([0.5, 0.5]))
    assert iso == pytest.approx(2.0)


def test_episode_return_is_the_training_reward_summed():
    from policy_training.gym_env import PlanarQuadHoverEnv

    env = PlanarQuadHoverEnv(horizon=25, seed=3)
    x0, _ = env.reset()
    states, inputs, total = [env.sim.state.copy()], [], 0.0
    rng = np.random.default_rng(1)
    for _ in range(25):
        u = rng.uniform(-0.3, 0.3, size=2)
        _, r, term, trunc, _ = env.step(u)
        states.append(env.sim.state.copy())
        inputs.append(u)
        total += r
    got = metrics.episode_return(np.array(states)[None], np.array(inputs)[None], env.scenario.dt)[0]
    assert got == pytest.approx(total, rel=1e-12)


def test_block_metrics_are_the_one_metric_functions_value_for_value():
    rng = np.random.default_rng(11)
    x, u, u_pi = rng.normal(size=(5, 31, 6)), rng.normal(size=(5, 30, 2)), rng.normal(size=(5, 30, 2))
    m = metrics.block_metrics(x, u, u_pi)
    single = {
        "trace_sigma_x": metrics.trace_state_covariance(x),
        "peak_state_norm": metrics.peak_state_norm(x),
        "action_var": metrics.action_variance(u),
        "perturbation_var": metrics.action_variance(u - u_pi),
        "state_rms": metrics.state_rms(x),
        "position_rms": metrics.state_rms(x, metrics.POSITION),
        "pitch_rms": metrics.state_rms(x, (metrics.PITCH,)),
        "control_rms": metrics.control_rms(u),
        "du_rms": metrics.du_rms(u),
        "d2u_rms": metrics.du_rms(u, 2),
        "caps_smoothness": metrics.caps_smoothness(u),
        "tracking_cost": metrics.tracking_cost(x, u),
        "caps_smoothness_nyquist": metrics.caps_smoothness_nyquist(u),
        "mean_abs_du": metrics.mean_abs_du(u),
        "mean_abs_d2u": metrics.mean_abs_du(u, 2),
    }
    assert set(m) == set(single) == set(metrics.METRICS)
    for k, v in single.items():
        assert np.array_equal(m[k], v), k
    # and the time-major sums are the textbook formulas, to rounding
    xs = x[:, 1:, :]
    assert np.allclose(
        m["trace_sigma_x"], ((xs - xs.mean(axis=1, keepdims=True)) ** 2).sum(axis=(1, 2)) / 30, rtol=1e-14
    )
    assert np.allclose(m["action_var"], np.var(u, axis=1).mean(axis=1), rtol=1e-14)
