"""Linearised structure of a closed loop, no rclpy: rho, G_peak, kappa(V), Kreiss constant and
the Kreiss matrix theorem bounds, and Lyapunov (dlyap) covariance predictions.

``G_peak = sup_{k>=0} ||A^k||_2`` is computed by powering A until a certificate proves that no
later power can exceed the running maximum: with ``rho < r < 1`` and ``P`` solving
``(A/r)^T P (A/r) - P + I = 0`` one has ``||A^k||_2 <= sqrt(cond(P)) r^k`` for every k, so
once that bound falls below the maximum seen, the supremum is attained.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import scipy.linalg
import scipy.optimize


def dlyap(a: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``X`` with ``A X A^T - X + Q = 0``: what python-control's ``dlyap`` computes without
    slycot, bit for bit (scipy's solver; tested), without importing python-control and its
    plotting stack (1.3 s of every analysis's start-up)."""
    return scipy.linalg.solve_discrete_lyapunov(np.array(a, ndmin=2), np.array(q, ndmin=2))


def spectral_radius(a: np.ndarray) -> float:
    return float(max(abs(np.linalg.eigvals(a))))


def eigvec_condition(a: np.ndarray) -> float:
    """kappa(V) = ||V|| ||V^-1|| of the (unit-column) eigenvector matrix; inf when defective."""
    _, v = np.linalg.eig(a)
    return float(np.linalg.cond(v))


@dataclass(frozen=True)
class PeakGain:
    """``value = ||A^k_peak||_2``; ``certified_at``: the power after which growth is excluded."""

    value: float
    k_peak: int
    certified_at: int
    bound_constant: float  # sqrt(cond(P))
    bound_rate: float  # r


def peak_gain(a: np.ndarray, max_steps: int = 1_000_000) -> PeakGain:
    """``sup_k ||A^k||_2`` with a proof of where it stops (see module docstring)."""
    a = np.asarray(a, dtype=float)
    rho = spectral_radius(a)
    if not rho < 1.0:
        raise ValueError(
            f"G_peak is unbounded: spectral radius {rho:.6g} >= 1; expected a Schur-stable matrix"
        )
    r = 0.5 * (1.0 + rho)
    p = dlyap((a / r).T, np.eye(a.shape[0]))
    eig = np.linalg.eigvalsh(0.5 * (p + p.T))
    c = float(np.sqrt(eig[-1] / eig[0]))
    best, k_best = 1.0, 0  # ||A^0|| = 1
    power = np.eye(a.shape[0])
    k0, chunk = 1, 8  # norms of a batch of powers per SVD call (the same values), batches 8, 16, ... 64
    while k0 <= max_steps:
        powers = []
        for _ in range(min(chunk, max_steps + 1 - k0)):
            power = a @ power
            powers.append(power)
        stack = np.stack(powers)
        # ||M||_2 <= ||M||_F: a power whose Frobenius norm is below the best so far cannot be a
        # new peak, so only the others need an SVD (the result is the same, found faster).
        fro = np.sqrt(np.einsum("kij,kij->k", stack, stack))
        cand = np.flatnonzero(fro > best)
        norms = (
            dict(zip(cand.tolist(), np.linalg.svd(stack[cand], compute_uv=False)[:, 0].tolist(), strict=True))
            if cand.size
            else {}
        )
        for j in range(len(powers)):
            k = k0 + j
            g = norms.get(j)
            if g is not None and g > best:
                best, k_best = g, k
            if c * r**k <= best:
                return PeakGain(best, k_best, k, c, r)
        k0 += len(powers)
        chunk = min(2 * chunk, 64)
    raise RuntimeError(f"G_peak not certified within {max_steps} powers (bound {c:.3g} * {r:.6f}^k)")


@dataclass(frozen=True)
class Kreiss:
    """Kreiss constant and the theorem's bounds ``K <= sup_k ||A^k|| <= e n K``."""

    constant: float
    z: complex
    lower: float
    upper: float


