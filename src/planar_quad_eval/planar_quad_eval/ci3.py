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

Everything reported is computed from the bags alone (:mod:`planar_quad_eval.ci3_summary`);
every run is also checked against the in-process fleet reference runner (same cores, no ROS).
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from analyzer_node.episodes import iter_episodes
from planar_quad_eval import paper
from planar_quad_eval.graph_run import GraphRunSpec, run_graph
from planar_quad_eval.synthetic_protocols import beta_for_variance_ratio


def implied_beta(noise_level: float) -> float:
    """The beta whose white-noise variance ratio gives the paper's action-variance reduction at
    this noise level; noise 0 (no reported reduction) takes the 0.05 value."""
    levels = sorted(paper.CI3_REDUCTIONS)
    key = min(levels, key=lambda lv: abs(lv - noise_level)) if noise_level > 0 else levels[0]
    return beta_for_variance_ratio(1.0 - paper.CI3_REDUCTIONS[key][0] / 100.0)


@dataclass
class CI3Plan:
    """What CI-3 runs (the defaults are the paper's protocol)."""

    scenarios: list[str] = field(
        default_factory=lambda: ["nominal_hover", "heavy_payload", "agile_pitch", "payload_mismatch"]
    )
    noise_levels: list[float] = field(default_factory=lambda: [0.0, 0.05, 0.10, 0.20])
    seeds: list[int] = field(default_factory=lambda: [0, 1, 2])
    rollouts: int = 48
    horizon: int = 80
    policy: str = "torchscript"
    modes: list[str] = field(default_factory=lambda: ["injection", "command"])
    betas: list[str] = field(
        default_factory=lambda: ["paper", "implied"]
    )  # beta = 0.85 / implied_beta(noise)
    noise_kind: str = "white"
    jobs: int = 2

    def beta(self, tag: str, noise_level: float) -> float:
        return paper.BETA if tag == "paper" else implied_beta(noise_level)

    def runs(self) -> list[dict[str, Any]]:
        """Every graph run: one white run and one per (mode, beta) for each (scenario, noise)."""
        out = []
        for sc in self.scenarios:
            for nl in self.noise_levels:
                out.append(
                    {"scenario": sc, "noise_level": nl, "mode": "injection", "beta_tag": "white", "beta": 1.0}
                )
                for mode in self.modes:
                    for tag in self.betas:
                        out.append(
                            {
                                "scenario": sc,
                                "noise_level": nl,
                                "mode": mode,
                                "beta_tag": tag,
                                "beta": self.beta(tag, nl),
                            }
                        )
        return out

    def spec(self, run: dict[str, Any]) -> GraphRunSpec:
        white = run["beta_tag"] == "white"
        sup = {
            "mode": run["mode"],
            "beta": float(run["beta"]),
            "noise_kind": self.noise_kind,
            "noise_std": float(run["noise_level"]),
        }
        return GraphRunSpec(
            scenario=run["scenario"],
            seed=self.seeds[0],
            seeds=list(self.seeds),
            n_episodes=self.rollouts,
            horizon=self.horizon,
            fleet_size=len(self.seeds) * self.rollouts,
            policy_params={"policy": self.policy},
            suppressor=sup,
            condition="white" if white else "filtered",
        )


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
    ref = rollout_fleet(
        sc,
        spec.rollouts(),
        spec.horizon,
        load_policy(spec.policy_params.get("policy", "lqr"), sc),
        FleetSuppressor(config_from_params(spec.suppressor or {})),
    )
    got = {(ep.run["seed"], ep.episode): ep.states for ep in iter_episodes(bag)}
    worst = 0.0
    for r in ref:
        x = got.get((r.seed, r.episode))
        if x is None or x.shape != r.states.shape:
            return float("inf")
        worst = max(worst, float(np.max(np.abs(x - r.states))))
    return worst


def execute(
    plan: CI3Plan, out: Path, progress: Callable[[dict], None] | None = None, check_reference: bool = True
) -> list[dict[str, Any]]:
    """Run every graph run of the plan (``plan.jobs`` at a time), each into ``out/<name>``."""
    out = Path(out)
    runs = plan.runs()

    def one(run: dict[str, Any]) -> dict[str, Any]:
        spec = plan.spec(run)
        res = run_graph(spec, out / run_name(run), timeout=120.0 + 0.05 * spec.horizon * spec.n_episodes)
        row = {
            **run,
            "name": run_name(run),
            "bag": str(res.bag),
            "exit_codes": res.exit_codes,
            "wall_s": round(res.wall_s, 2),
            "domain": res.domain,
            "ok": res.ok,
        }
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
