"""Offline analysis of recorded runs, no rclpy: per-condition metrics with bootstrap CIs,
paired white-vs-filtered reductions, and a Koopman/ALE surrogate beside the measurements.

Bags are streamed as complete episodes (:mod:`analyzer_node.episodes`), each reduced to a few
numbers at once. Reductions pair each filtered episode with the white episode of the same
(scenario, noise kind, noise level, seed, policy, episode); both pooled and per-episode forms
are reported (see :func:`reductions`). Results are typed (:mod:`analyzer_node.results`).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from analyzer_node import metrics
from analyzer_node.bag import BagError
from analyzer_node.episodes import RUN_FIELDS, BagScan, Block, iter_blocks
from analyzer_node.metrics import METRICS
from analyzer_node.results import Analysis, BagRecord, Group, MetricReduction, MetricStats, Reduction
from analyzer_node.structure import lyapunov_covariance, peak_gain, spectral_radius


def bootstrap_ci(
    values: np.ndarray, n_boot: int = 2000, seed: int = 0, level: float = 0.95
) -> tuple[float, float]:
    """Percentile bootstrap CI of the mean (seeded, so reports are reproducible)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan"), float("nan")
    if v.size == 1:
        return float(v[0]), float(v[0])
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, v.size, size=(n_boot, v.size))].mean(axis=1)
    a = (1 - level) / 2
    lo, hi = np.quantile(means, [a, 1 - a])
    return float(lo), float(hi)


def bootstrap_cis(
    rows: dict[str, np.ndarray], n_boot: int = 2000, seed: int = 0, level: float = 0.95
) -> dict[str, tuple[float, float]]:
    """:func:`bootstrap_ci` of several metrics over the same episodes: rows without NaN share
    one resampling (the same indices the single call draws, so the same result), the others
    are done one by one."""
    out: dict[str, tuple[float, float]] = {}
    full = {k: np.asarray(v, dtype=float) for k, v in rows.items()}
    same = [k for k, v in full.items() if v.size > 1 and np.all(np.isfinite(v))]
    if same:
        n = full[same[0]].size
        same = [k for k in same if full[k].size == n]
        idx = np.random.default_rng(seed).integers(0, n, size=(n_boot, n))
        a = (1 - level) / 2
        # each metric's means as the one-metric call draws them; the quantiles of all rows in
        # one call (the same order statistics and interpolation per row)
        means = np.stack([full[k][idx].mean(axis=1) for k in same])
        qs = np.quantile(means, [a, 1 - a], axis=1)
        for i, k in enumerate(same):
            out[k] = (float(qs[0, i]), float(qs[1, i]))
    for k, v in full.items():
        if k not in out:
            out[k] = bootstrap_ci(v, n_boot, seed, level)
    return out


class KoopmanAccumulator:
    """Streaming least squares for the linear surrogate ``x_{t+1} = K x_t + r_t`` (DMD with the
    state as observables): accumulates ``sum x x'``, ``sum y x'``, ``sum y y'``."""

    def __init__(self, n: int = 6) -> None:
        self.sxx = np.zeros((n, n))
        self.syx = np.zeros((n, n))
        self.syy = np.zeros((n, n))
        self.count = 0

    def add(self, states: np.ndarray) -> None:
        """One rollout's transitions, states ``(n+1, 6)``."""
        self.add_many(states[None])

    def add_many(self, states: np.ndarray) -> None:
        """The transitions of ``E`` rollouts of equal length, states ``(E, n+1, 6)``."""
        d = states.shape[-1]
        x, y = states[:, :-1].reshape(-1, d), states[:, 1:].reshape(-1, d)
        self.sxx += x.T @ x
        self.syx += y.T @ x
        self.syy += y.T @ y
        self.count += len(x)

    def fit(self) -> dict[str, Any]:
        if self.count < self.sxx.shape[0] + 1:
            return {
                "error": f"{self.count} transitions are too few to fit a {self.sxx.shape[0]}-state surrogate"
            }
        k = self.syx @ np.linalg.pinv(self.sxx)
        res = (self.syy - k @ self.syx.T - self.syx @ k.T + k @ self.sxx @ k.T) / self.count
        res = 0.5 * (res + res.T)
        out: dict[str, Any] = {
            "transitions": self.count,
            "K": k.tolist(),
            "eigenvalues": [[float(z.real), float(z.imag)] for z in np.linalg.eigvals(k)],
            "rho": spectral_radius(k),
            "residual_cov_trace": float(np.trace(res)),
        }
        if out["rho"] < 1:
            out["g_peak"] = peak_gain(k).value
            out["lyapunov_trace"] = float(np.trace(lyapunov_covariance(k, np.eye(k.shape[0]), res)))
        u, s, vt = np.linalg.svd(k)
        kp = u @ np.diag(np.minimum(s, 0.999)) @ vt  # projected: nearest matrix with ||K_p||_2 <= 0.999
        out["projected"] = {
            "max_singular_value_before": float(s[0]),
            "rho": spectral_radius(kp),
            "norm": float(np.linalg.norm(kp, 2)),
            "lyapunov_trace": float(np.trace(lyapunov_covariance(kp, np.eye(k.shape[0]), res))),
        }
        return out


