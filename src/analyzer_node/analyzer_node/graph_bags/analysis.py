"""Offline analysis of recorded runs, no rclpy: per-condition metrics with bootstrap CIs,
paired white-vs-filtered reductions, and a Koopman/ALE surrogate beside the measurements.

Bags are streamed as complete episodes (:mod:`analyzer_node.graph_bags.episodes`), each reduced
to a few numbers at once, on every core (:mod:`analyzer_node.graph_bags.parallel`). Reductions
pair each filtered episode with the white episode of the same (scenario, noise kind, noise
level, seed, policy, episode); both pooled and per-episode forms are reported (see
:func:`_reduction`); the CIs are :mod:`analyzer_node.statistics`'. Results are typed
(:mod:`analyzer_node.graph_bags.results`).
"""

from __future__ import annotations

import struct
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from analyzer_node import metrics
from analyzer_node.bag import BagError
from analyzer_node.graph_bags.episodes import RUN_FIELDS, BagScan, Block, iter_blocks
from analyzer_node.graph_bags.parallel import mapper
from analyzer_node.graph_bags.results import (
    Analysis,
    BagRecord,
    Group,
    MetricReduction,
    MetricStats,
    Reduction,
)
from analyzer_node.loop.structure import lyapunov_covariance, peak_gain, spectral_radius
from analyzer_node.metrics import METRICS
from analyzer_node.statistics import bootstrap_cis


