"""The head-to-head from its bags: per-rollout metrics (``analyzer_node.metrics``), the
leaderboard (method x deployment condition), the composition table (what a deployment filter
still removes on top of each training method, paired over common random numbers), each
policy's spatial smoothness and the linearised loop of every (policy, filter, plant).

Statistics run over training seeds as well as rollouts: every figure is the mean over the
training seeds of the per-seed value, its 95 % CI from a two-level bootstrap (seeds, then
rollouts; :func:`analyzer_node.statistics.two_level_bootstrap`). Pooling over plants: each
training seed's rollouts of the four plants together (equal counts), so a pooled mean is the
average over plants. Aborted rollouts are counted, never averaged in.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from analyzer_node.graph_bags.episodes import iter_blocks
from analyzer_node.metrics import block_metrics, policy_spatial_smoothness, return_of_cost
from analyzer_node.statistics import two_level_bootstrap
from planar_quad_eval.graph.contracts import RunRow
from planar_quad_eval.protocols.h2h.plan import H2HPlan, H2HRun, conditions

#: Per-rollout metrics the head-to-head reports (analyzer_node.metrics names, plus the return).
H2H_METRICS = (
    "tracking_cost",
    "episode_return",
    "caps_smoothness",
    "caps_smoothness_nyquist",
    "action_var",
    "trace_sigma_x",
    "state_rms",
    "position_rms",
    "pitch_rms",
    "control_rms",
    "mean_abs_du",
    "mean_abs_d2u",
)
#: The leaderboard's columns and the composition table's reductions.
LEADERBOARD = ("tracking_cost", "caps_smoothness", "action_var", "trace_sigma_x")
COMPOSITION = ("action_var", "trace_sigma_x", "caps_smoothness", "tracking_cost")


def _mean(a: np.ndarray) -> np.ndarray:
    return a.mean(axis=-1)


def _reduction(w: np.ndarray, f: np.ndarray) -> np.ndarray:
    return 100.0 * (1.0 - f.mean(axis=-1) / w.mean(axis=-1))


def bag_table(bag: str | Path, dt: float) -> dict[str, Any]:
    """One run's completed rollouts keyed ``(seed, episode)``: each metric per rollout, and the
    aborted rollouts' keys."""
    keys: list[tuple[int, int]] = []
    values: dict[str, list[np.ndarray]] = defaultdict(list)
    aborted: list[tuple[int, int]] = []
    for blk in iter_blocks(bag):
        seed = int(blk.run["seed"])
        done = [i for i, st in enumerate(blk.status) if st == "completed"]
        aborted += [(seed, int(blk.episodes[i])) for i, st in enumerate(blk.status) if st != "completed"]
        if not done:
            continue
        m = block_metrics(blk.states[done], blk.u_app[done], None if blk.u_pi is None else blk.u_pi[done])
        m["episode_return"] = return_of_cost(m["tracking_cost"], blk.u_app.shape[1], dt)
        for k in H2H_METRICS:
            values[k].append(np.asarray(m[k], dtype=float))
        keys += [(seed, int(blk.episodes[i])) for i in done]
    return {
        "keys": keys,
        "metrics": {k: np.concatenate(v) if v else np.zeros(0) for k, v in values.items()},
        "aborted": aborted,
    }


def _rows(tables: list[dict[str, Any]], keys: list[tuple]) -> list[tuple[dict[str, Any], np.ndarray]]:
    """Each run's table (one plant) with the rows of the ``(plant, seed, episode)`` keys it holds,
    in the keys' order: found once per cell, then every metric is taken by them."""
    out = []
    for tab in tables:
        pos = {k: i for i, k in enumerate(tab["keys"])}
        out.append((tab, np.array([pos[k[1:]] for k in keys if k[0] == tab["plant"]], dtype=int)))
    return out


def _aligned(rows: list[tuple[dict[str, Any], np.ndarray]], metric: str) -> np.ndarray:
    """One metric over the rows of :func:`_rows` (plants in turn)."""
    parts = [tab["metrics"][metric][idx] for tab, idx in rows]
    return np.concatenate(parts) if parts else np.zeros(0)


