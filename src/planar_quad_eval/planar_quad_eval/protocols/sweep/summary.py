"""The sweep from its bags: per scenario, noise kind and condition the metrics (mean and std over
seeds), the linear prediction beside the measured covariance and perturbation variance, each
filter's phase lag, and the Pareto-optimal conditions. No rclpy."""

from __future__ import annotations

from typing import Any

import numpy as np

from analyzer_node.graph_bags.analysis import analyze
from planar_quad_eval.graph.contracts import RunRow
from planar_quad_eval.protocols.sweep.plan import OU_CORRELATION, WHITE, SweepCondition, SweepPlan, SweepRun

#: The figures of every sweep point (group metric names).
SWEEP_METRICS = (
    "action_var",
    "perturbation_var",
    "trace_sigma_x",
    "peak_state_norm",
    "tracking_cost",
    "control_rms",
    "du_rms",
    "d2u_rms",
    "caps_smoothness",
)
#: Reference frequency of the reported phase lag.
PHASE_HZ = 1.0


def phase_lag(cond: SweepCondition, dt: float) -> dict[str, float] | None:
    """Phase at :data:`PHASE_HZ` (degrees, negative = lag) and the group delay at DC (s) of the
    condition's linear filter, one channel."""
    if cond.white:
        return {"phase_deg_at_1hz": 0.0, "dc_group_delay_s": 0.0}
    ss = cond.condition.state_space(1, dt)

    def h(f: float) -> complex:
        z = np.exp(2j * np.pi * f * dt)
        n = ss.a.shape[0]
        return complex((ss.c @ np.linalg.solve(z * np.eye(n) - ss.a, ss.b) + ss.d)[0, 0])

    eps = 1e-4
    delay = -(np.angle(h(eps)) - np.angle(h(0.0))) / (2 * np.pi * eps)
    return {"phase_deg_at_1hz": float(np.degrees(np.angle(h(PHASE_HZ)))), "dc_group_delay_s": float(delay)}


def predicted(plan: SweepPlan, loop: Any, noise_kind: str, cond: SweepCondition) -> dict[str, float] | None:
    """Stationary dlyap of the linearised ``loop`` with the condition's linear stages (and the OU
    shaping filter) on the injected noise: tr Sigma_x's noise part and the perturbation variance.
    None in command mode (the source shaping and the chain then sit inside the loop)."""
    if plan.mode != "injection":
        return None
    from analyzer_node.loop.structure import chain_injection_system, lyapunov_covariance
    from suppressor_node.filters import StateSpace

    m = loop.b.shape[1]
    f = cond.condition.state_space(m, plan.dt)
    if noise_kind == "ou":  # eta = rho eta_prev + sqrt(1 - rho^2) w: a first-order shaping filter
        r, g = OU_CORRELATION, np.sqrt(1 - OU_CORRELATION**2)
        f = StateSpace(r * np.eye(m), g * np.eye(m), r * np.eye(m), g * np.eye(m)).then(f)
    a_aug, g_aug = chain_injection_system(loop.a_cl, loop.b, f)
    w = plan.noise_std**2 * np.eye(m)
    p = lyapunov_covariance(a_aug, g_aug, w)
    n, nz = loop.a_cl.shape[0], f.a.shape[0]
    pz = p[n:, n:] if nz else np.zeros((0, 0))
    pert = f.c @ pz @ f.c.T + f.d @ w @ f.d.T
    return {
        "trace_sigma_x_noise_part": float(np.trace(p[:n, :n])),
        "perturbation_var": float(np.trace(pert) / m),
    }


def _scenario(key: str):
    from quad_sim.scenarios import get_scenario

    return get_scenario(key)


def pareto(points: list[dict[str, Any]], x: str, y: str) -> list[str]:
    """Names of the points no other point beats on both ``x`` and ``y`` (lower is better)."""
    out = []
    for p in points:
        px, py = p["metrics"][x]["mean"], p["metrics"][y]["mean"]
        if not any(
            q["metrics"][x]["mean"] <= px
            and q["metrics"][y]["mean"] <= py
            and (q["metrics"][x]["mean"], q["metrics"][y]["mean"]) != (px, py)
            for q in points
        ):
            out.append(p["name"])
    return out


def summarise(plan: SweepPlan, rows: list[RunRow[SweepRun]], n_boot: int = 200) -> dict[str, Any]:
    """Every sweep point from the bags (see the module docstring)."""
    from policy_node.linearise import closed_loop

    data = analyze([r.bag for r in rows if r.has_bag], n_boot=n_boot)
    groups = {
        (g.scenario, g.noise_kind, g.noise_level, g.condition, round(g.beta, 12), g.seed): g
        for g in data.groups
    }
    points: list[dict[str, Any]] = []
    for sc in plan.scenarios:
        base = {s: groups.get((sc, "white", 0.0, "white", 1.0, s)) for s in plan.seeds}
        loop = closed_loop(_scenario(sc), plan.load_policy(sc)) if plan.mode == "injection" else None
        for nk in plan.noise_kinds:
            for cond in [WHITE, *plan.conditions()]:
                key = (sc, nk, plan.noise_std, cond.label, round(cond.condition.beta, 12))
                per_seed = [groups.get((*key, s)) for s in plan.seeds]
                if any(g is None for g in per_seed):
                    continue
                mets = {}
                for m in SWEEP_METRICS:
                    v = np.array([g.metrics[m].mean for g in per_seed])
                    mets[m] = {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1 else 0.0}
                noise_part = [
                    g.metrics["trace_sigma_x"].mean - base[s].metrics["trace_sigma_x"].mean
                    for g, s in zip(per_seed, plan.seeds, strict=True)
                    if base[s] is not None
                ]
                points.append(
                    {
                        "scenario": sc,
                        "noise_kind": nk,
                        **cond.to_json(),
                        "bandwidth_hz": cond.bandwidth_hz,
                        "metrics": mets,
                        "measured_trace_sigma_x_noise_part": float(np.mean(noise_part))
                        if noise_part
                        else None,
                        "prediction": predicted(plan, loop, nk, cond),
                        "phase": phase_lag(cond, plan.dt),
                    }
                )
    fronts = {}
    for sc in plan.scenarios:
        for nk in plan.noise_kinds:
            sel = [p for p in points if p["scenario"] == sc and p["noise_kind"] == nk]
            fronts[f"{sc}/{nk}"] = {
                "covariance_vs_tracking": pareto(sel, "tracking_cost", "trace_sigma_x"),
                "smoothness_vs_tracking": pareto(sel, "tracking_cost", "caps_smoothness"),
            }
    return {"points": points, "pareto": fronts, "groups": data.groups, "bags": data.bags}