class KoopmanAccumulator:
    """Streaming least squares for the linear surrogate ``x_{t+1} = K x_t + r_t`` (DMD with the
    state as observables): accumulates ``sum x x'``, ``sum y x'``, ``sum y y'``."""

    def __init__(self, n: int = 6) -> None:
        self.sxx = np.zeros((n, n))
        self.syx = np.zeros((n, n))
        self.syy = np.zeros((n, n))
        self.count = 0

    @staticmethod
    def sums(states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """``(sum x x', sum y x', sum y y', count)`` of rollouts ``(E, n+1, 6)``, to add later."""
        d = states.shape[-1]
        x, y = states[:, :-1].reshape(-1, d), states[:, 1:].reshape(-1, d)
        return x.T @ x, y.T @ x, y.T @ y, len(x)

    def add_sums(self, sxx: np.ndarray, syx: np.ndarray, syy: np.ndarray, count: int) -> None:
        self.sxx += sxx
        self.syx += syx
        self.syy += syy
        self.count += count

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
    """The episodes of one run condition while the bags are read: each block's metric matrix
    (episodes x :data:`METRICS`) and where each episode's row is."""

    run: dict[str, Any]
    horizon: int
    #: (episode, repeat) -> row of :meth:`matrix`; repeat > 0 for an episode another bag of the
    #: condition had too
    index: dict[tuple[int, int], int] = field(default_factory=dict)
    rows: list[np.ndarray] = field(default_factory=list)
    aborted: list[int] = field(default_factory=list)
    bags: set[str] = field(default_factory=set)
    koopman: KoopmanAccumulator = field(default_factory=KoopmanAccumulator)

    def add(self, blk: _BlockSummary, bag: str) -> list[int]:
        """Take a block's episodes; returns those this condition already had from another bag
        (two bags of the same labels and seed): both are kept, the later one as a repeat."""
        self.bags.add(bag)
        if blk.values is None or blk.koopman is None:
            self.aborted.extend(blk.episodes)
            return []
        repeated = []
        for e in blk.episodes:
            key = (e, 0)
            while key in self.index:
                key = (e, key[1] + 1)
            if key[1]:
                repeated.append(e)
            self.index[key] = len(self.index)
        self.rows.append(blk.values)
        self.koopman.add_sums(*blk.koopman)
        return repeated

    def matrix(self) -> np.ndarray:
        """Every episode's metrics, ``(episodes, len(METRICS))``, rows as :attr:`index` says."""
        return np.concatenate(self.rows) if self.rows else np.zeros((0, len(METRICS)))

    def table(self, keys: list[tuple[int, int]]) -> np.ndarray:
        """The metrics (rows, :data:`METRICS` order) over the episodes ``keys`` (columns, in that
        order), each row contiguous."""
        return np.ascontiguousarray(self.matrix()[[self.index[k] for k in keys]].T)

    def group(self, n_boot: int, seed: int) -> Group:
        table = self.table(sorted(self.index))
        cis = bootstrap_cis(dict(zip(METRICS, table, strict=True)), n_boot, seed)
        # np.nanmean of each row (its sum and count, row by row), NaN without a finite value
        seen = np.isfinite(table).any(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            means = np.where(seen, np.nansum(table, axis=1), np.nan) / (~np.isnan(table)).sum(axis=1)
        stats = {m: MetricStats(float(means[j]), list(cis[m])) for j, m in enumerate(METRICS)}
        return Group(
            **self.run,
            n_episodes=len(self.index),
            aborted_episodes=sorted(self.aborted),
            horizon=self.horizon,
            bags=sorted(self.bags),
            metrics=stats,
            koopman=self.koopman.fit(),
        )


@dataclass
class _BlockSummary:
    """What the analysis keeps of a block: its condition, its episodes' metrics (a matrix
    episodes x :data:`METRICS`) and its Koopman sums, both None for aborted ones. Small, so a
    worker process can send it back."""

    key: tuple
    run: dict[str, Any]
    episodes: list[int]
    values: np.ndarray | None
    koopman: tuple[np.ndarray, np.ndarray, np.ndarray, int] | None


def _summarise(blk: Block) -> _BlockSummary:
    key = tuple(blk.run[f] for f in RUN_FIELDS)
    run = dict(blk.run)
    if blk.status[0] != "completed":
        return _BlockSummary(key, run, list(blk.episodes), None, None)
    m = metrics.block_metrics(blk.states, blk.u_app, blk.u_pi)
    values = np.column_stack([np.asarray(m[k], dtype=float) for k in METRICS])
    return _BlockSummary(key, run, list(blk.episodes), values, KoopmanAccumulator.sums(blk.states))


def _scan_bag(bag: str | Path) -> tuple[BagScan, list[_BlockSummary]]:
    """One bag read and reduced to block summaries (runs in a worker process)."""
    scan = BagScan(str(bag))
    blocks: list[_BlockSummary] = []
    try:
        blocks.extend(_summarise(blk) for blk in iter_blocks(bag, scan))
    except BagError as exc:
        scan.error = str(exc)
    except (ValueError, struct.error) as exc:  # a record that does not decode: keep what came before
        scan.error = (
            f"an undecodable record after {scan.messages} messages ({exc}); the episodes before it are kept"
        )
    return scan, blocks


def _merge_bag(
    bag: str | Path, scan: BagScan, blocks: list[_BlockSummary], tallies: dict[tuple, _GroupTally]
) -> BagRecord:
    """A read bag's episodes into the tallies of their conditions, in bag order."""
    n_ep = 0
    repeated: list[int] = []
    for blk in blocks:
        n_ep += len(blk.episodes)
        if blk.key not in tallies:
            tallies[blk.key] = _GroupTally({f: blk.run[f] for f in RUN_FIELDS}, blk.run["horizon"])
        repeated += tallies[blk.key].add(blk, str(bag))
    if repeated:
        note = (
            f"episodes {sorted(set(repeated))[:10]} of the same labels and seed are also in another bag: "
            "both kept, as separate episodes"
        )
        scan.error = f"{scan.error}; {note}" if scan.error else note
    return BagRecord(scan.path, n_ep, scan.messages, scan.recovered, scan.error, scan.incomplete_episodes)


def _pair_key(run: dict[str, Any]) -> tuple:
    """What a filtered group is paired with a white group by."""
    return (run["scenario"], run["noise_kind"], run["noise_level"], run["seed"], run["policy"])


def _conditions(
    tallies: list[_GroupTally], n_boot: int, seed: int
) -> tuple[list[Group], list[Reduction | None]]:
    """The groups of one pairing key (scenario, noise kind and level, seed, policy), in order,
    and for each the reduction against the key's white group (None for white groups, or
    without one; the last white group of the key when there are several)."""
    groups = [t.group(n_boot, seed) for t in tallies]
    whites = [i for i, g in enumerate(groups) if g.condition == "white"]
    out: list[Reduction | None] = []
    for f, tally in zip(groups, tallies, strict=True):
        if f.condition == "white" or not whites:
            out.append(None)
            continue
        out.append(_reduction(tallies[whites[-1]], f, tally, n_boot, seed))
    return groups, out


def analyze(
    bags: Iterable[str | Path], n_boot: int = 2000, seed: int = 0, jobs: int | None = None
) -> Analysis:
    """Stream every bag and return what the report says (see :mod:`analyzer_node.analyze_cli`).

    ``jobs`` worker processes read the bags, then bootstrap the groups and reductions of each
    pairing key (None: every core this process may use; see :mod:`analyzer_node.graph_bags.parallel`).
    Results are put back in order, so they are the same for any ``jobs``.
    """
    bags = list(bags)
    tallies: dict[tuple, _GroupTally] = {}
    with mapper(jobs, len(bags)) as pmap:
        records = [
            _merge_bag(b, scan, blocks, tallies)
            for b, (scan, blocks) in zip(bags, pmap(_scan_bag, bags), strict=True)
        ]
        ordered = [t for _, t in sorted(tallies.items(), key=lambda kv: tuple(str(v) for v in kv[0]))]
        keys: dict[tuple, list[int]] = {}
        for i, t in enumerate(ordered):
            keys.setdefault(_pair_key(t.run), []).append(i)
        tasks = [[ordered[i] for i in idx] for idx in keys.values()]
        done: dict[int, tuple[Group, Reduction | None]] = {}
        for idx, (gs, rs) in zip(
            keys.values(), pmap(_conditions, tasks, [n_boot] * len(tasks), [seed] * len(tasks)), strict=True
        ):
            done.update(zip(idx, zip(gs, rs, strict=True), strict=True))
    groups = [done[i][0] for i in range(len(ordered))]
    reds = [done[i][1] for i in range(len(ordered))]
    return Analysis(records, groups, [r for r in reds if r is not None])


def _reduction(white: _GroupTally, f: Group, filtered: _GroupTally, n_boot: int, seed: int) -> Reduction:
    """Filtered group ``f`` (its episodes in ``filtered``) against the white group's episodes,
    paired by (episode, repeat).

    ``pooled_pct`` = 100 (mean_white - mean_filtered) / mean_white over the paired episodes
    (each episode has the same number of steps, so this pools over rollouts and steps);
    ``per_episode_pct`` = mean over episodes of the per-episode reduction, with a bootstrap CI.
    """
    common = sorted(set(white.index) & set(filtered.index))
    row = Reduction(
        f.scenario, f.noise_kind, f.noise_level, f.seed, f.policy, f.beta, f.suppressor_mode, len(common), {}
    )
    if not common:
        return row
    # every metric at once, row by row: each row's values are the one-metric computation's
    w, fl = white.table(common), filtered.table(common)
    usable = np.isfinite(w).all(axis=1) & np.isfinite(fl).all(axis=1)
    w_mean, f_mean = w.mean(axis=1), fl.mean(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        pooled = np.asarray(metrics.reduction_pct(w_mean, f_mean))
        per = np.where(w != 0, metrics.reduction_pct(w, fl), 0.0)
    per_mean = per.mean(axis=1)
    pers = {}
    for j, m in enumerate(METRICS):
        if usable[j]:
            p = float(pooled[j]) if w_mean[j] != 0 else 0.0
            row.metrics[m] = MetricReduction(float(w_mean[j]), float(f_mean[j]), p, float(per_mean[j]))
            pers[m] = per[j]
    for m, ci in bootstrap_cis(pers, n_boot, seed).items():
        row.metrics[m].per_episode_ci95 = list(ci)
    return row