@dataclass
class _GroupTally:
    """The episodes of one run condition while the bags are read."""

    run: dict[str, Any]
    horizon: int
    #: (episode, repeat) -> metrics; repeat > 0 for an episode another bag of the condition had
    episodes: dict[tuple[int, int], dict[str, float]] = field(default_factory=dict)
    aborted: list[int] = field(default_factory=list)
    bags: set[str] = field(default_factory=set)
    koopman: KoopmanAccumulator = field(default_factory=KoopmanAccumulator)

    def add(self, blk: Block, bag: str) -> list[int]:
        """Take a block's episodes; returns those this condition already had from another bag
        (two bags of the same labels and seed): both are kept, the later one as a repeat."""
        self.bags.add(bag)
        if blk.status[0] != "completed":
            self.aborted.extend(blk.episodes)
            return []
        m = metrics.block_metrics(blk.states, blk.u_app, blk.u_pi)
        repeated = []
        for i, e in enumerate(blk.episodes):
            key = (e, 0)
            while key in self.episodes:
                key = (e, key[1] + 1)
            if key[1]:
                repeated.append(e)
            self.episodes[key] = {k: float(v[i]) for k, v in m.items()}
        self.koopman.add_many(blk.states)
        return repeated

    def group(self, n_boot: int, seed: int) -> Group:
        eps = self.episodes
        vals = {m: np.array([eps[e][m] for e in sorted(eps)]) for m in METRICS}
        cis = bootstrap_cis(vals, n_boot, seed)
        stats = {
            m: MetricStats(float(np.nanmean(v)) if np.isfinite(v).any() else float("nan"), list(cis[m]))
            for m, v in vals.items()
        }
        return Group(
            **self.run,
            n_episodes=len(eps),
            aborted_episodes=sorted(self.aborted),
            horizon=self.horizon,
            bags=sorted(self.bags),
            metrics=stats,
            koopman=self.koopman.fit(),
            per_episode=eps,
        )


def _read_bag(bag: str | Path, tallies: dict[tuple, _GroupTally]) -> BagRecord:
    """Stream one bag's episodes into the tallies of their conditions."""
    scan = BagScan(str(bag))
    n_ep = 0
    repeated: list[int] = []
    try:
        for blk in iter_blocks(bag, scan):
            n_ep += len(blk.episodes)
            key = tuple(blk.run[f] for f in RUN_FIELDS)
            if key not in tallies:
                tallies[key] = _GroupTally({f: blk.run[f] for f in RUN_FIELDS}, blk.run["horizon"])
            repeated += tallies[key].add(blk, str(bag))
    except BagError as exc:
        scan.error = str(exc)
    if repeated:
        note = (
            f"episodes {sorted(set(repeated))[:10]} of the same labels and seed are also in another bag: "
            "both kept, as separate episodes"
        )
        scan.error = f"{scan.error}; {note}" if scan.error else note
    return BagRecord(scan.path, n_ep, scan.messages, scan.recovered, scan.error, scan.incomplete_episodes)


def analyze(bags: Iterable[str | Path], n_boot: int = 2000, seed: int = 0) -> Analysis:
    """Stream every bag and return what the report says (see :mod:`analyzer_node.report`)."""
    tallies: dict[tuple, _GroupTally] = {}
    records = [_read_bag(bag, tallies) for bag in bags]
    groups = [
        t.group(n_boot, seed) for _, t in sorted(tallies.items(), key=lambda kv: tuple(str(v) for v in kv[0]))
    ]
    return Analysis(records, groups, reductions(groups, n_boot, seed))


def _pair_key(g: Group) -> tuple:
    return (g.scenario, g.noise_kind, g.noise_level, g.seed, g.policy)


def _reduce(wv: np.ndarray, fv: np.ndarray) -> tuple[MetricReduction, np.ndarray]:
    pooled = float(metrics.reduction_pct(wv.mean(), fv.mean())) if wv.mean() != 0 else 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        per = np.where(wv != 0, metrics.reduction_pct(wv, fv), 0.0)
    return MetricReduction(float(wv.mean()), float(fv.mean()), pooled, float(per.mean())), per


def reductions(groups: list[Group], n_boot: int = 2000, seed: int = 0) -> list[Reduction]:
    """White vs filtered, paired by (scenario, noise kind, noise level, seed, policy, episode).

    ``pooled_pct`` = 100 (mean_white - mean_filtered) / mean_white over the paired episodes
    (each episode has the same number of steps, so this pools over rollouts and steps);
    ``per_episode_pct`` = mean over episodes of the per-episode reduction, with a bootstrap CI.
    """
    whites = {_pair_key(g): g for g in groups if g.condition == "white"}
    out = []
    for f in groups:
        w = whites.get(_pair_key(f))
        if f.condition == "white" or w is None:
            continue
        common = sorted(set(w.per_episode) & set(f.per_episode))
        row = Reduction(
            f.scenario,
            f.noise_kind,
            f.noise_level,
            f.seed,
            f.policy,
            f.beta,
            f.suppressor_mode,
            len(common),
            {},
        )
        pers = {}
        for m in METRICS:
            wv = np.array([w.per_episode[e][m] for e in common])
            fv = np.array([f.per_episode[e][m] for e in common])
            if not len(common) or not np.all(np.isfinite(wv)) or not np.all(np.isfinite(fv)):
                continue
            row.metrics[m], pers[m] = _reduce(wv, fv)
        for m, ci in bootstrap_cis(pers, n_boot, seed).items():
            row.metrics[m].per_episode_ci95 = list(ci)
        out.append(row)
    return out