def kreiss_constant(a: np.ndarray) -> Kreiss:
    """``K(A) = sup_{|z|>1} (|z| - 1) ||(zI - A)^-1||_2``, by a grid over the exterior of the
    unit disc refined with Nelder-Mead from the best grid points."""
    a = np.asarray(a, dtype=float)
    n = a.shape[0]
    eye = np.eye(n)

    def value(log_r_minus_1: float, theta: float) -> float:
        rr = 1.0 + np.exp(log_r_minus_1)
        z = rr * np.exp(1j * theta)
        smin = np.linalg.svd(z * eye - a, compute_uv=False)[-1]
        return (rr - 1.0) / smin if smin > 0 else np.inf

    logs = np.linspace(np.log(1e-6), np.log(50.0), 70)
    thetas = np.linspace(0.0, np.pi, 129)  # real A: the resolvent norm is symmetric in conj(z)
    # the grid at once: one batched SVD of every (zI - A), the same LAPACK call per matrix
    rr = 1.0 + np.exp(logs)
    zs = rr[:, None] * np.exp(1j * thetas)[None, :]
    smin = np.linalg.svd(zs[..., None, None] * eye - a, compute_uv=False)[..., -1]
    with np.errstate(divide="ignore"):
        grid = np.where(smin > 0, (rr - 1.0)[:, None] / smin, np.inf)
    order = np.argsort(grid, axis=None)[::-1][:5]
    best_v, best_x = -np.inf, (0.0, 0.0)
    for idx in order:
        i, j = np.unravel_index(idx, grid.shape)
        res = scipy.optimize.minimize(
            lambda x: -value(x[0], x[1]),
            x0=[logs[i], thetas[j]],
            method="Nelder-Mead",
            options={"xatol": 1e-8, "fatol": 1e-12, "maxiter": 4000},
        )
        v = -res.fun
        if v > best_v:
            best_v, best_x = v, tuple(res.x)
    best_v = max(best_v, float(grid.max()))
    z = (1.0 + np.exp(best_x[0])) * np.exp(1j * best_x[1])
    return Kreiss(constant=float(best_v), z=complex(z), lower=float(best_v), upper=float(np.e * n * best_v))


def kreiss_refined(a: np.ndarray, starts: list[complex]) -> Kreiss:
    """The Kreiss constant's local maximum nearest each start (``|z| > 1``), the largest of
    them: BFGS on ``log(|z| - 1) - log sigma_min(zI - A)`` with its exact gradient (the smallest
    singular value's derivative ``Re(u^H dz v)``). For matrices near one whose maximiser is known
    (a bootstrap resample of a fit), without :func:`kreiss_constant`'s search of the exterior."""
    a = np.asarray(a, dtype=float)
    n = a.shape[0]
    eye = np.eye(n)

    def neg(x: np.ndarray) -> tuple[float, np.ndarray]:
        z = (1.0 + np.exp(x[0])) * np.exp(1j * x[1])
        u, s, vh = np.linalg.svd(z * eye - a)
        sigma = s[-1]
        if not sigma > 0:
            return np.inf, np.zeros(2)
        w = np.vdot(u[:, -1], vh[-1].conj())  # u^H v
        dz_ds, dz_dth = np.exp(x[0]) * np.exp(1j * x[1]), 1j * z
        grad = np.array([-(1.0 - (dz_ds * w).real / sigma), (dz_dth * w).real / sigma])
        return float(-(x[0] - np.log(sigma))), grad

    def hess(x: np.ndarray) -> np.ndarray:  # central differences of the exact gradient
        h = 1e-6 * np.maximum(1.0, np.abs(x))
        cols = [(neg(x + h[i] * e)[1] - neg(x - h[i] * e)[1]) / (2 * h[i]) for i, e in enumerate(np.eye(2))]
        m = np.array(cols).T
        return 0.5 * (m + m.T)

    best_v, best_z = -np.inf, complex(1.0)
    for z0 in starts:
        x0 = np.array([np.log(abs(z0) - 1.0), float(np.angle(z0))])
        res = scipy.optimize.minimize(
            neg, x0, jac=True, hess=hess, method="trust-exact", options={"gtol": 1e-10}
        )
        x = res.x if res.fun <= neg(x0)[0] else x0
        v = float(np.exp(-neg(x)[0]))
        if v > best_v:
            best_v, best_z = v, complex((1.0 + np.exp(x[0])) * np.exp(1j * x[1]))
    return Kreiss(constant=best_v, z=best_z, lower=best_v, upper=float(np.e * n * best_v))


