"""Rollout metrics of the paper (Sec. II-A): the one place their formulas live. No rclpy.

Arrays are batched over rollouts: states ``(E, T+1, n)`` hold x_0..x_T, inputs ``(E, T, m)``.
Sums over time run over a time-major copy ``(E, n, T)`` (:func:`time_major`), so each is one
contiguous numpy reduction (pairwise summation: faster, and more accurate than adding the steps
one by one, which is what a reduction over the middle axis does).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from quad_sim.model import ACTION_COST, STATE_COST, STATE_NAMES

#: The state components of the selected RMS figures (paper Sec. IV: position and pitch).
POSITION = tuple(STATE_NAMES.index(c) for c in ("x", "z"))
PITCH = STATE_NAMES.index("theta")


def empirical_state_covariance(states: np.ndarray) -> np.ndarray:
    """Per-rollout ``Sigma_x = 1/T sum_{t=1}^T (x_t - xbar)(x_t - xbar)^T``, xbar over t=1..T.

    ``states`` is ``(E, T+1, n)``; returns ``(E, n, n)``. x_0 (the seeded initial state) is
    excluded, as in the paper's sum from t = 1.
    """
    x = np.asarray(states, dtype=float)[:, 1:, :]
    d = x - x.mean(axis=1, keepdims=True)
    return np.einsum("eti,etj->eij", d, d) / x.shape[1]


def time_major(a: np.ndarray) -> np.ndarray:
    """``(E, T, k)`` as a C-contiguous ``(E, k, T)`` copy: each channel's steps contiguous."""
    return np.ascontiguousarray(np.asarray(a, dtype=float).transpose(0, 2, 1))


def _trace_tm(xt: np.ndarray) -> np.ndarray:
    d = xt - xt.mean(axis=2, keepdims=True)
    return (d * d).sum(axis=2).sum(axis=1) / xt.shape[2]


def trace_state_covariance(states: np.ndarray) -> np.ndarray:
    """``tr(Sigma_x)`` per rollout, ``(E,)``: the trace of :func:`empirical_state_covariance`,
    summed directly as ``1/T sum_t ||x_t - xbar||^2`` (the same value, without the n x n
    matrices; equal to rounding, tested)."""
    return _trace_tm(time_major(np.asarray(states, dtype=float)[:, 1:, :]))


def peak_state_norm(states: np.ndarray) -> np.ndarray:
    """``max_{1<=t<=T} ||x_t||_2`` per rollout; its mean over rollouts is ``J_peak``."""
    x = np.asarray(states, dtype=float)[:, 1:, :]
    return np.linalg.norm(x, axis=2).max(axis=1)


def _var_tm(ut: np.ndarray) -> np.ndarray:
    return ut.var(axis=2).mean(axis=1)


def action_variance(inputs: np.ndarray) -> np.ndarray:
    """Applied-input variance per rollout: per-channel variance over the T steps, averaged
    over channels, ``(E,)``."""
    return _var_tm(time_major(inputs))


def ensemble_trace_state_covariance(states: np.ndarray, t: int = -1) -> float:
    """``tr Cov(x_t)`` across the rollouts at step ``t`` (default the horizon T), the unbiased
    (ddof 1) covariance: the ensemble reading of tr Sigma_x, beside the paper's per-rollout
    time average (:func:`trace_state_covariance`)."""
    x = np.asarray(states, dtype=float)[:, t, :]
    return float(x.var(axis=0, ddof=1).sum())


def ensemble_action_variance(inputs: np.ndarray) -> float:
    """Applied-input variance across the rollouts at each step (ddof 1), averaged over the steps
    and channels: the ensemble reading beside the per-rollout :func:`action_variance`. ``inputs``
    ``(E, T, m)``."""
    u = np.asarray(inputs, dtype=float)
    return float(u.var(axis=0, ddof=1).mean())


def _rms_tm(sq_sums: np.ndarray, t: int, components: tuple[int, ...] | None = None) -> np.ndarray:
    """RMS over the steps from the per-component sums of squares ``(E, n)``."""
    sel = sq_sums if components is None else sq_sums[:, list(components)]
    return np.sqrt(sel.sum(axis=1) / t)


def state_rms(states: np.ndarray, components: tuple[int, ...] | None = None) -> np.ndarray:
    """``sqrt(1/T sum_{t=1}^T ||x_t[components]||^2)`` per rollout, ``(E,)``: the RMS distance
    from the origin (the operating point) over t = 1..T, of the whole state by default."""
    xt = time_major(np.asarray(states, dtype=float)[:, 1:, :])
    return _rms_tm((xt * xt).sum(axis=2), xt.shape[2], components)


