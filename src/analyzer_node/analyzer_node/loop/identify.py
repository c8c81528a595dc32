"""The measured amplifier: ``x+ = A x + B u + c`` by least squares from recorded transitions, with
its residual, and the structure of the fitted A (G_peak, kappa(V), Kreiss constant, the Lyapunov
covariance of the residual), each with a bootstrap CI over episodes. No rclpy."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from analyzer_node.loop.structure import (
    eigvec_condition,
    kreiss_constant,
    kreiss_refined,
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


@dataclass(frozen=True)
class Transitions:
    """One episode's transitions reduced to what the fit needs, so a bag's fit (and every
    bootstrap resample of its episodes) costs a few small QR factorisations, not a pass over the
    data: the R factor of ``[1, X, U, Y]`` (``R^T R`` is the data's cross-product matrix, and
    stacked R factors of episodes factor their union: ``R`` of ``[1 X U]`` below the first row
    is the R of the centred regressors), each regressor's largest magnitude, the count."""

    r: np.ndarray  # (min(T, 1 + 2n + m), 1 + 2n + m)
    absmax: np.ndarray  # (n + m,)
    n: int
    m: int
    count: int

    @staticmethod
    def of(x: np.ndarray, u: np.ndarray) -> Transitions:
        """States ``(T+1, n)``, commands ``(T, m)``."""
        t, n = len(x) - 1, x.shape[1]
        u = np.asarray(u, dtype=float).reshape(t, -1)
        z = np.hstack([np.ones((t, 1)), x[:-1], u, x[1:]])
        absmax = np.abs(z[:, 1 : 1 + n + u.shape[1]]).max(axis=0) if t else np.zeros(n + u.shape[1])
        return Transitions(np.asarray(np.linalg.qr(z, mode="r")), absmax, n, u.shape[1], t)


class TransitionSet:
    """Episodes' :class:`Transitions` kept compactly (each R factor's upper triangle, its
    regressors' magnitudes and count: about 1 KB an episode of a 6-state, 1-input system) in
    blocks of :attr:`BLOCK` episodes, and combined block by block (QR of the running R stacked
    on a block's), so a fit or a bootstrap resample (``weights``: each episode that many times)
    needs memory for one block, whatever the number of episodes."""

    BLOCK = 512

    def __init__(self, parts: list[Transitions] | None = None) -> None:
        self.blocks: list[np.ndarray] = []  # (BLOCK, k (k + 1) / 2) packed upper triangles
        self.absmax: list[np.ndarray] = []  # (BLOCK, n + m)
        self.counts: list[int] = []
        self.n = self.m = self.k = 0
        for part in parts or []:
            self.add(part)

    def __len__(self) -> int:
        return len(self.counts)

    def add(self, part: Transitions) -> None:
        if not self.counts:
            self.n, self.m, self.k = part.n, part.m, part.r.shape[1]
            self._tri = np.triu_indices(self.k)
        elif (part.n, part.m) != (self.n, self.m):
            raise ValueError(
                f"an episode of {part.n} states and {part.m} inputs among episodes of {self.n} and {self.m}"
            )
        i = len(self.counts) % self.BLOCK
        if i == 0:
            self.blocks.append(np.zeros((self.BLOCK, len(self._tri[0]))))
            self.absmax.append(np.zeros((self.BLOCK, self.n + self.m)))
        r = np.zeros((self.k, self.k))
        r[: len(part.r)] = part.r
        self.blocks[-1][i] = r[self._tri]
        self.absmax[-1][i] = part.absmax
        self.counts.append(part.count)

    def combined(self, weights: np.ndarray | None = None) -> Transitions:
        if not self.counts:
            raise IdentificationError("too few samples: no episode to fit")
        w_all = np.ones(len(self)) if weights is None else np.asarray(weights, dtype=float)
        counts = np.asarray(self.counts)
        r = np.zeros((0, self.k))
        absmax = np.full(self.n + self.m, -np.inf)
        for b, (packed, mags) in enumerate(zip(self.blocks, self.absmax, strict=True)):
            w = w_all[b * self.BLOCK : (b + 1) * self.BLOCK]
            keep = np.flatnonzero(w)
            if not keep.size:
                continue
            full = np.zeros((keep.size, self.k, self.k))
            full[:, self._tri[0], self._tri[1]] = packed[keep] * np.sqrt(w[keep])[:, None]
            r = np.asarray(np.linalg.qr(np.vstack([r, full.reshape(-1, self.k)]), mode="r"))
            absmax = np.maximum(absmax, mags[keep].max(axis=0))
        return Transitions(r, absmax, self.n, self.m, int(w_all @ counts))


def fit(episodes: list[tuple[np.ndarray, np.ndarray]], affine: bool = True) -> Fit:
    """Least squares of ``x+ = A x + B u (+ c)``; IdentificationError when there are too few
    transitions or the regressors do not vary enough to tell the parameters apart."""
    return fit_transitions(TransitionSet([Transitions.of(x, u) for x, u in episodes]), affine)