def _common_keys(tables: list[dict[str, Any]]) -> set[tuple]:
    return {(t["plant"], *k) for t in tables for k in t["keys"]}


#: Each run's per-rollout table, by its run.
Tables = dict[H2HRun, dict[str, Any]]


def _cell(
    tables: Tables, method: str, ts: int, cond: str, nl: float, plants: list[str]
) -> list[dict[str, Any]]:
    return [tables[k] for p in plants if (k := H2HRun(method, ts, cond, p, nl)) in tables]


def _board_row(plan: H2HPlan, tables: Tables, m: str, c: str, nl: float, plants: list[str], n_boot: int):
    """One leaderboard row: every metric over training seeds and rollouts, or None (no runs)."""
    groups: dict[str, list] = {k: [] for k in H2H_METRICS}
    aborted = n = 0
    for ts in plan.train_seeds:
        tabs = _cell(tables, m, ts, c, nl, plants)
        if not tabs:
            continue
        keys = sorted(_common_keys(tabs))
        aborted += sum(len(t["aborted"]) for t in tabs)
        n += len(keys)
        rows = _rows(tabs, keys)
        for k in H2H_METRICS:
            groups[k].append((_aligned(rows, k),))
    if not n:
        return None
    row: dict[str, Any] = {"method": m, "condition": c, "noise_level": nl, "rollouts": n, "aborted": aborted}
    for k in H2H_METRICS:
        est, lo, hi = two_level_bootstrap(groups[k], _mean, n_boot, seed=17)
        row[k] = {"mean": est, "ci": [lo, hi]}
    return row


def leaderboard(plan: H2HPlan, tables: Tables, plants: list[str], n_boot: int) -> list[dict[str, Any]]:
    """Method x condition x noise level over ``plants``."""
    rows = (
        _board_row(plan, tables, m, c, nl, plants, n_boot)
        for m in plan.methods
        for c in plan.conditions
        for nl in plan.noise_levels
    )
    return [r for r in rows if r is not None]


def _composition_row(plan: H2HPlan, tables: Tables, m: str, c: str, nl: float, n_boot: int):
    pairs: dict[str, list] = {k: [] for k in COMPOSITION}
    n = 0
    for ts in plan.train_seeds:
        w, f = _cell(tables, m, ts, "none", nl, plan.scenarios), _cell(tables, m, ts, c, nl, plan.scenarios)
        if not w or not f:
            continue
        keys = sorted(_common_keys(w) & _common_keys(f))  # completed under both
        n += len(keys)
        rw, rf = _rows(w, keys), _rows(f, keys)
        for k in COMPOSITION:
            pairs[k].append((_aligned(rw, k), _aligned(rf, k)))
    if not n:
        return None
    row: dict[str, Any] = {"method": m, "condition": c, "noise_level": nl, "paired_rollouts": n}
    for k in COMPOSITION:
        est, lo, hi = two_level_bootstrap(pairs[k], _reduction, n_boot, seed=23)
        row[f"{k}_reduction_pct"] = {"mean": est, "ci": [lo, hi]}
    return row


def composition(plan: H2HPlan, tables: Tables, n_boot: int) -> list[dict[str, Any]]:
    """Each filter against no filter, for each method and noise level, paired per rollout."""
    if "none" not in plan.conditions:
        return []
    rows = (
        _composition_row(plan, tables, m, c, nl, n_boot)
        for m in plan.methods
        for c in plan.conditions
        if c != "none"
        for nl in plan.noise_levels
    )
    return [r for r in rows if r is not None]