def _control_rms_tm(ut: np.ndarray) -> np.ndarray:
    return np.sqrt((ut * ut).mean(axis=(1, 2)))


def control_rms(inputs: np.ndarray) -> np.ndarray:
    """RMS of the applied input over the T steps and the channels, per rollout, ``(E,)``."""
    return _control_rms_tm(time_major(inputs))


def _du_rms_tm(ut: np.ndarray, order: int) -> np.ndarray:
    d = np.diff(ut, n=order, axis=2)
    return np.sqrt((d * d).mean(axis=(1, 2))) if d.shape[2] else np.full(len(d), np.nan)


def du_rms(inputs: np.ndarray, order: int = 1) -> np.ndarray:
    """RMS of the ``order``-th difference of the applied input over steps and channels (the
    step-to-step jitter: du for 1, d2u for 2), per rollout ``(E,)``."""
    return _du_rms_tm(time_major(inputs), order)


def _caps_tm(ut: np.ndarray, nyquist: bool = False) -> np.ndarray:
    t = ut.shape[2]
    n = t // 2
    x = np.abs(np.fft.rfft(ut, axis=2))  # (E, m, t // 2 + 1)
    k = np.arange(x.shape[2], dtype=float)
    amp = 2.0 * x / t
    if t % 2 == 0:
        amp[..., n] = x[..., n] / t  # the Nyquist bin has no mirror image: its amplitude is |X|/N
    upto = x.shape[2] if nyquist else n
    if n == 0:
        return np.full(len(ut), np.nan)
    return (2.0 / (n * t) * (k[:upto] * amp[..., :upto]).sum(axis=2)).mean(axis=1)


def caps_smoothness(inputs: np.ndarray) -> np.ndarray:
    """The CAPS smoothness score (Mysore et al. 2021), per rollout ``(E,)``, lower is smoother:
    ``Sm = 2 / (n f_s) sum_{k<n} M_k f_k`` over the first ``n = floor(N/2)`` DFT bins of each
    channel's ``N`` steps, ``M_k = 2 |X_k| / N``, ``f_k = k f_s / N`` (so ``f_s`` cancels:
    ``Sm = 2 / (n N) sum_k k M_k``), averaged over the channels. A constant gives 0,
    ``A cos(2 pi k t / N)`` gives ``4 A k / N^2``; the Nyquist bin is not counted, so a pure
    alternation scores 0 (see :func:`caps_smoothness_nyquist`). Its unit is the command's."""
    return _caps_tm(time_major(inputs))


def caps_smoothness_nyquist(inputs: np.ndarray) -> np.ndarray:
    """:func:`caps_smoothness` with the Nyquist bin counted too (an even ``N``: bin ``N/2``,
    amplitude ``|X_{N/2}| / N``, the same normaliser ``n = floor(N/2)``): equal to CAPS's score
    for a signal without step-to-step alternation; ``+-A`` alternating scores ``A / n``."""
    return _caps_tm(time_major(inputs), nyquist=True)


def _mean_abs_diff_tm(ut: np.ndarray, order: int) -> np.ndarray:
    d = np.diff(ut, n=order, axis=2)
    return np.abs(d).mean(axis=(1, 2)) if d.shape[2] else np.full(len(d), np.nan)


def mean_abs_du(inputs: np.ndarray, order: int = 1) -> np.ndarray:
    """Mean ``|u_{t+1} - u_t|`` (``order`` 1) or ``|u_{t+1} - 2 u_t + u_{t-1}|`` (2) over the
    steps and the channels, per rollout ``(E,)``: the smoothing papers' step metrics."""
    return _mean_abs_diff_tm(time_major(inputs), order)


def _tracking_tm(xt: np.ndarray, ut: np.ndarray) -> np.ndarray:
    q = np.asarray(STATE_COST, dtype=float)[None, :, None]
    return (q * xt * xt).sum(axis=1).mean(axis=1) + ACTION_COST * (ut * ut).sum(axis=1).mean(axis=1)


def tracking_cost(states: np.ndarray, inputs: np.ndarray) -> np.ndarray:
    """Mean per-step cost ``x_t' Q x_t + R u'u`` (the training reward's weights,
    ``quad_sim.model.STATE_COST``/``ACTION_COST``), states t = 1..T and inputs t = 0..T-1,
    per rollout ``(E,)``: the distance from hover the policy is trained to keep small."""
    return _tracking_tm(time_major(np.asarray(states, dtype=float)[:, 1:, :]), time_major(inputs))


