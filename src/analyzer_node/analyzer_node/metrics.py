"""Rollout metrics of the paper (Sec. II-A): the one place their formulas live. No rclpy.

Arrays are batched over rollouts: states ``(E, T+1, n)`` hold x_0..x_T, inputs ``(E, T, m)``.
"""

from __future__ import annotations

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


def trace_state_covariance(states: np.ndarray) -> np.ndarray:
    """``tr(Sigma_x)`` per rollout, ``(E,)``: the trace of :func:`empirical_state_covariance`,
    summed directly as ``1/T sum_t ||x_t - xbar||^2`` (the same value, without the n x n
    matrices; equal to rounding, tested)."""
    x = np.asarray(states, dtype=float)[:, 1:, :]
    d = x - x.mean(axis=1, keepdims=True)
    return np.einsum("eti,eti->e", d, d) / x.shape[1]


def peak_state_norm(states: np.ndarray) -> np.ndarray:
    """``max_{1<=t<=T} ||x_t||_2`` per rollout; its mean over rollouts is ``J_peak``."""
    x = np.asarray(states, dtype=float)[:, 1:, :]
    return np.linalg.norm(x, axis=2).max(axis=1)


def action_variance(inputs: np.ndarray) -> np.ndarray:
    """Applied-input variance per rollout: per-channel variance over the T steps, averaged
    over channels, ``(E,)``."""
    u = np.asarray(inputs, dtype=float)
    return u.var(axis=1).mean(axis=1)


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


def state_rms(states: np.ndarray, components: tuple[int, ...] | None = None) -> np.ndarray:
    """``sqrt(1/T sum_{t=1}^T ||x_t[components]||^2)`` per rollout, ``(E,)``: the RMS distance
    from the origin (the operating point) over t = 1..T, of the whole state by default."""
    x = np.asarray(states, dtype=float)[:, 1:, :]
    if components is not None:
        x = x[:, :, list(components)]
    return np.sqrt(np.einsum("eti,eti->e", x, x) / x.shape[1])


def control_rms(inputs: np.ndarray) -> np.ndarray:
    """RMS of the applied input over the T steps and the channels, per rollout, ``(E,)``."""
    u = np.asarray(inputs, dtype=float)
    return np.sqrt((u**2).mean(axis=(1, 2)))


def du_rms(inputs: np.ndarray, order: int = 1) -> np.ndarray:
    """RMS of the ``order``-th difference of the applied input over steps and channels (the
    step-to-step jitter: du for 1, d2u for 2), per rollout ``(E,)``."""
    d = np.diff(np.asarray(inputs, dtype=float), n=order, axis=1)
    return np.sqrt((d**2).mean(axis=(1, 2))) if d.shape[1] else np.full(len(d), np.nan)


def caps_smoothness(inputs: np.ndarray) -> np.ndarray:
    """The CAPS smoothness score (Mysore et al. 2021), per rollout ``(E,)``, lower is smoother:
    ``Sm = 2 / (n f_s) sum_i M_i f_i`` with the one-sided amplitude spectrum of each channel over
    its T steps, ``M_i = 2 |rfft(u)_i| / T``, ``f_i = i f_s / T``, ``n = T // 2 + 1`` bins; so
    ``Sm = 2 / (n T) sum_i i M_i`` (f_s cancels), averaged over the channels. Its unit is the
    command's."""
    u = np.asarray(inputs, dtype=float)
    t = u.shape[1]
    amp = 2.0 * np.abs(np.fft.rfft(u, axis=1)) / t  # (E, n, m)
    n = amp.shape[1]
    i = np.arange(n)[None, :, None]
    return (2.0 / (n * t) * (i * amp).sum(axis=1)).mean(axis=1)


def tracking_cost(states: np.ndarray, inputs: np.ndarray) -> np.ndarray:
    """Mean per-step cost ``x_t' Q x_t + R u'u`` (the training reward's weights,
    ``quad_sim.model.STATE_COST``/``ACTION_COST``), states t = 1..T and inputs t = 0..T-1,
    per rollout ``(E,)``: the distance from hover the policy is trained to keep small."""
    x = np.asarray(states, dtype=float)[:, 1:, :]
    u = np.asarray(inputs, dtype=float)
    return (x**2 @ np.asarray(STATE_COST)).mean(axis=1) + ACTION_COST * (u**2).sum(axis=2).mean(axis=1)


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
)


def block_metrics(states: np.ndarray, u_app: np.ndarray, u_pi: np.ndarray | None) -> dict[str, np.ndarray]:
    """:data:`METRICS` for ``E`` rollouts of equal length at once: states ``(E, n+1, 6)``,
    commands ``(E, n, 2)``; each value is ``(E,)`` (perturbation variance NaN without u_pi)."""
    out = {
        "trace_sigma_x": trace_state_covariance(states),
        "peak_state_norm": peak_state_norm(states),
        "action_var": action_variance(u_app),
        "perturbation_var": np.full(len(states), np.nan),
        "state_rms": state_rms(states),
        "position_rms": state_rms(states, POSITION),
        "pitch_rms": state_rms(states, (PITCH,)),
        "control_rms": control_rms(u_app),
        "du_rms": du_rms(u_app),
        "d2u_rms": du_rms(u_app, 2),
        "caps_smoothness": caps_smoothness(u_app),
        "tracking_cost": tracking_cost(states, u_app),
    }
    if u_pi is not None and u_pi.shape == u_app.shape:
        out["perturbation_var"] = action_variance(u_app - u_pi)
    return out
