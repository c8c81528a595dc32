"""Rollout metrics of the paper (Sec. II-A): the one place their formulas live. No rclpy.

Arrays are batched over rollouts: states ``(E, T+1, n)`` hold x_0..x_T, inputs ``(E, T, m)``.
"""

from __future__ import annotations

import numpy as np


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


def reduction_pct(white: float | np.ndarray, filtered: float | np.ndarray) -> float | np.ndarray:
    """``100 (white - filtered) / white``."""
    return 100.0 * (np.asarray(white) - np.asarray(filtered)) / np.asarray(white)


#: The per-rollout metrics every report carries, in report order.
METRICS = ("trace_sigma_x", "peak_state_norm", "action_var", "perturbation_var")


def block_metrics(states: np.ndarray, u_app: np.ndarray, u_pi: np.ndarray | None) -> dict[str, np.ndarray]:
    """:data:`METRICS` for ``E`` rollouts of equal length at once: states ``(E, n+1, 6)``,
    commands ``(E, n, 2)``; each value is ``(E,)`` (perturbation variance NaN without u_pi)."""
    out = {
        "trace_sigma_x": trace_state_covariance(states),
        "peak_state_norm": peak_state_norm(states),
        "action_var": action_variance(u_app),
        "perturbation_var": np.full(len(states), np.nan),
    }
    if u_pi is not None and u_pi.shape == u_app.shape:
        out["perturbation_var"] = action_variance(u_app - u_pi)
    return out
