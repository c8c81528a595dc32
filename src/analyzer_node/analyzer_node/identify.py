"""The measured amplifier: ``x+ = A x + B u + c`` by least squares from recorded transitions, with
its residual, and the structure of the fitted A (G_peak, kappa(V), Kreiss constant, the Lyapunov
covariance of the residual), each with a bootstrap CI over episodes. No rclpy."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from analyzer_node.structure import (
    eigvec_condition,
    kreiss_constant,
    lyapunov_covariance,
    peak_gain,
    spectral_radius,
)


class IdentificationError(ValueError):
    """The data cannot identify A (and B): says which and why."""


@dataclass
class Fit:
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    residual_cov: np.ndarray
    r2: float
    transitions: int


def transitions(episodes: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stacked ``(x_k, u_k, x_{k+1})`` of episodes given as states ``(T+1, n)`` and commands
    ``(T, m)`` (``m`` may be 0)."""
    xs, us, ys = [], [], []
    for x, u in episodes:
        xs.append(x[:-1])
        us.append(u)
        ys.append(x[1:])
    return np.vstack(xs), np.vstack(us), np.vstack(ys)


def fit(episodes: list[tuple[np.ndarray, np.ndarray]], affine: bool = True) -> Fit:
    """Least squares of ``x+ = A x + B u (+ c)``; IdentificationError when there are too few
    transitions or the regressors do not vary enough to tell the parameters apart."""
    x, u, y = transitions(episodes)
    n, m = x.shape[1], u.shape[1]
    cols = [x, u] + ([np.ones((len(x), 1))] if affine else [])
    z = np.hstack(cols)
    p = z.shape[1]
    if len(z) < 2 * p:
        raise IdentificationError(
            f"too few samples: {len(z)} transitions for {p} unknowns per state (A {n}x{n}, B {n}x{m}"
            f"{', c' if affine else ''}); need at least {2 * p}"
        )
    scale = np.where(z.std(axis=0) > 0, z.std(axis=0), 1.0)
    sv = np.linalg.svd((z - (z.mean(axis=0) if affine else 0)) / scale, compute_uv=False)
    names = [f"x[{i}]" for i in range(n)] + [f"u[{j}]" for j in range(m)]
    flat = [names[i] for i in range(n + m) if z[:, i].std() < 1e-12 * max(1.0, abs(z[:, i]).max())]
    if flat:
        raise IdentificationError(
            f"no excitation: {', '.join(flat)} never vary, so their columns of A/B cannot be identified"
        )
    body = sv[: n + m] if affine else sv
    if body[-1] < 1e-9 * body[0]:
        raise IdentificationError(
            "no excitation: the states and commands move together (condition number "
            f"{body[0] / body[-1]:.1e}),"
            " so A and B cannot be told apart; excite the command independently of the state"
        )
    theta, *_ = np.linalg.lstsq(z, y, rcond=None)
    resid = y - z @ theta
    ss_tot = ((y - y.mean(axis=0)) ** 2).sum()
    return Fit(
        a=theta[:n].T,
        b=theta[n : n + m].T,
        c=theta[n + m].copy() if affine else np.zeros(n),
        residual_cov=np.cov(resid.T, ddof=p).reshape(n, n),
        r2=float(1 - (resid**2).sum() / ss_tot) if ss_tot > 0 else float("nan"),
        transitions=len(z),
    )


def structure(f: Fit) -> dict[str, Any]:
    """The fitted A's amplifier figures (G_peak, Kreiss and the Lyapunov covariance only when A
    is Schur-stable)."""
    rho = spectral_radius(f.a)
    out: dict[str, Any] = {"rho": rho, "kappa_v": eigvec_condition(f.a)}
    if rho < 1:
        out["g_peak"] = peak_gain(f.a).value
        out["kreiss"] = kreiss_constant(f.a).constant
        out["lyapunov_trace"] = float(np.trace(lyapunov_covariance(f.a, np.eye(len(f.a)), f.residual_cov)))
    return out


def measured_amplifier(
    episodes: list[tuple[np.ndarray, np.ndarray]], n_boot: int = 500, seed: int = 0, affine: bool = True
) -> dict[str, Any]:
    """The fit, its structure, and percentile bootstrap CIs of the structure over episodes
    (resampled with replacement; a resample that is unstable or unidentifiable is counted)."""
    f = fit(episodes, affine)
    out: dict[str, Any] = {
        "a": f.a.tolist(),
        "b": f.b.tolist(),
        "c": f.c.tolist(),
        "residual_cov": f.residual_cov.tolist(),
        "residual_cov_trace": float(np.trace(f.residual_cov)),
        "r2": f.r2,
        "transitions": f.transitions,
        **structure(f),
    }
    rng = np.random.default_rng(seed)
    reps: dict[str, list[float]] = {k: [] for k in ("rho", "kappa_v", "g_peak", "kreiss", "lyapunov_trace")}
    failed = 0
    for _ in range(n_boot if len(episodes) > 1 else 0):
        pick = [episodes[i] for i in rng.integers(0, len(episodes), len(episodes))]
        try:
            s = structure(fit(pick, affine))
        except (IdentificationError, ValueError, np.linalg.LinAlgError):
            failed += 1
            continue
        for k in reps:
            if k in s:
                reps[k].append(s[k])
    out["ci95"] = {
        k: [float(np.quantile(v, 0.025)), float(np.quantile(v, 0.975))] for k, v in reps.items() if v
    }
    out["bootstrap"] = {"resamples": n_boot if len(episodes) > 1 else 0, "failed": failed, "over": "episodes"}
    return out
