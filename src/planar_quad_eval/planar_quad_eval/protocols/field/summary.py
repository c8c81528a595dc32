"""``field_eval``'s numbers from its bags: each policy's mean over the fixed evaluation episodes
(the metrics of :mod:`analyzer_node.gym_metrics`, on the applied command), means over training
seeds with Student-t CIs, differences paired by seed (a method against PPO; a condition against
the same policy undeployed), our rows beside ASAP's Table 2, and the issue's questions answered
from the table. No rclpy.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy import stats

from analyzer_node.gym_bags import read_gym_bag
from analyzer_node.gym_metrics import episode_metrics
from planar_quad_eval.graph.contracts import RunRow
from planar_quad_eval.protocols.field.plan import FieldPlan, FieldRun
from planar_quad_eval.protocols.field.published import ASAP_PPO, BEST_PUBLISHED_SM

#: The metrics summarised per cell.
METRICS = ("return", "smoothness", "mean_abs_du", "clipped_fraction")
#: The return a deployed combination may lose against our own base (share of |base return|).
RETURN_LOSS = 0.05
#: The base method, against which methods are paired by seed.
BASE = "ppo"

Key = tuple[str, int, str, str]  # method, seed, condition, noise


def episode_table(plan: FieldPlan, rows: list[RunRow[FieldRun]]) -> dict[Key, list[dict[str, float]]]:
    """``{(method, seed, condition, noise): [metrics of each episode, in episode order]}``."""
    out: dict[Key, list[dict[str, float]]] = {}
    for row in rows:
        if not row.has_bag:
            continue
        episodes, _ = read_gym_bag(row.bag)
        r = row.run
        out[(r.method, r.seed, r.condition, r.noise)] = [
            episode_metrics(e.rewards, e.u_app, plan.low, plan.high)
            for e in sorted(episodes, key=lambda e: e.episode)
        ]
    return out


def t_interval(values: list[float] | np.ndarray, level: float = 0.95) -> dict[str, Any]:
    """Mean of ``values`` (one per training seed) with its Student-t CI (the seeds are few, and a
    percentile bootstrap of few values is too narrow)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"mean": math.nan, "ci": [math.nan, math.nan], "n": 0}
    mean = float(v.mean())
    if v.size == 1:
        return {"mean": mean, "ci": [mean, mean], "n": 1}
    half = float(stats.t.ppf(0.5 + level / 2, v.size - 1) * v.std(ddof=1) / math.sqrt(v.size))
    return {"mean": mean, "ci": [mean - half, mean + half], "n": int(v.size)}


def _per_seed(table: dict[Key, list[dict[str, float]]], method: str, cond: str, noise: str, metric: str):
    """``{seed: mean over its episodes}`` of one cell."""
    return {
        s: float(np.mean([e[metric] for e in eps]))
        for (m, s, c, n), eps in table.items()
        if m == method and c == cond and n == noise
    }


def _paired(a: dict[int, float], b: dict[int, float]) -> dict[str, Any]:
    """``a - b`` paired by seed, as a percentage of ``b``'s mean over the shared seeds."""
    seeds = sorted(set(a) & set(b))
    if not seeds:
        return {"mean": math.nan, "ci": [math.nan, math.nan], "n": 0}
    ref = float(np.mean([b[s] for s in seeds]))
    st = t_interval([a[s] - b[s] for s in seeds])
    scale = 100.0 / abs(ref) if ref else math.nan
    return {"mean": st["mean"] * scale, "ci": [c * scale for c in st["ci"]], "n": st["n"], "seeds": seeds}


def cells(plan: FieldPlan, table: dict[Key, list[dict[str, float]]]) -> dict[str, Any]:
    """``{noise: {condition: {method: {metric: mean, CI over seeds, per-seed values, episode std;
    vs_base and vs_none: paired changes}}}}``."""
    out: dict[str, Any] = {}
    for noise in plan.noises:
        for cond in plan.conditions():
            for method in plan.methods:
                entry: dict[str, Any] = {}
                for metric in METRICS:
                    per = _per_seed(table, method, cond, noise, metric)
                    if not per:
                        continue
                    pooled = [e[metric] for (m, _, c, n), eps in table.items()
                              if (m, c, n) == (method, cond, noise) for e in eps]  # fmt: skip
                    entry[metric] = {
                        **t_interval(list(per.values())),
                        "per_seed": per,
                        "episode_std": float(np.std(pooled, ddof=1)) if len(pooled) > 1 else math.nan,
                    }
                if not entry:
                    continue
                for metric in ("return", "smoothness"):
                    mine = _per_seed(table, method, cond, noise, metric)
                    if method != BASE:
                        entry[f"vs_base_{metric}_pct"] = _paired(
                            mine, _per_seed(table, BASE, cond, noise, metric)
                        )
                    if cond != "none":
                        entry[f"vs_none_{metric}_pct"] = _paired(
                            mine, _per_seed(table, method, "none", noise, metric)
                        )
                out.setdefault(noise, {}).setdefault(cond, {})[method] = entry
    return out


