"""CI-1 (amplifier isolation) and CI-2 (source-only intervention) of paper Sec. IV, as batched
Monte Carlo on a synthetic family (:mod:`planar_quad_eval.protocols.synthetic.family`). No rclpy.

CI-1 sweeps the family's shear with the same noise realisation for every alpha. CI-2 fixes
alpha and compares a white applied input with the same realisation passed through the
suppressor's recursion (``suppressor_node.core.BetaSmoother``) under each convention the paper
leaves open: the beta reading (``paper.BETA_READINGS``) and the filter start (``raw``:
``u_app_0 = u_raw_0`` as the Eq. states; ``zero``: ``u_app_{-1} = 0``, so ``u_app_0 = beta
u_raw_0``). Each condition reports tr Sigma_x three ways: the paper's formula (per-rollout time
average, ``trace_sigma_x``), the covariance across rollouts at the horizon
(``trace_sigma_x_ensemble``, with its exact expectation) and the stationary dlyap value.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analyzer_node import metrics
from analyzer_node.loop.structure import eigvec_condition, lyapunov_covariance, peak_gain, spectral_radius
from analyzer_node.statistics import bootstrap_ci
from planar_quad_eval import paper
from planar_quad_eval.protocols.synthetic.family import Family

#: The two filter starts: as the Eq. states, and from a zero state.
FILTER_STARTS = ("raw", "zero")


def simulate(a: np.ndarray, w: np.ndarray, g: np.ndarray) -> np.ndarray:
    """States x_0..x_T (x_0 = 0) of ``x+ = A x + G w`` for a batch: ``a`` (B, n, n) or (n, n),
    ``w`` (B, R, T) scalar inputs; returns (B, R, T+1, n)."""
    a = np.broadcast_to(a, (w.shape[0], *a.shape[-2:]))
    n = a.shape[-1]
    x = np.zeros((w.shape[0], w.shape[1], w.shape[2] + 1, n))
    for t in range(w.shape[2]):
        x[:, :, t + 1] = np.einsum("bij,brj->bri", a, x[:, :, t]) + w[:, :, t, None] * g
    return x


def beta_filter(w: np.ndarray, beta: float, start: str = "raw") -> np.ndarray:
    """The suppressor recursion along the last axis, ``y_t = (1-beta) y_{t-1} + beta w_t``, from
    ``y_0 = w_0`` (``raw``) or ``y_{-1} = 0`` (``zero``). The two differ by exactly
    ``(1-beta)^(t+1) w_0`` at step t: the zero start lags the first input."""
    if start not in FILTER_STARTS:
        raise ValueError(f"filter start {start!r} unknown; expected one of {FILTER_STARTS}")
    y = np.empty_like(w)
    y[..., 0] = w[..., 0] if start == "raw" else beta * w[..., 0]
    for t in range(1, w.shape[-1]):
        y[..., t] = (1.0 - beta) * y[..., t - 1] + beta * w[..., t]
    return y


def filtered_input_variance(beta: float, sigma: float, horizon: int, start: str = "raw") -> np.ndarray:
    """Exact ``Var(y_t)``, t = 0..T-1, of :func:`beta_filter` on white noise of std ``sigma``:
    stationary ``sigma^2 beta / (2 - beta)`` plus the start's transient, ``(1-beta)^(2t)``
    times ``sigma^2 - stat`` (raw) or ``-stat (1-beta)^2`` (zero)."""
    t = np.arange(horizon)
    stat = sigma**2 * beta / (2.0 - beta)
    q = (1.0 - beta) ** (2 * t)
    if start == "raw":
        return stat + q * (sigma**2 - stat)
    return stat * (1.0 - q * (1.0 - beta) ** 2)


def expected_ensemble_covariance(family: Family, alpha: float, beta: float, start: str) -> np.ndarray:
    """Exact ``Cov(x_T)`` across rollouts (x_0 = 0) with the input through :func:`beta_filter`
    (beta 1: white), propagated on ``s_t = [x_t; y_t]``: ``s+ = [[A, G], [0, 1-beta]] s +
    [0; beta] w``, with ``Var(y_0)`` sigma^2 (raw) or beta^2 sigma^2 (zero)."""
    a, g, n = family.a_cl(alpha), family.g_vec, family.n
    f = np.block([[a, g[:, None]], [np.zeros((1, n)), np.array([[1.0 - beta]])]])
    q = np.zeros((n + 1, n + 1))
    q[n, n] = (beta * family.sigma) ** 2
    p = np.zeros((n + 1, n + 1))
    p[n, n] = family.sigma**2 if start == "raw" else (beta * family.sigma) ** 2
    for _ in range(family.horizon - 1):
        p = f @ p @ f.T + q
    x_t = f[:n] @ p @ f[:n].T  # x_T = A x_{T-1} + G y_{T-1}
    return x_t


def stationary_trace(family: Family, alpha: float, beta: float) -> float:
    """Stationary tr Sigma_x (dlyap) of the family driven through G by white (beta 1) or
    beta-filtered noise; the filter start does not reach the stationary value."""
    a, g, n = family.a_cl(alpha), family.g_vec, family.n
    if beta == 1.0:
        return float(np.trace(lyapunov_covariance(a, g[:, None], family.sigma**2 * np.eye(1))))
    f = np.block([[a, (1 - beta) * g[:, None]], [np.zeros((1, n)), np.array([[1.0 - beta]])]])
    gf = np.concatenate([beta * g, [beta]])[:, None]
    return float(np.trace(lyapunov_covariance(f, gf, family.sigma**2 * np.eye(1))[:n, :n]))


def _boot(stat, data: np.ndarray, n_boot: int, seed: int) -> dict[str, float | tuple[float, float]]:
    """A whole-sample statistic with its percentile CI and standard error over resampled
    rollouts (axis 0)."""
    rng = np.random.default_rng(seed)
    reps = np.array([stat(data[rng.integers(0, len(data), len(data))]) for _ in range(n_boot)])
    lo, hi = np.quantile(reps, [0.025, 0.975])
    return {"value": float(stat(data)), "ci95": (float(lo), float(hi)), "se": float(reps.std(ddof=1))}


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
    trace_sigma_ensemble: np.ndarray  # across rollouts at the horizon
    trace_sigma_stationary: np.ndarray  # dlyap
    corr_trace_ensemble: float
    corr_trace_ensemble_ci: tuple[float, float]
    corr_trace_stationary: float
    corr_trace_stationary_ci: tuple[float, float]


def _pearson_ci(x: np.ndarray, y: np.ndarray, n_boot: int, seed: int) -> tuple[float, tuple[float, float]]:
    r = float(np.corrcoef(x, y)[0, 1])
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(x), size=(n_boot, len(x)))
    boots = np.array([np.corrcoef(x[i], y[i])[0, 1] for i in idx])
    boots = boots[np.isfinite(boots)]
    return r, (float(np.quantile(boots, 0.025)), float(np.quantile(boots, 0.975)))


def run_ci1(family: Family, seed: int = 0, rollouts: int | None = None, n_boot: int = 2000) -> CI1Result:
    """The sweep: same noise realisation for every alpha (common random numbers); Pearson
    correlations with kappa(V) and their bootstrap CIs over the alphas."""
    rollouts = rollouts or family.rollouts
    alphas = np.asarray(family.alphas)
    mats = np.stack([family.a_cl(a) for a in alphas])
    w = family.sigma * np.random.default_rng(seed).standard_normal((1, rollouts, family.horizon))
    x = simulate(mats, np.broadcast_to(w, (len(alphas), rollouts, family.horizon)), family.g_vec)
    tr = np.array([metrics.trace_state_covariance(x[i]).mean() for i in range(len(alphas))])
    ens = np.array([metrics.ensemble_trace_state_covariance(x[i]) for i in range(len(alphas))])
    stat = np.array([stationary_trace(family, a, 1.0) for a in alphas])
    ev = np.array([np.sort(np.linalg.eigvals(m).real) for m in mats])
    kv = np.array([eigvec_condition(m) for m in mats])
    gp = np.array([peak_gain(m).value for m in mats])
    c1, ci1 = _pearson_ci(kv, tr, n_boot, seed)
    c2, ci2 = _pearson_ci(kv, gp, n_boot, seed)
    c3, ci3 = _pearson_ci(kv, ens, n_boot, seed)
    c4, ci4 = _pearson_ci(kv, stat, n_boot, seed)
    rho = np.array([spectral_radius(m) for m in mats])
    return CI1Result(alphas, ev, rho, kv, gp, tr, c1, ci1, c2, ci2, ens, stat, c3, ci3, c4, ci4)


def _condition(
    family: Family, alpha: float, u: np.ndarray, beta: float, start: str, n_boot: int, seed: int
) -> dict:
    """Every CI-2 figure of one applied input ``u`` (R, T)."""
    a = family.a_cl(alpha)
    x = simulate(a, u[None], family.g_vec)[0]
    tr = metrics.trace_state_covariance(x)
    pk = metrics.peak_state_norm(x)
    ens = _boot(metrics.ensemble_trace_state_covariance, x, n_boot, seed)
    stationary = stationary_trace(family, alpha, beta)
    aens = _boot(lambda v: metrics.ensemble_action_variance(v[..., None]), u, n_boot, seed)
    return {
        "action_var": float(u.var(axis=1).mean()),
        "action_var_se": float(u.var(axis=1).std(ddof=1) / np.sqrt(len(u))),
        "action_var_ensemble": aens["value"],
        "action_var_ensemble_ci95": aens["ci95"],
        "action_var_ensemble_se": aens["se"],
        "action_var_expected": float(filtered_input_variance(beta, family.sigma, u.shape[1], start).mean()),
        "trace_sigma_x": float(tr.mean()),
        "trace_sigma_x_ci95": bootstrap_ci(tr, n_boot, seed),
        "trace_sigma_x_se": float(tr.std(ddof=1) / np.sqrt(len(tr))),
        "trace_sigma_x_ensemble": ens["value"],
        "trace_sigma_x_ensemble_ci95": ens["ci95"],
        "trace_sigma_x_ensemble_se": ens["se"],
        "trace_sigma_x_ensemble_expected": float(
            np.trace(expected_ensemble_covariance(family, alpha, beta, start))
        ),
        "trace_sigma_x_stationary": stationary,
        "lyapunov_trace_sigma_x": stationary,
        "j_peak": float(pk.mean()),
        "j_peak_ci95": bootstrap_ci(pk, n_boot, seed),
        "j_peak_se": float(pk.std(ddof=1) / np.sqrt(len(pk))),
        "g_peak": peak_gain(a).value,
    }


REDUCED = ("action_var", "action_var_ensemble", "trace_sigma_x", "trace_sigma_x_ensemble", "j_peak")


def run_ci2(
    family: Family,
    beta: float,
    start: str = paper.FILTER_START,
    seed: int = 0,
    rollouts: int | None = None,
    n_boot: int = 2000,
) -> dict:
    """White vs beta-filtered applied input on the fixed strongly non-normal ``A_cl(ci2_alpha)``,
    the same source realisation for both."""
    alpha, rollouts = family.ci2_alpha, rollouts or family.rollouts
    a = family.a_cl(alpha)
    w = family.sigma * np.random.default_rng(seed).standard_normal((1, rollouts, family.horizon))
    out = {
        "family": family.key,
        "alpha": alpha,
        "beta": beta,
        "start": start,
        "rho": spectral_radius(a),
        "kappa_v": eigvec_condition(a),
    }
    out["white"] = _condition(family, alpha, w[0], 1.0, "raw", n_boot, seed)
    out["filtered"] = _condition(family, alpha, beta_filter(w[0], beta, start), beta, start, n_boot, seed)
    for m in REDUCED:
        out[f"{m}_reduction_pct"] = float(metrics.reduction_pct(out["white"][m], out["filtered"][m]))
    return out


def run_ci2_conventions(
    family: Family, seed: int = 0, rollouts: int | None = None, n_boot: int = 2000
) -> dict:
    """CI-2 under every (beta reading, filter start), keyed ``"<reading>/<start>"``."""
    return {
        f"{reading}/{start}": run_ci2(family, beta, start, seed, rollouts, n_boot)
        for reading, beta in paper.BETA_READINGS.items()
        for start in FILTER_STARTS
    }