def fit_transitions(parts: TransitionSet, affine: bool = True, weights: np.ndarray | None = None) -> Fit:
    """:func:`fit` from episodes' :class:`Transitions` (weighted: a bootstrap resample). The same
    least squares solution as ``lstsq`` on the stacked transitions (to rounding), and the same
    checks on the same quantities, each read from the R factor."""
    d = parts.combined(weights)
    n, m, rows = d.n, d.m, d.count
    p = n + m + (1 if affine else 0)
    if rows < 2 * p:
        raise IdentificationError(
            f"too few samples: {rows} transitions for {p} unknowns per state (A {n}x{n}, B {n}x{m}"
            f"{', c' if affine else ''}); need at least {2 * p}"
        )
    r = np.zeros((1 + 2 * n + m, 1 + 2 * n + m))
    r[: len(d.r)] = d.r
    # centred columns: R below its first row (the ones column's direction taken out)
    centred = np.sqrt((r[1:, 1:] ** 2).sum(axis=0))  # || column - its mean ||
    std = centred / np.sqrt(rows)
    names = [f"x[{i}]" for i in range(n)] + [f"u[{j}]" for j in range(m)]
    flat = [names[i] for i in range(n + m) if std[i] < 1e-12 * max(1.0, d.absmax[i])]
    if flat:
        raise IdentificationError(
            f"no excitation: {', '.join(flat)} never vary, so their columns of A/B cannot be identified"
        )
    scale = np.where(std[: n + m] > 0, std[: n + m], 1.0)
    if affine:
        reg = r[1 : 1 + n + m, 1 : 1 + n + m]  # the R of the centred regressors
        full = r
    else:  # the regressors as they are: the R of [X U Y] from the R of [1 X U Y]
        full = np.asarray(np.linalg.qr(r[:, 1:], mode="r"))
        reg = full[: n + m, : n + m]
    body = np.linalg.svd(reg / np.sqrt(rows) / scale, compute_uv=False)
    if body[-1] < 1e-9 * body[0]:
        raise IdentificationError(
            "no excitation: the states and commands move together (condition number "
            f"{body[0] / body[-1]:.1e}),"
            " so A and B cannot be told apart; excite the command independently of the state"
        )
    theta = np.linalg.solve(full[:p, :p], full[:p, p:])  # (p, n): [c;] A^T; B^T
    ryy = full[p:, p:]
    cross = ryy.T @ ryy  # sum of resid resid^T
    if not affine:  # the residual's mean, from the column sums in R's first row
        sums = r[0, 0] * r[0, 1:]
        mean = (sums[n + m :] - sums[: n + m] @ theta) / rows
        cross = cross - rows * np.outer(mean, mean)
    lead = 1 if affine else 0
    ss_tot = float((r[1:, 1 + n + m :] ** 2).sum())
    return Fit(
        a=theta[lead : lead + n].T,
        b=theta[lead + n : lead + n + m].T,
        c=theta[0].copy() if affine else np.zeros(n),
        residual_cov=(cross / (rows - p)).reshape(n, n),
        r2=float(1 - np.trace(ryy.T @ ryy) / ss_tot) if ss_tot > 0 else float("nan"),
        transitions=rows,
    )


def structure(f: Fit, kreiss_from: complex | None = None) -> dict[str, Any]:
    """The fitted A's amplifier figures (G_peak, Kreiss and the Lyapunov covariance only when A
    is Schur-stable). ``kreiss_from``: refine the Kreiss constant from this point only (a
    bootstrap resample, from the full fit's maximiser) instead of searching the whole exterior."""
    rho = spectral_radius(f.a)
    out: dict[str, Any] = {"rho": rho, "kappa_v": eigvec_condition(f.a)}
    if rho < 1:
        out["g_peak"] = peak_gain(f.a).value
        k = kreiss_constant(f.a) if kreiss_from is None else kreiss_refined(f.a, [kreiss_from])
        out["kreiss"], out["kreiss_z"] = k.constant, k.z
        out["lyapunov_trace"] = float(np.trace(lyapunov_covariance(f.a, np.eye(len(f.a)), f.residual_cov)))
    return out


def measured_amplifier(
    episodes: TransitionSet | list[Transitions] | list[tuple[np.ndarray, np.ndarray]],
    n_boot: int = 500,
    seed: int = 0,
    affine: bool = True,
) -> dict[str, Any]:
    """The fit, its structure, and percentile bootstrap CIs of the structure over episodes
    (resampled with replacement; a resample that is unstable or unidentifiable is counted).
    Episodes as a :class:`TransitionSet`, :class:`Transitions` or ``(states, commands)`` pairs."""
    parts = (
        episodes
        if isinstance(episodes, TransitionSet)
        else TransitionSet([e if isinstance(e, Transitions) else Transitions.of(*e) for e in episodes])
    )
    f = fit_transitions(parts, affine)
    s = structure(f)
    z = s.pop("kreiss_z", None)
    out: dict[str, Any] = {
        "a": f.a.tolist(),
        "b": f.b.tolist(),
        "c": f.c.tolist(),
        "residual_cov": f.residual_cov.tolist(),
        "residual_cov_trace": float(np.trace(f.residual_cov)),
        "r2": f.r2,
        "transitions": f.transitions,
        **s,
    }
    rng = np.random.default_rng(seed)
    reps: dict[str, list[float]] = {k: [] for k in ("rho", "kappa_v", "g_peak", "kreiss", "lyapunov_trace")}
    failed = 0
    for _ in range(n_boot if len(parts) > 1 else 0):
        counts = np.bincount(rng.integers(0, len(parts), len(parts)), minlength=len(parts))
        try:
            b = structure(fit_transitions(parts, affine, counts), z)
        except (IdentificationError, ValueError, np.linalg.LinAlgError):
            failed += 1
            continue
        for k in reps:
            if k in b:
                reps[k].append(b[k])
    out["ci95"] = {
        k: [float(np.quantile(v, 0.025)), float(np.quantile(v, 0.975))] for k, v in reps.items() if v
    }
    out["bootstrap"] = {
        "resamples": n_boot if len(parts) > 1 else 0,
        "failed": failed,
        "over": "episodes",
        "kreiss": "each resample's refined from the full fit's maximiser",
    }
    return out
