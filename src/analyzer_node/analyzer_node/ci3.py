"""CI-3 (paper Sec. IV): white vs filtered source noise on the planar quadrotor, through the node
graph. No rclpy: graph runs are processes started with ``ros2 run`` (:mod:`graph_run`).

One graph run per (scenario, noise level, condition), each in its own ``ROS_DOMAIN_ID``, in
fleet mode (all seeds x rollouts of the run in one batch per message), its bag kept. The
conditions share the raw controller (the trained policy) and, through the seeding convention,
the initial states and the source-noise realisation of every (seed, episode):

- ``white``: beta = 1 (the unsuppressed path; identical in both suppressor modes);
- ``injection`` at beta = 0.85 (the paper's equation) and at the beta the paper's reported
  action-variance reduction implies at that noise level (white-noise ratio beta / (2 - beta));
- ``command`` at the same two betas (the deployable layer, a filter state inside the loop).

Everything reported is computed from the bags alone (:func:`analysis.analyze`); every run is
also checked against the in-process fleet reference runner (same cores, no ROS).
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from analyzer_node.analysis import analyze, iter_episodes
from analyzer_node.graph_run import GraphRunSpec, run_graph
from analyzer_node.synthetic_protocols import beta_for_variance_ratio

#: The paper's CI-3 aggregate reductions per noise level: (action variance %, covariance %).
PAPER_CI3 = {0.05: (49.49, 4.29), 0.10: (76.00, 14.84), 0.20: (87.67, 37.47)}
#: The paper's Table IV (noise 0.20): scenario -> (G_peak, action %, +-, covariance %, +-).
PAPER_TABLE4 = {"NH": (9.84, 89.77, 0.34, 52.55, 0.64), "HP": (9.65, 86.51, 0.92, 25.84, 0.75),
                "AP": (10.13, 89.23, 0.55, 48.18, 2.69), "PM": (7.51, 85.16, 0.27, 23.30, 1.55),
                "Agg.": (9.28, 87.67, 0.38, 37.47, 0.98)}
PAPER_BETA = 0.85


def implied_beta(noise_level: float) -> float:
    """The beta whose white-noise variance ratio gives the paper's action-variance reduction at
    this noise level; noise 0 (no reported reduction) takes the 0.05 value."""
    levels = sorted(PAPER_CI3)
    key = min(levels, key=lambda lv: abs(lv - noise_level)) if noise_level > 0 else levels[0]
    return beta_for_variance_ratio(1.0 - PAPER_CI3[key][0] / 100.0)


@dataclass
class CI3Plan:
    """What CI-3 runs (the defaults are the paper's protocol)."""

    scenarios: list[str] = field(default_factory=lambda: ["nominal_hover", "heavy_payload", "agile_pitch",
                                                          "payload_mismatch"])
    noise_levels: list[float] = field(default_factory=lambda: [0.0, 0.05, 0.10, 0.20])
    seeds: list[int] = field(default_factory=lambda: [0, 1, 2])
    rollouts: int = 48
    horizon: int = 80
    policy: str = "torchscript"
    modes: list[str] = field(default_factory=lambda: ["injection", "command"])
    betas: list[str] = field(default_factory=lambda: ["paper", "implied"])  # beta = 0.85 / implied_beta(noise)
    noise_kind: str = "white"
    jobs: int = 2

    def beta(self, tag: str, noise_level: float) -> float:
        return PAPER_BETA if tag == "paper" else implied_beta(noise_level)

    def runs(self) -> list[dict[str, Any]]:
        """Every graph run: one white run and one per (mode, beta) for each (scenario, noise)."""
        out = []
        for sc in self.scenarios:
            for nl in self.noise_levels:
                out.append({"scenario": sc, "noise_level": nl, "mode": "injection", "beta_tag": "white", "beta": 1.0})
                for mode in self.modes:
                    for tag in self.betas:
                        out.append({"scenario": sc, "noise_level": nl, "mode": mode, "beta_tag": tag,
                                    "beta": self.beta(tag, nl)})
        return out

    def spec(self, run: dict[str, Any]) -> GraphRunSpec:
        white = run["beta_tag"] == "white"
        sup = {"mode": run["mode"], "beta": float(run["beta"]), "noise_kind": self.noise_kind,
               "noise_std": float(run["noise_level"])}
        return GraphRunSpec(scenario=run["scenario"], seed=self.seeds[0], seeds=list(self.seeds),
                            n_episodes=self.rollouts, horizon=self.horizon, fleet_size=len(self.seeds) * self.rollouts,
                            policy_params={"policy": self.policy}, suppressor=sup,
                            condition="white" if white else "filtered")


def run_name(run: dict[str, Any]) -> str:
    from quad_sim.scenarios import get_scenario

    return f"{get_scenario(run['scenario']).abbrev}_n{run['noise_level']:.2f}_{run['mode']}_{run['beta_tag']}"


def reference_check(spec: GraphRunSpec, bag: Path) -> float:
    """Largest |state difference| between the bag and the fleet reference runner (inf if the
    bag lacks a rollout)."""
    from policy_node.policies import load_policy
    from quad_sim.reference import rollout_fleet
    from quad_sim.scenarios import get_scenario
    from suppressor_node.core import FleetSuppressor, config_from_params

    sc = get_scenario(spec.scenario)
    ref = rollout_fleet(sc, spec.rollouts(), spec.horizon, load_policy(spec.policy_params.get("policy", "lqr"), sc),
                        FleetSuppressor(config_from_params(spec.suppressor or {})))
    got = {(ep.run["seed"], ep.episode): ep.states for ep in iter_episodes(bag)}
    worst = 0.0
    for r in ref:
        x = got.get((r.seed, r.episode))
        if x is None or x.shape != r.states.shape:
            return float("inf")
        worst = max(worst, float(np.max(np.abs(x - r.states))))
    return worst


def execute(plan: CI3Plan, out: Path, progress: Callable[[dict], None] | None = None,
            check_reference: bool = True) -> list[dict[str, Any]]:
    """Run every graph run of the plan (``plan.jobs`` at a time), each into ``out/<name>``."""
    out = Path(out)
    runs = plan.runs()

    def one(run: dict[str, Any]) -> dict[str, Any]:
        spec = plan.spec(run)
        res = run_graph(spec, out / run_name(run), timeout=120.0 + 0.05 * spec.horizon * spec.n_episodes)
        row = {**run, "name": run_name(run), "bag": str(res.bag), "exit_codes": res.exit_codes,
               "wall_s": round(res.wall_s, 2), "domain": res.domain, "ok": res.ok}
        if not res.bag.joinpath("metadata.yaml").exists():
            row["ok"] = False
            row["error"] = f"no bag was written; see {out / run_name(run) / 'logs'}"
        elif check_reference:
            row["max_abs_diff_vs_reference"] = reference_check(spec, res.bag)
        return row

    results = []
    with ThreadPoolExecutor(max_workers=max(1, plan.jobs)) as pool:
        futures = [pool.submit(one, r) for r in runs]
        for fut in as_completed(futures):
            row = fut.result()
            results.append(row)
            if progress is not None:
                progress(row)
    return sorted(results, key=lambda r: r["name"])


def _mean_std(v: list[float]) -> tuple[float, float]:
    a = np.asarray(v, dtype=float)
    return (float(a.mean()), float(a.std(ddof=1)) if a.size > 1 else 0.0) if a.size else (float("nan"), float("nan"))


def summarise(plan: CI3Plan, runs: list[dict[str, Any]], n_boot: int = 1000) -> dict[str, Any]:
    """CI-3 from the bags: per (scenario, noise, seed, mode, beta) rows, the Fig. 4 aggregate and
    Table IV, the structure of every scenario's loop and the Lyapunov predictions."""
    from quad_sim.scenarios import get_scenario

    bags = [r["bag"] for r in runs if Path(r["bag"]).joinpath("metadata.yaml").exists()]
    data = analyze(bags, n_boot=n_boot)
    tag_of = {(r["scenario"], r["noise_level"], r["mode"], round(r["beta"], 12)): r["beta_tag"] for r in runs}
    groups = {(g["scenario"], g["noise_level"], g["suppressor_mode"], round(g["beta"], 12), g["seed"]): g
              for g in data["groups"]}
    rows = []
    for red in data["reductions"]:
        m = red["metrics"]
        tag = tag_of.get((red["scenario"], red["noise_level"], red["suppressor_mode"], round(red["beta"], 12)), "?")
        g = groups[(red["scenario"], red["noise_level"], red["suppressor_mode"], round(red["beta"], 12), red["seed"])]
        rows.append({
            "scenario": red["scenario"], "abbrev": get_scenario(red["scenario"]).abbrev,
            "noise_level": red["noise_level"], "seed": red["seed"], "mode": red["suppressor_mode"],
            "beta_tag": tag, "beta": red["beta"], "paired_episodes": red["paired_episodes"],
            "aborted_episodes": len(g["aborted_episodes"]),
            "action_var_reduction_pct": m["action_var"]["pooled_pct"],
            "perturbation_var_reduction_pct": m["perturbation_var"]["pooled_pct"] if "perturbation_var" in m else None,
            "cov_reduction_pct": m["trace_sigma_x"]["pooled_pct"],
            "j_peak_reduction_pct": m["peak_state_norm"]["pooled_pct"],
            "white": {k: m[k]["white_mean"] for k in m}, "filtered": {k: m[k]["filtered_mean"] for k in m},
        })
    rows.sort(key=lambda r: (r["mode"], r["beta_tag"], r["scenario"], r["noise_level"], r["seed"]))
    return {"plan": asdict(plan), "runs": runs, "rows": rows, "aggregate": aggregate(rows, plan),
            "table4": table4(rows), "structure": structure(plan), "lyapunov": lyapunov(plan, data["groups"]),
            "bags": data["bags"], "groups": [{k: v for k, v in g.items() if k != "_per_episode"}
                                             for g in data["groups"]]}


def aggregate(rows: list[dict[str, Any]], plan: CI3Plan) -> list[dict[str, Any]]:
    """Fig. 4: for each seed, the mean reduction over the scenarios; then mean +- std over seeds."""
    out = []
    for mode in plan.modes:
        for tag in plan.betas:
            for nl in plan.noise_levels:
                sel = [r for r in rows if r["mode"] == mode and r["beta_tag"] == tag and r["noise_level"] == nl]
                if not sel:
                    continue
                entry = {"mode": mode, "beta_tag": tag, "beta": sel[0]["beta"], "noise_level": nl,
                         "paper": PAPER_CI3.get(nl, (0.0, 0.0) if nl == 0 else None)}
                for metric in ("action_var_reduction_pct", "perturbation_var_reduction_pct", "cov_reduction_pct",
                               "j_peak_reduction_pct"):
                    per_seed = [float(np.mean([r[metric] for r in sel if r["seed"] == s and r[metric] is not None]))
                                for s in plan.seeds if any(r["seed"] == s and r[metric] is not None for r in sel)]
                    entry[metric] = dict(zip(("mean", "std"), _mean_std(per_seed), strict=True))
                    entry[metric]["per_seed"] = per_seed
                out.append(entry)
    return out


def table4(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (mode, beta, noise, scenario): mean +- std across seeds (Table IV is noise 0.20)."""
    keys = sorted({(r["mode"], r["beta_tag"], r["noise_level"], r["abbrev"]) for r in rows})
    out = []
    for mode, tag, nl, ab in keys:
        sel = [r for r in rows if (r["mode"], r["beta_tag"], r["noise_level"], r["abbrev"]) == (mode, tag, nl, ab)]
        out.append({"mode": mode, "beta_tag": tag, "noise_level": nl, "abbrev": ab,
                    "action_var_reduction_pct": _mean_std([r["action_var_reduction_pct"] for r in sel]),
                    "cov_reduction_pct": _mean_std([r["cov_reduction_pct"] for r in sel]),
                    "paper": PAPER_TABLE4.get(ab) if nl == 0.2 else None})
    return out


def structure(plan: CI3Plan) -> dict[str, Any]:
    """Each scenario's linearised closed loop (plant + policy), and the command-mode augmented
    loop (plant, policy, filter state) at every beta run, so the filter's effect is shown."""
    from analyzer_node.structure import eigvec_condition, peak_gain
    from policy_node.linearise import closed_loop, command_mode_closed_loop
    from policy_node.policies import load_policy
    from quad_sim.scenarios import get_scenario

    out = {}
    for key in plan.scenarios:
        sc = get_scenario(key)
        loop = closed_loop(sc, load_policy(plan.policy, sc))
        pk = peak_gain(loop.a_cl)
        entry = {"abbrev": sc.abbrev, "a_cl": loop.a_cl.tolist(), "b": loop.b.tolist(), "rho": loop.rho,
                 "g_peak": pk.value, "k_peak": pk.k_peak, "kappa_v": eigvec_condition(loop.a_cl),
                 "eigenvalues": [[float(z.real), float(z.imag)] for z in np.linalg.eigvals(loop.a_cl)],
                 "paper_g_peak": PAPER_TABLE4.get(sc.abbrev, (None,))[0], "command_mode": []}
        betas = sorted({round(plan.beta(t, nl), 12) for t in plan.betas for nl in plan.noise_levels})
        if "command" in plan.modes:
            for b in betas:
                aug = command_mode_closed_loop(loop, b)
                apk = peak_gain(aug)
                entry["command_mode"].append({"beta": b, "rho": float(np.max(np.abs(np.linalg.eigvals(aug)))),
                                              "g_peak": apk.value, "kappa_v": eigvec_condition(aug)})
        out[sc.abbrev] = entry
    return out


def lyapunov(plan: CI3Plan, groups: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Beside each measured covariance: the stationary Lyapunov prediction of the noise-driven
    Sigma_x of the linearised loop, and the measured noise-driven part, tr Sigma_x(noise) -
    tr Sigma_x(noise 0) of the same condition and rollouts (the initial-state transient, common
    to both, cancels in expectation for a linear loop)."""
    from analyzer_node.structure import predicted_state_covariance
    from policy_node.linearise import closed_loop, command_mode_closed_loop
    from policy_node.policies import load_policy
    from quad_sim.scenarios import get_scenario

    loops = {k: closed_loop(get_scenario(k), load_policy(plan.policy, get_scenario(k))) for k in plan.scenarios}
    by = {(g["scenario"], g["noise_level"], g["suppressor_mode"], g["condition"], round(g["beta"], 12), g["seed"]): g
          for g in groups}
    out = []
    for (sc, nl, mode, cond, beta, seed), g in sorted(by.items(), key=lambda kv: tuple(map(str, kv[0]))):
        if nl == 0:
            continue
        if mode == "command" and cond != "white":  # the filter is in the loop: its own noise-0 run
            base = by.get((sc, 0.0, "command", "filtered", beta, seed))
        else:  # the raw loop: noise 0 is the same for every injection-mode condition
            base = by.get((sc, 0.0, "injection", "white", 1.0, seed))
        loop = loops[sc]
        aug = command_mode_closed_loop(loop, beta) if mode == "command" and beta != 1.0 else None
        pred = float(np.trace(predicted_state_covariance(loop.a_cl, loop.b, nl, beta, mode, aug)))
        meas = g["metrics"]["trace_sigma_x"]["mean"]
        out.append({"scenario": sc, "abbrev": get_scenario(sc).abbrev, "noise_level": nl, "mode": mode,
                    "condition": cond, "beta": beta, "seed": seed, "measured_trace_sigma_x": meas,
                    "measured_noise_part": meas - base["metrics"]["trace_sigma_x"]["mean"] if base else None,
                    "lyapunov_trace_sigma_x": pred})
    return out