def summarise(plan: H2HPlan, rows: list[RunRow[H2HRun]], n_boot: int = 1000) -> dict[str, Any]:
    """The head-to-head from the runs' bags (``rows``: the backends' run rows)."""
    from quad_sim.scenarios import get_scenario

    dt = get_scenario(plan.scenarios[0]).dt
    tables: Tables = {}
    for r in rows:
        if not r.has_bag:
            continue
        tab = bag_table(r.bag, dt)
        tab["plant"] = r.run.scenario
        tables[r.run] = tab
    return {
        "metrics": list(H2H_METRICS),
        "pooling": "mean over training seeds of each seed's mean over its rollouts of every plant "
        "(equal counts: the average over plants); 95 % CI: two-level bootstrap, training seeds then "
        "rollouts; aborted rollouts counted, not averaged in",
        "leaderboard": leaderboard(plan, tables, plan.scenarios, n_boot),
        "per_scenario": {sc: leaderboard(plan, tables, [sc], n_boot) for sc in plan.scenarios},
        "composition": composition(plan, tables, n_boot),
        "spatial_smoothness": spatial_smoothness(plan, rows),
        "structure": structure(plan),
    }


#: Per-dimension perturbation of the spatial smoothness probe: CAPS's training sigma.
def _probe_sigma() -> np.ndarray:
    from policy_training.method_table import CAPS_SIGMA

    return np.asarray(CAPS_SIGMA, dtype=float)


def spatial_smoothness(plan: H2HPlan, rows: list[RunRow[H2HRun]]) -> list[dict[str, Any]]:
    """``E ||pi(s + d) - pi(s)|| / ||d||`` of every policy over the states it visited on the
    first plant without a filter at the lowest noise (its own deployment, from the bag); a memory
    policy's smoothed command is held at the value it had at that state (rebuilt from the bag's
    policy commands)."""
    from policy_node.policies import policy_from_params
    from quad_sim.scenarios import get_scenario

    want = (plan.conditions[0], plan.scenarios[0], min(plan.noise_levels))
    out = []
    for r in rows:
        if (r.run.condition, r.run.scenario, r.run.noise_level) != want or not r.has_bag:
            continue
        params = plan.policy(r.run.method, r.run.train_seed).node_params()
        policy = policy_from_params(params, get_scenario(r.run.scenario))
        states, mem = [], []
        for blk in iter_blocks(r.bag):
            states.append(blk.states[:, :-1].reshape(-1, blk.states.shape[2]))
            if getattr(policy, "jacobians", None) is not None and blk.u_pi is not None:
                mem.append(policy.memory_trace(blk.u_pi).reshape(-1, 2))
        s = np.concatenate(states)
        if mem:
            y = np.concatenate(mem)

            def fn(x: np.ndarray, y: np.ndarray = y, p: Any = policy) -> np.ndarray:
                return p.net_batch(x, y)
        else:

            def fn(x: np.ndarray, p: Any = policy) -> np.ndarray:
                from quad_sim.controllers import policy_batch

                return policy_batch(p, x)

        value = policy_spatial_smoothness(fn, s, _probe_sigma(), seed=5)
        out.append({"method": r.run.method, "train_seed": r.run.train_seed, "states": len(s), "value": value})
    return sorted(out, key=lambda d: (d["method"], d["train_seed"]))


def structure(plan: H2HPlan) -> list[dict[str, Any]]:
    """rho and G_peak of the linearised loop of each (policy, deployment filter, plant) in
    command mode; an unstable loop (rho >= 1) is flagged and has no G_peak."""
    from analyzer_node.loop.structure import peak_gain, spectral_radius
    from policy_node.linearise import deployed_closed_loop
    from policy_node.policies import policy_from_params
    from quad_sim.model import ACTION_DIM
    from quad_sim.scenarios import get_scenario

    out = []
    for p in plan.policies():
        for sc in plan.scenarios:
            scen = get_scenario(sc)
            policy = policy_from_params(p.node_params(), scen)
            for c in plan.conditions:
                f = conditions(scen.dt)[c].state_space(ACTION_DIM, scen.dt)
                a, _ = deployed_closed_loop(scen, policy, f)
                rho = spectral_radius(a)
                row = {"method": p.method, "train_seed": p.seed, "scenario": sc, "condition": c, "rho": rho,
                       "stable": bool(rho < 1.0), "g_peak": None}  # fmt: skip
                if rho < 1.0:
                    row["g_peak"] = peak_gain(a).value
                out.append(row)
    return out
