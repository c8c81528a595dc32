"""Structure metrics on closed-form cases; Lyapunov predictions against long Monte Carlo."""

import numpy as np
import pytest

from analyzer_node.loop.structure import (
    eigvec_condition,
    filtered_noise_system,
    kreiss_constant,
    lyapunov_covariance,
    peak_gain,
    predicted_state_covariance,
)


def _brute_sup(a, k_max):
    p, best = np.eye(a.shape[0]), 1.0
    for _ in range(k_max):
        p = a @ p
        best = max(best, np.linalg.norm(p, 2))
    return best


def test_normal_matrix_peaks_at_k0_with_kreiss_one():
    q, _ = np.linalg.qr(np.random.default_rng(0).normal(size=(4, 4)))
    a = q @ np.diag([0.9, -0.5, 0.3, 0.7]) @ q.T  # symmetric: normal
    g = peak_gain(a)
    assert g.value == 1.0 and g.k_peak == 0
    assert eigvec_condition(a) == pytest.approx(1.0, abs=1e-9)
    assert kreiss_constant(a).constant == pytest.approx(1.0, abs=2e-3)


@pytest.mark.parametrize("lam, c", [(0.9, 1.0), (0.95, 5.0), (0.5, 20.0)])
def test_jordan_like_2x2_matches_the_closed_form(lam, c):
    a = np.array([[lam, c], [0.0, lam]])
    # A^k = [[l^k, k c l^(k-1)], [0, l^k]]: its 2-norm in closed form, maximised over k
    ks = np.arange(0, 2000)
    s = lam**ks
    t = ks * c * lam ** np.maximum(ks - 1, 0)
    norms = np.sqrt((2 * s * s + t * t + np.abs(t) * np.sqrt(t * t + 4 * s * s)) / 2)
    g = peak_gain(a)
    assert g.value == pytest.approx(norms.max(), rel=1e-12)
    assert g.k_peak == int(np.argmax(norms))
    assert g.certified_at >= g.k_peak and g.bound_constant * g.bound_rate**g.certified_at <= g.value
    k = kreiss_constant(a)
    assert k.lower <= g.value * (1 + 1e-9) and g.value <= k.upper
    assert eigvec_condition(a) > 1e8  # defective: eigenvectors (numerically) parallel


@pytest.mark.parametrize("alpha", [0.0, 1.0, 3.0, 10.0])
def test_shear_family_keeps_the_spectrum_and_grows_the_gain(alpha):
    lam = np.diag([0.93, 0.9, -0.6])
    s = np.array([[1.0, alpha, alpha**2 / 2], [0.0, 1.0, alpha], [0.0, 0.0, 1.0]])
    a = s @ lam @ np.linalg.inv(s)
    assert np.allclose(np.sort(np.linalg.eigvals(a).real), [-0.6, 0.9, 0.93])
    g = peak_gain(a)
    assert g.value == pytest.approx(_brute_sup(a, 5000), rel=1e-12)
    k = kreiss_constant(a)
    assert k.lower <= g.value * (1 + 1e-9) <= k.upper * (1 + 1e-9)


def test_unstable_matrix_is_refused():
    with pytest.raises(ValueError, match=r"spectral radius 1.01 >= 1"):
        peak_gain(np.diag([1.01, 0.2]))


def _mc_cov(a, g, w_std, n_steps, rng, filt_beta=None):
    n, m = g.shape
    x = np.zeros(n)
    ef = None
    acc = np.zeros((n, n))
    burn = 2000
    for t in range(n_steps + burn):
        eta = w_std * rng.standard_normal(m)
        if filt_beta is not None:
            ef = eta if ef is None else (1 - filt_beta) * ef + filt_beta * eta
            eta = ef
        x = a @ x + g @ eta
        if t >= burn:
            acc += np.outer(x, x)
    return acc / n_steps


def test_lyapunov_prediction_matches_a_long_monte_carlo():
    rng = np.random.default_rng(5)
    a = np.array([[0.9, 2.0], [0.0, 0.8]])
    b = np.array([[0.0], [1.0]])
    pred = lyapunov_covariance(a, b, np.array([[0.04]]))
    mc = _mc_cov(a, b, 0.2, 200_000, rng)
    assert np.trace(mc) == pytest.approx(np.trace(pred), rel=0.05)
    # the beta-filtered source (injection mode) as an augmented system
    pred_f = predicted_state_covariance(a, b, 0.2, beta=0.3, mode="injection")
    mc_f = _mc_cov(a, b, 0.2, 200_000, rng, filt_beta=0.3)
    assert np.trace(mc_f) == pytest.approx(np.trace(pred_f), rel=0.08)
    assert np.trace(pred_f) < np.trace(pred)
    a_aug, g_aug = filtered_noise_system(a, b, 1.0)
    assert np.allclose(lyapunov_covariance(a_aug, g_aug, np.array([[0.04]]))[:2, :2], pred)  # beta = 1: white
