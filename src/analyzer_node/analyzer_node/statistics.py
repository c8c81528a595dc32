"""Bootstrap statistics of the reports, no rclpy: percentile CIs of a statistic over rollouts
(one or many metrics at once, the resampling indices shared and bounded in memory) and the
two-level bootstrap over training seeds, then rollouts. Shared by the graph's bag analysis, a
foreign bag's and the protocols' summaries.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np


def _draw(seed: int, n: int, n_boot: int) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, n, size=(n_boot, n))


_draw_kept = functools.lru_cache(maxsize=8)(_draw)


_DRAW_FLOATS = 2_000_000  # bootstrap indices drawn at once at most (16 MB)


def _resample(seed: int, n: int, n_boot: int) -> np.ndarray:
    """The bootstrap's indices ``(n_boot, n)`` for ``seed``. Most groups have as many episodes,
    so a draw of up to 16 MB is kept (read-only) and handed to the next call of the same size."""
    if n * n_boot > _DRAW_FLOATS:
        return _draw(seed, n, n_boot)
    idx = _draw_kept(seed, n, n_boot)
    idx.flags.writeable = False
    return idx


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
    # more than one draw's worth: drawn and averaged by blocks of rows (memory bounded; numpy's
    # integers stream by row, so the same indices as one draw and the same row means)
    rows, rng = max(1, _DRAW_FLOATS // v.size), np.random.default_rng(seed)
    draws = (rng.integers(0, v.size, (min(rows, n_boot - i), v.size)) for i in range(0, n_boot, rows))
    big = v.size * n_boot > _DRAW_FLOATS
    means = (
        np.concatenate([v[d].mean(axis=1) for d in draws])
        if big
        else v[_resample(seed, v.size, n_boot)].mean(axis=1)
    )
    a = (1 - level) / 2
    lo, hi = np.quantile(means, [a, 1 - a])
    return float(lo), float(hi)


def two_level_bootstrap(
    groups: list[tuple[np.ndarray, ...]],
    statistic: Callable[..., np.ndarray],
    n_boot: int = 1000,
    seed: int = 0,
    level: float = 0.95,
) -> tuple[float, float, float]:
    """The mean over groups (training seeds) of ``statistic(*arrays)`` of each group's paired
    rollout arrays, and its percentile CI from a two-level bootstrap: the groups resampled with
    replacement, then the rollouts within each drawn group (the same rows of every array:
    paired). ``statistic`` reduces the last axis (e.g. ``lambda a: a.mean(-1)``). Returns
    ``(estimate, lo, hi)``; one group gives the rollout-level CI of that group alone."""
    groups = [tuple(np.asarray(x, dtype=float) for x in g) for g in groups if len(g[0])]
    if not groups:
        return float("nan"), float("nan"), float("nan")
    est = float(np.mean([statistic(*g) for g in groups]))
    rng = np.random.default_rng(seed)
    k = len(groups)
    # slot j of replicate b holds group pick[b, j] with its own rollout resample
    pick = rng.integers(0, k, size=(n_boot, k)) if k > 1 else np.zeros((n_boot, 1), dtype=int)
    per_slot = np.empty((n_boot, k))
    for gi, g in enumerate(groups):
        idx = rng.integers(0, len(g[0]), size=(n_boot, k, len(g[0])))
        vals = np.asarray(statistic(*(x[idx] for x in g)))  # (n_boot, k)
        per_slot = np.where(pick == gi, vals, per_slot)
    draws = per_slot.mean(axis=1)
    a = (1 - level) / 2
    lo, hi = np.nanquantile(draws, [a, 1 - a])
    return est, float(lo), float(hi)


_GATHER_FLOATS = 4_000_000  # 32 MB of resampled values at most per gather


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
        idx = _resample(seed, n, n_boot)
        a = (1 - level) / 2
        # every metric's resampled means in one gather: np.take lays the copy out C-contiguous,
        # so each row's mean is the one-metric call's bit for bit (a slice-then-index gather is
        # strided and sums in another order); rows in chunks of at most _GATHER_FLOATS values.
        # The quantiles of all rows in one call (the same order statistics per row).
        stacked = np.stack([full[k] for k in same])
        per_gather = max(1, _GATHER_FLOATS // idx.size)
        means = np.concatenate(
            [
                np.take(stacked[i : i + per_gather], idx, axis=1).mean(axis=2)
                for i in range(0, len(same), per_gather)
            ]
        )
        qs = np.quantile(means, [a, 1 - a], axis=1)
        for i, k in enumerate(same):
            out[k] = (float(qs[0, i]), float(qs[1, i]))
    for k, v in full.items():
        if k not in out:
            out[k] = bootstrap_ci(v, n_boot, seed, level)
    return out