def lyapunov_covariance(a: np.ndarray, g: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Steady-state covariance of ``x+ = A x + G w_t``, ``Cov(w) = W``: ``A S A' - S + G W G' = 0``."""
    g = np.atleast_2d(np.asarray(g, dtype=float))
    return np.asarray(dlyap(np.asarray(a, dtype=float), g @ np.atleast_2d(w) @ g.T))


def filtered_noise_system(a_cl: np.ndarray, b: np.ndarray, beta: float) -> tuple[np.ndarray, np.ndarray]:
    """``injection`` mode as an augmented linear system, state ``[x_t; eta_f_{t-1}]``:
    ``eta_f_t = (1 - beta) eta_f_{t-1} + beta eta_t``, ``x_{t+1} = A_cl x_t + B eta_f_t``."""
    n, m = b.shape
    a_aug = np.block([[a_cl, (1 - beta) * b], [np.zeros((m, n)), (1 - beta) * np.eye(m)]])
    g_aug = np.vstack([beta * b, beta * np.eye(m)])
    return a_aug, g_aug


class LinearFilter(Protocol):
    """A discrete linear filter ``z+ = A z + B x``, ``y = C z + D x`` (the suppressor's
    ``StateSpace``, e.g. a chain's or a deployment condition's ``state_space()``)."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray


def chain_injection_system(a_cl: np.ndarray, b: np.ndarray, f: LinearFilter) -> tuple[np.ndarray, np.ndarray]:
    """``injection`` mode with any linear filter ``f = (A_f, B_f, C_f, D_f)`` on the noise
    (``z+ = A_f z + B_f eta``, ``eta_f = C_f z + D_f eta``), state ``[x; z]``:
    ``[[A_cl, B C_f], [0, A_f]]``, noise input ``[B D_f; B_f]``. The paper's smoother as ``f``
    gives :func:`filtered_noise_system`."""
    af, bf, cf, df = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (f.a, f.b, f.c, f.d))
    n, nz = a_cl.shape[0], af.shape[0]
    a_aug = np.block([[a_cl, b @ cf], [np.zeros((nz, n)), af]]) if nz else a_cl
    g_aug = np.vstack([b @ df, bf]) if nz else b @ df
    return a_aug, g_aug


def command_mode_noise_input(b: np.ndarray, beta: float) -> np.ndarray:
    """Noise input matrix of the ``command``-mode augmented loop ``[x_t; u_app_{t-1}]``:
    ``u_t = (1 - beta) u_{t-1} + beta (J x_t + eta_t)`` puts ``beta eta`` into both blocks."""
    return np.vstack([beta * b, beta * np.eye(b.shape[1])])


def predicted_state_covariance(
    a_cl: np.ndarray,
    b: np.ndarray,
    noise_std: float,
    beta: float = 1.0,
    mode: str = "injection",
    a_aug_command: np.ndarray | None = None,
) -> np.ndarray:
    """Lyapunov prediction of the steady-state Sigma_x for white source noise of std
    ``noise_std`` per channel, unfiltered (beta = 1) or beta-filtered in the given mode."""
    n, m = b.shape
    w = noise_std**2 * np.eye(m)
    if beta == 1.0:
        return lyapunov_covariance(a_cl, b, w)
    if mode == "injection":
        a_aug, g_aug = filtered_noise_system(a_cl, b, beta)
    elif mode == "command":
        if a_aug_command is None:
            raise ValueError(
                "command mode needs the augmented closed loop "
                "(policy_node.linearise.command_mode_closed_loop)"
            )
        a_aug, g_aug = a_aug_command, command_mode_noise_input(b, beta)
    else:
        raise ValueError(f"mode {mode!r} unknown; expected injection or command")
    return lyapunov_covariance(a_aug, g_aug, w)[:n, :n]