def policy_spatial_smoothness(
    policy: Callable[[np.ndarray], np.ndarray], states: np.ndarray, sigma: np.ndarray, seed: int = 0
) -> float:
    """The policy's own spatial smoothness over visited states ``(N, n)``:
    ``E ||pi(s + d) - pi(s)|| / ||d||``, ``d ~ N(0, diag(sigma^2))`` one draw per state (seeded),
    ``policy`` a batch map ``(N, n) -> (N, m)``. An empirical local Lipschitz figure: 0 for a
    constant policy, ``||K d|| / ||d||`` averaged for a linear one."""
    s = np.asarray(states, dtype=float)
    d = np.random.default_rng(seed).standard_normal(s.shape) * np.asarray(sigma, dtype=float)
    du = np.asarray(policy(s + d), dtype=float) - np.asarray(policy(s), dtype=float)
    return float(np.mean(np.linalg.norm(du, axis=1) / np.linalg.norm(d, axis=1)))


def episode_return(states: np.ndarray, inputs: np.ndarray, dt: float) -> np.ndarray:
    """The training reward summed over the rollout, ``sum_t (1 - dt c_t)`` with ``c_t`` the
    per-step cost of :func:`tracking_cost` (``quad_sim.model`` weights), per rollout ``(E,)``:
    ``T (1 - dt * tracking_cost)`` for rollouts of ``T`` steps."""
    return return_of_cost(tracking_cost(states, inputs), np.asarray(inputs).shape[1], dt)


def return_of_cost(cost: np.ndarray, steps: int, dt: float) -> np.ndarray:
    """The return of rollouts of ``steps`` steps whose :func:`tracking_cost` is ``cost``."""
    return steps * (1.0 - dt * np.asarray(cost, dtype=float))


def reduction_pct(white: float | np.ndarray, filtered: float | np.ndarray) -> float | np.ndarray:
    """``100 (white - filtered) / white``."""
    return 100.0 * (np.asarray(white) - np.asarray(filtered)) / np.asarray(white)


#: The per-rollout metrics every report carries, in report order.
METRICS = (
    "trace_sigma_x",
    "peak_state_norm",
    "action_var",
    "perturbation_var",
    "state_rms",
    "position_rms",
    "pitch_rms",
    "control_rms",
    "du_rms",
    "d2u_rms",
    "caps_smoothness",
    "tracking_cost",
    "caps_smoothness_nyquist",
    "mean_abs_du",
    "mean_abs_d2u",
)


def block_metrics(states: np.ndarray, u_app: np.ndarray, u_pi: np.ndarray | None) -> dict[str, np.ndarray]:
    """:data:`METRICS` for ``E`` rollouts of equal length at once: states ``(E, n+1, 6)``,
    commands ``(E, n, 2)``; each value is ``(E,)`` (perturbation variance NaN without u_pi).
    The same values as the one-metric functions: one time-major copy serves them all."""
    x = np.asarray(states, dtype=float)[:, 1:, :]
    xt, ut = time_major(x), time_major(u_app)
    sq = (xt * xt).sum(axis=2)
    t = xt.shape[2]
    out = {
        "trace_sigma_x": _trace_tm(xt),
        "peak_state_norm": np.linalg.norm(x, axis=2).max(axis=1),
        "action_var": _var_tm(ut),
        "perturbation_var": np.full(len(states), np.nan),
        "state_rms": _rms_tm(sq, t),
        "position_rms": _rms_tm(sq, t, POSITION),
        "pitch_rms": _rms_tm(sq, t, (PITCH,)),
        "control_rms": _control_rms_tm(ut),
        "du_rms": _du_rms_tm(ut, 1),
        "d2u_rms": _du_rms_tm(ut, 2),
        "caps_smoothness": _caps_tm(ut),
        "tracking_cost": _tracking_tm(xt, ut),
        "caps_smoothness_nyquist": _caps_tm(ut, nyquist=True),
        "mean_abs_du": _mean_abs_diff_tm(ut, 1),
        "mean_abs_d2u": _mean_abs_diff_tm(ut, 2),
    }
    if u_pi is not None and u_pi.shape == u_app.shape:
        out["perturbation_var"] = _var_tm(time_major(np.asarray(u_app, dtype=float) - u_pi))
    return out
