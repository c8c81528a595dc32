"""``gym_eval``'s numbers from its bags: each episode's metrics (:mod:`analyzer_node.gym_metrics`,
on the command the plant applies), their means with bootstrap CIs over the episodes per
(condition, noise), the paired change against the unfiltered condition under the same noise, and
the linearised loop of plant, policy and each condition's filter. No rclpy."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from analyzer_node.gym_bags import read_gym_bag
from analyzer_node.gym_metrics import GYM_METRICS, episode_metrics
from analyzer_node.statistics import bootstrap_ci
from planar_quad_eval.graph.contracts import RunRow, failed_or_differing
from planar_quad_eval.protocols.gym.plan import GymPlan, GymRun

#: The metrics whose paired change against ``none`` is reported (percent of none's mean).
PAIRED = ("return", "smoothness", "mean_abs_du")


def episode_table(
    plan: GymPlan, rows: list[RunRow[GymRun]]
) -> dict[tuple[str, str], dict[tuple[int, int], dict]]:
    """``{(condition, noise): {(seed, episode): metrics}}`` of every run that has a bag."""
    out: dict[tuple[str, str], dict[tuple[int, int], dict]] = {}
    for row in rows:
        if not row.has_bag:
            continue
        episodes, _ = read_gym_bag(row.bag)
        out[(row.run.condition, row.run.noise)] = {
            (e.seed, e.episode): episode_metrics(e.rewards, e.u_app, plan.low, plan.high) for e in episodes
        }
    return out


def _stats(values: list[float], n_boot: int) -> dict[str, float]:
    v = np.asarray(values, dtype=float)
    lo, hi = bootstrap_ci(v, n_boot=n_boot)
    finite = v[np.isfinite(v)]
    return {"mean": float(finite.mean()) if finite.size else math.nan, "ci": [lo, hi], "n": int(finite.size)}


def summarise(plan: GymPlan, rows: list[RunRow[GymRun]], n_boot: int = 1000) -> dict[str, Any]:
    """The report's numbers: per noise, per condition, each metric's mean and CI, and the paired
    change against ``none`` (same episodes: common random numbers)."""
    table = episode_table(plan, rows)
    out: dict[str, dict[str, Any]] = {}
    order = {c: i for i, c in enumerate(plan.conditions())}
    for (cond, noise), eps in sorted(table.items(), key=lambda kv: (kv[0][1], order.get(kv[0][0], 99))):
        entry: dict[str, Any] = {m: _stats([e[m] for e in eps.values()], n_boot) for m in GYM_METRICS}
        base = table.get(("none", noise))
        if base is not None and cond != "none":
            keys = sorted(set(eps) & set(base))
            for m in PAIRED:
                ref = float(np.mean([base[k][m] for k in keys]))
                deltas = [eps[k][m] - base[k][m] for k in keys]
                st = _stats(deltas, n_boot)
                scale = 100.0 / abs(ref) if ref else math.nan
                entry[f"delta_{m}_pct"] = {
                    "mean": st["mean"] * scale,
                    "ci": [c * scale for c in st["ci"]],
                    "n": st["n"],
                }
        out.setdefault(noise, {})[cond] = entry
    return {"table": out, "episodes": sum(len(e) for e in table.values())}


def run_record(plan: Any, rows: list[RunRow[Any]], wall: float, quick: bool) -> dict[str, Any]:
    """What every Gymnasium-plant report says of its runs: the conditions, the action noise's
    std, each run's row, their count and wall time, whether every one equals the reference."""
    return {
        "conditions": {
            n: {"family": c.family, "beta": c.beta, "chain": c.stages()} for n, c in plan.conditions().items()
        },
        "action_noise_std": plan.noise_std(),
        "runs": [r.to_json() for r in rows],
        "graph_runs": len(rows),
        "graph_wall_s": round(wall, 1),
        "all_equal_to_reference": not failed_or_differing(rows),
        "quick": quick,
    }


def operating_point(env: Any, policy: Any, plan: GymPlan) -> tuple[np.ndarray, int]:
    """The state the policy holds at the end of rollout (first seed, episode 0), run without
    noise or filter up to the horizon (or the step before the env ends it), and that step."""
    from gym_sim.linearise import state_of
    from planar_quad_common.seeding import reset_seed

    obs, _ = env.reset(seed=reset_seed(plan.seeds[0], 0))
    limit = plan.horizon or (env.spec.max_episode_steps if env.spec is not None else 0) or 1000
    x, k = state_of(env), 0
    for k in range(1, limit):
        obs, _, terminated, truncated, _ = env.step(
            np.clip(policy(np.asarray(obs, dtype=float)), plan.low, plan.high)
        )
        if terminated or truncated:
            return x, k - 1
        x = state_of(env)
    return x, k


def linear_loops(plan: GymPlan) -> dict[str, Any]:
    """The loop of plant, policy and each condition's filter linearised where the policy holds the
    plant (:func:`operating_point`; :mod:`gym_sim.linearise`): rho and G_peak where it is stable,
    why not where not."""
    from analyzer_node.loop.structure import peak_gain, spectral_radius
    from gym_sim.envs import make_plant_env
    from gym_sim.linearise import observe_state, plant_jacobians
    from policy_node.gym_node import gym_policy_from_params
    from policy_node.linearise import chain_command_closed_loop

    if plan.observe_command:
        note = "not linearised: the policy observes its applied command (that loop is not built here)"
        return {"point": None, "note": note, "conditions": {}}
    env = make_plant_env(plan.env_id, plan.env_kwargs)
    policy = gym_policy_from_params(
        {**plan.policy_params(), "env_id": plan.env_id, "env_kwargs": plan.env_kwargs}
    )
    try:
        x0, step = operating_point(env, policy, plan)
    except ValueError as exc:
        return {"point": None, "note": str(exc), "conditions": {}}
    o0 = observe_state(env, x0)
    u0 = policy(o0)
    jac = plant_jacobians(env, x0, np.clip(u0, plan.low, plan.high))
    loop = _Loop(jac.a, jac.b, policy.jacobian(o0) @ jac.h)
    out: dict[str, Any] = {}
    for name, cond in plan.conditions().items():
        try:
            f = cond.state_space(len(plan.low), plan.dt)
        except (ValueError, NotImplementedError) as exc:
            out[name] = {"rho": None, "g_peak": None, "note": f"not linear: {exc}"}
            continue
        a_cl, _ = chain_command_closed_loop(loop, f)  # type: ignore[arg-type]
        rho = spectral_radius(a_cl)
        inactive = "the rate limit is not in the linear loop (it acts only when it saturates)"
        note = "; ".join(x for x in (inactive if cond.family == "rate_limit" else "", jac.note) if x)
        entry: dict[str, Any] = {"rho": rho, "g_peak": None, "note": note}
        if rho < 1:
            entry["g_peak"] = peak_gain(a_cl).value
        else:
            entry["note"] = "; ".join(
                x for x in (f"unstable (rho {rho:.4g} >= 1): G_peak unbounded", note) if x
            )
        out[name] = entry
    env.close()
    return {
        "point": {
            "step": step,
            "state": x0.tolist(),
            "command": np.asarray(u0).tolist(),
            "contacts": jac.contacts,
        },
        "conditions": out,
    }


class _Loop:
    """The plant and policy Jacobians as :func:`policy_node.linearise.chain_command_closed_loop`
    reads them."""

    def __init__(self, a: np.ndarray, b: np.ndarray, policy_jac: np.ndarray) -> None:
        self.a, self.b, self.policy_jac = a, b, policy_jac
