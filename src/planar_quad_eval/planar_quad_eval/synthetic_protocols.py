"""CI-1 (amplifier isolation) and CI-2 (source-only intervention) of paper Sec. IV, as batched
Monte Carlo on the synthetic family ``A_cl(alpha) = S(alpha) Lambda S(alpha)^-1``. No rclpy.

The family (the one place it is defined):
- ``Lambda = diag(0.93, 0.80, 0.60)``: fixed eigenvalues, rho = 0.93;
- ``S(alpha) = [[1, alpha, alpha^2/2], [0, 1, alpha], [0, 0, 1]]``: a shear whose only effect
  is eigenvector geometry; alpha = 0 is the normal (diagonal) case, kappa(V) grows ~alpha^2;
- ``G = [0, 0, 1]^T``: the disturbance enters the last coordinate; ``W = sigma^2``, sigma 0.2.
Rollouts start at x_0 = 0 with T = 80, so the measured covariance is pure noise propagation.
CI-2 fixes alpha and compares a white applied input with the same source realisation passed
through the suppressor's beta-smoother (``suppressor_node.core.BetaSmoother`` recursion).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analyzer_node import metrics
from analyzer_node.analysis import bootstrap_ci
from analyzer_node.structure import (
    eigvec_condition,
    filtered_noise_system,
    lyapunov_covariance,
    peak_gain,
    spectral_radius,
)

LAMBDA = np.array([0.93, 0.80, 0.60])
G = np.array([0.0, 0.0, 1.0])
SIGMA = 0.2
ALPHAS = np.linspace(0.0, 10.0, 21)
ROLLOUTS, HORIZON = 512, 80
CI2_ALPHA = 10.0


def shear(alpha: float) -> np.ndarray:
    return np.array([[1.0, alpha, alpha**2 / 2], [0.0, 1.0, alpha], [0.0, 0.0, 1.0]])


def family(alpha: float) -> np.ndarray:
    """``A_cl(alpha) = S Lambda S^-1``."""
    s = shear(alpha)
    return s @ np.diag(LAMBDA) @ np.linalg.inv(s)


def simulate(a: np.ndarray, w: np.ndarray) -> np.ndarray:
    """States x_0..x_T (x_0 = 0) of ``x+ = A x + G w`` for a batch: ``a`` (B, n, n) or (n, n),
    ``w`` (B, R, T) scalar inputs; returns (B, R, T+1, n)."""
    a = np.broadcast_to(a, (w.shape[0], *a.shape[-2:]))
    n = a.shape[-1]
    x = np.zeros((w.shape[0], w.shape[1], w.shape[2] + 1, n))
    for t in range(w.shape[2]):
        x[:, :, t + 1] = np.einsum("bij,brj->bri", a, x[:, :, t]) + w[:, :, t, None] * G
    return x


def beta_filter(w: np.ndarray, beta: float) -> np.ndarray:
    """The suppressor recursion along the last axis: y_0 = w_0, y_t = (1-beta) y_{t-1} + beta w_t."""
    y = np.empty_like(w)
    y[..., 0] = w[..., 0]
    for t in range(1, w.shape[-1]):
        y[..., t] = (1.0 - beta) * y[..., t - 1] + beta * w[..., t]
    return y


@dataclass
class CI1Result:
    alphas: np.ndarray
    eigenvalues: np.ndarray  # (21, n) sorted
    rho: np.ndarray
    kappa_v: np.ndarray
    g_peak: np.ndarray
    trace_sigma: np.ndarray  # mean over rollouts of the per-rollout empirical tr(Sigma_x)
    corr_trace: float
    corr_trace_ci: tuple[float, float]
    corr_gpeak: float
    corr_gpeak_ci: tuple[float, float]


def _pearson_ci(x: np.ndarray, y: np.ndarray, n_boot: int, seed: int) -> tuple[float, tuple[float, float]]:
    r = float(np.corrcoef(x, y)[0, 1])
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(x), size=(n_boot, len(x)))
    boots = np.array([np.corrcoef(x[i], y[i])[0, 1] for i in idx])
    boots = boots[np.isfinite(boots)]
    return r, (float(np.quantile(boots, 0.025)), float(np.quantile(boots, 0.975)))


def run_ci1(
    seed: int = 0,
    rollouts: int = ROLLOUTS,
    horizon: int = HORIZON,
    alphas: np.ndarray = ALPHAS,
    n_boot: int = 2000,
) -> CI1Result:
    """The sweep: same noise realisation for every alpha (common random numbers)."""
    mats = np.stack([family(a) for a in alphas])
    w = SIGMA * np.random.default_rng(seed).standard_normal((1, rollouts, horizon))
    x = simulate(mats, np.broadcast_to(w, (len(alphas), rollouts, horizon)))
    tr = np.array([metrics.trace_state_covariance(x[i]).mean() for i in range(len(alphas))])
    ev = np.array([np.sort(np.linalg.eigvals(m).real) for m in mats])
    kv = np.array([eigvec_condition(m) for m in mats])
    gp = np.array([peak_gain(m).value for m in mats])
    c1, ci1 = _pearson_ci(kv, tr, n_boot, seed)
    c2, ci2 = _pearson_ci(kv, gp, n_boot, seed)
    return CI1Result(
        np.asarray(alphas), ev, np.array([spectral_radius(m) for m in mats]), kv, gp, tr, c1, ci1, c2, ci2
    )


def run_ci2(
    beta: float,
    seed: int = 0,
    alpha: float = CI2_ALPHA,
    rollouts: int = ROLLOUTS,
    horizon: int = HORIZON,
    n_boot: int = 2000,
) -> dict:
    """White vs beta-filtered applied input on the fixed strongly non-normal ``A_cl(alpha)``."""
    a = family(alpha)
    w = SIGMA * np.random.default_rng(seed).standard_normal((1, rollouts, horizon))
    out = {"alpha": alpha, "beta": beta, "rho": spectral_radius(a), "kappa_v": eigvec_condition(a)}
    for name, u in (("white", w), ("filtered", beta_filter(w, beta))):
        x = simulate(a, u)[0]
        tr = metrics.trace_state_covariance(x)
        pk = metrics.peak_state_norm(x)
        av = u[0].var(axis=1)
        out[name] = {
            "action_var": float(av.mean()),
            "trace_sigma_x": float(tr.mean()),
            "trace_sigma_x_ci95": bootstrap_ci(tr, n_boot, seed),
            "j_peak": float(pk.mean()),
            "j_peak_ci95": bootstrap_ci(pk, n_boot, seed),
            "g_peak": peak_gain(a).value,
            "lyapunov_trace_sigma_x": _lyapunov_trace(a, beta if name == "filtered" else 1.0),
        }
    for m in ("action_var", "trace_sigma_x", "j_peak"):
        out[f"{m}_reduction_pct"] = float(metrics.reduction_pct(out["white"][m], out["filtered"][m]))
    return out


def _lyapunov_trace(a: np.ndarray, beta: float) -> float:
    """Stationary tr(Sigma_x) of the family driven through G by white (beta = 1) or
    beta-filtered noise of std SIGMA; the measured value starts at x_0 = 0 and lasts T steps,
    so it lies below this."""
    g = G[:, None]
    if beta == 1.0:
        return float(np.trace(lyapunov_covariance(a, g, SIGMA**2 * np.eye(1))))
    a_aug, g_aug = filtered_noise_system(a, g, beta)
    return float(np.trace(lyapunov_covariance(a_aug, g_aug, SIGMA**2 * np.eye(1))[: len(a), : len(a)]))


def beta_for_variance_ratio(ratio: float) -> float:
    """The beta whose white-noise variance ratio beta / (2 - beta) equals ``ratio``."""
    if not 0 < ratio <= 1:
        raise ValueError(f"variance ratio {ratio!r} must lie in (0, 1]")
    return 2 * ratio / (1 + ratio)