def reproduction(plan: FieldPlan, table: dict[Key, list[dict[str, float]]]) -> list[dict[str, Any]]:
    """Our undeployed, noise-free rows beside ASAP's Table 2: mean (std over every episode of
    every seed, as ASAP's tables give it), the published row, and where ours lies against it."""
    published = ASAP_PPO.get(plan.env_id, {})
    out = []
    for method in plan.methods:
        row: dict[str, Any] = {"method": method}
        for i, metric in enumerate(("return", "smoothness")):
            eps = [
                e[metric]
                for (m, _, c, n), ep in table.items()
                if (m, c, n) == (method, "none", "none")
                for e in ep
            ]
            seeds = _per_seed(table, method, "none", "none", metric)
            if not eps:
                continue
            ours = {
                "mean": float(np.mean(eps)),
                "std": float(np.std(eps, ddof=1)) if len(eps) > 1 else math.nan,
                "seed_ci": t_interval(list(seeds.values()))["ci"],
                "seeds": len(seeds),
                "episodes": len(eps),
            }
            pub = published.get(method)
            if pub is not None:
                p_mean, p_std = pub[2 * i], pub[2 * i + 1]
                ours |= {
                    "published": [p_mean, p_std],
                    "difference_in_published_std": (ours["mean"] - p_mean) / p_std,
                    "within_published_spread": abs(ours["mean"] - p_mean) <= p_std,
                    "published_mean_in_seed_ci": ours["seed_ci"][0] <= p_mean <= ours["seed_ci"][1],
                }
            row[metric] = ours
        out.append(row)
    return out


def answers(plan: FieldPlan, table: dict[Key, list[dict[str, float]]], noise: str) -> dict[str, Any]:
    """Under ``noise``: the best training-time method's Sm undeployed; the suppressor on the base
    policy (the smoothest condition within :data:`RETURN_LOSS` of the base's return); the same on
    top of every other method (paired by seed); the best deployed combination of any method and
    condition against the best published Sm."""

    def mean(method: str, cond: str, metric: str) -> float:
        per = _per_seed(table, method, cond, noise, metric)
        return float(np.mean(list(per.values()))) if per else math.nan

    base_ret = mean(BASE, "none", "return")
    floor = base_ret - RETURN_LOSS * abs(base_ret)
    combos = [
        (m, c) for m in plan.methods for c in plan.conditions() if math.isfinite(mean(m, c, "smoothness"))
    ]
    allowed = [(m, c) for m, c in combos if mean(m, c, "return") >= floor]

    def smoothest(pairs: list[tuple[str, str]]) -> dict[str, Any] | None:
        if not pairs:
            return None
        m, c = min(pairs, key=lambda mc: mean(mc[0], mc[1], "smoothness"))
        sm = _per_seed(table, m, c, noise, "smoothness")
        return {"method": m, "condition": c, "smoothness": t_interval(list(sm.values())),
                "return": t_interval(list(_per_seed(table, m, c, noise, "return").values()))}  # fmt: skip

    trained = [m for m in plan.methods if m != BASE and math.isfinite(mean(m, "none", "smoothness"))]
    out: dict[str, Any] = {
        "base_return": base_ret,
        "return_floor": floor,
        "best_training_method": smoothest([(m, "none") for m in trained]),
        "suppressor_on_base": smoothest(
            [(BASE, c) for c in plan.conditions() if c != "none" and (BASE, c) in allowed]
        ),
        "best_deployed": smoothest(allowed),
        "composition": {},
    }
    for method in plan.methods:
        own_floor = mean(method, "none", "return") - RETURN_LOSS * abs(mean(method, "none", "return"))
        ok = [c for c in plan.conditions() if c != "none" and mean(method, c, "return") >= own_floor]
        best = smoothest([(method, c) for c in ok])
        if best is not None:
            best["vs_none_smoothness_pct"] = _paired(
                _per_seed(table, method, best["condition"], noise, "smoothness"),
                _per_seed(table, method, "none", noise, "smoothness"),
            )
            out["composition"][method] = best
    pub = BEST_PUBLISHED_SM.get(plan.env_id)
    if pub is not None and out["best_deployed"] is not None:
        out["best_published"] = {"smoothness": pub[0], "source": pub[1],
                                 "reached": out["best_deployed"]["smoothness"]["mean"] <= pub[0]}  # fmt: skip
    return out


def summarise(plan: FieldPlan, rows: list[RunRow[FieldRun]]) -> dict[str, Any]:
    """The report's numbers (see the module docstring)."""
    table = episode_table(plan, rows)
    return {
        "cells": cells(plan, table),
        "reproduction": reproduction(plan, table),
        "answers": {noise: answers(plan, table, noise) for noise in plan.noises},
        "episodes": sum(len(e) for e in table.values()),
    }
