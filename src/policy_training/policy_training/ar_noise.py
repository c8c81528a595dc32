"""Autoregressive exploration noise (Korenkevych et al., IJCAI 2019; kindredresearch/arp): the
AR(p) coefficients from ``(1 - alpha z)^p``, the innovation std that keeps the marginal N(0, 1)
(Yule-Walker), one history per env. numpy and scipy only (the method table reads it), tested on
closed forms; the SB3 side is :class:`policy_training.trainers.ARExploration`.

>>> ar_coefficients(3, 0.5).tolist()
[1.5, -0.75, 0.125]
"""

from __future__ import annotations

import numpy as np


def ar_coefficients(order: int, alpha: float) -> np.ndarray:
    """An autoregressive policy's noise coefficients (Korenkevych et al. 2019): ``phi`` of
    ``X_t = sum_k phi_k X_{t-k} + sigma_Z eps_t`` from the characteristic polynomial
    ``(1 - alpha z)^order`` (order 3, alpha 0.5: [1.5, -0.75, 0.125])."""
    if order < 1 or not 0 <= alpha < 1:
        raise ValueError(f"AR noise: order {order}, alpha {alpha}: expected order >= 1 and alpha in [0, 1)")
    poly = np.poly1d([1.0])
    for _ in range(order):
        poly = poly * np.poly1d([-alpha, 1.0])  # 1 - alpha z, highest power first
    c = poly.coeffs[::-1]  # c_0 = 1, c_1, ..., c_order
    return -c[1:]


def ar_sigma_z(phi: np.ndarray) -> float:
    """The innovation std that makes the AR process's stationary marginal N(0, 1) (what
    Yule-Walker gives): the stationary variance of the process with unit innovations, from the
    companion form's discrete Lyapunov equation, to the power -1/2."""
    from scipy.linalg import solve_discrete_lyapunov

    p = len(phi)
    a = np.zeros((p, p))
    a[0] = phi
    a[1:, :-1] = np.eye(p - 1)
    q = np.zeros((p, p))
    q[0, 0] = 1.0
    return float(1.0 / np.sqrt(solve_discrete_lyapunov(a, q)[0, 0]))


class ARNoise:
    """One AR(p) exploration-noise history per env (zeros at an episode start, as ARP's code):
    :meth:`step` turns the Gaussian's draw into the autoregressive one."""

    def __init__(self, n_envs: int, action_dim: int, phi: np.ndarray, sigma_z: float) -> None:
        self.phi = np.asarray(phi, dtype=float)
        self.sigma_z = float(sigma_z)
        self.history = np.zeros((n_envs, len(self.phi), action_dim))  # X_{t-1}, X_{t-2}, ...

    def step(self, eps: np.ndarray) -> np.ndarray:
        """``X_t = sum_k phi_k X_{t-k} + sigma_Z eps_t`` for every env; ``eps`` ``(n_envs, dim)``."""
        x = np.einsum("k,ekd->ed", self.phi, self.history) + self.sigma_z * eps
        self.history = np.concatenate([x[:, None], self.history[:, :-1]], axis=1)
        return x

    def restart(self, done: np.ndarray) -> None:
        """A fresh history for every env whose episode just ended."""
        self.history[np.asarray(done, dtype=bool)] = 0.0
