"""CI-3 from its bags: per-seed reductions, the Fig. 4 aggregate, Table IV, each scenario's
linearised structure, the Lyapunov prediction beside every measured covariance and the
two-share fit (:mod:`planar_quad_eval.protocols.ci3.two_share`) of the paper's and our reductions.

Rows are typed records (frozen dataclasses), each with its JSON form (``to_json``), which is
what the summary returns and the report reads.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from analyzer_node.graph_bags.analysis import analyze
from analyzer_node.graph_bags.results import Group
from planar_quad_eval import paper
from planar_quad_eval.graph.contracts import RunRow
from planar_quad_eval.protocols.ci3.plan import CI3Plan, CI3Run


@dataclass(frozen=True)
class CI3Row:
    """One (scenario, noise, seed, mode, beta) condition against its white run."""

    scenario: str
    abbrev: str
    noise_level: float
    seed: int
    mode: str
    beta_tag: str
    beta: float
    paired_episodes: int
    aborted_episodes: int
    action_var_reduction_pct: float
    perturbation_var_reduction_pct: float | None
    cov_reduction_pct: float
    j_peak_reduction_pct: float
    state_rms_reduction_pct: float
    position_rms_reduction_pct: float
    pitch_rms_reduction_pct: float
    control_rms_reduction_pct: float
    white: dict[str, float]
    filtered: dict[str, float]

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class SeedStats:
    """Mean and standard deviation across seeds of per-seed values."""

    mean: float
    std: float
    per_seed: list[float]


@dataclass
class AggregateRow:
    """Fig. 4: for one (mode, beta, noise), every reduction's mean and std across seeds
    (``reductions``: by :data:`AGGREGATED` name; in the JSON form, each under its own name)."""

    mode: str
    beta_tag: str
    beta: float
    noise_level: float
    paper: tuple[float, float] | None
    reductions: dict[str, SeedStats] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        base = {k: v for k, v in asdict(self).items() if k != "reductions"}
        return base | {k: asdict(v) for k, v in self.reductions.items()}


@dataclass(frozen=True)
class Table4Row:
    """Table IV: one (mode, beta, noise, scenario), (mean, std) across seeds."""

    mode: str
    beta_tag: str
    noise_level: float
    abbrev: str
    action_var_reduction_pct: tuple[float, float]
    cov_reduction_pct: tuple[float, float]
    paper: tuple[float, ...] | None

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class LyapunovRow:
    """A measured covariance beside the stationary prediction of the linearised loop."""

    scenario: str
    abbrev: str
    noise_level: float
    mode: str
    condition: str
    beta: float
    seed: int
    measured_trace_sigma_x: float
    measured_noise_part: float | None
    lyapunov_trace_sigma_x: float | None  # None: the linearised loop is not Schur-stable

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def _mean_std(v: list[float]) -> tuple[float, float]:
    a = np.asarray(v, dtype=float)
    return (
        (float(a.mean()), float(a.std(ddof=1)) if a.size > 1 else 0.0)
        if a.size
        else (float("nan"), float("nan"))
    )


def summarise(plan: CI3Plan, runs: list[RunRow[CI3Run]], n_boot: int = 1000) -> dict[str, Any]:
    """CI-3 from the bags: per (scenario, noise, seed, mode, beta) rows, the Fig. 4 aggregate and
    Table IV, the structure of every scenario's loop and the Lyapunov predictions."""
    from quad_sim.scenarios import get_scenario

    bags = [r.bag for r in runs if r.has_bag]
    data = analyze(bags, n_boot=n_boot)
    tag_of = {
        (r.run.scenario, r.run.noise_level, r.run.mode, round(r.run.beta, 12)): r.run.beta_tag for r in runs
    }
    groups = {
        (g.scenario, g.noise_level, g.suppressor_mode, round(g.beta, 12), g.seed): g for g in data.groups
    }
    rows: list[CI3Row] = []
    for red in data.reductions:
        m = red.metrics
        cond = (red.scenario, red.noise_level, red.suppressor_mode, round(red.beta, 12))
        rows.append(
            CI3Row(
                scenario=red.scenario,
                abbrev=get_scenario(red.scenario).abbrev,
                noise_level=red.noise_level,
                seed=red.seed,
                mode=red.suppressor_mode,
                beta_tag=tag_of.get(cond, "?"),
                beta=red.beta,
                paired_episodes=red.paired_episodes,
                aborted_episodes=len(groups[(*cond, red.seed)].aborted_episodes),
                action_var_reduction_pct=m["action_var"].pooled_pct,
                perturbation_var_reduction_pct=m["perturbation_var"].pooled_pct
                if "perturbation_var" in m
                else None,
                cov_reduction_pct=m["trace_sigma_x"].pooled_pct,
                j_peak_reduction_pct=m["peak_state_norm"].pooled_pct,
                state_rms_reduction_pct=m["state_rms"].pooled_pct,
                position_rms_reduction_pct=m["position_rms"].pooled_pct,
                pitch_rms_reduction_pct=m["pitch_rms"].pooled_pct,
                control_rms_reduction_pct=m["control_rms"].pooled_pct,
                white={k: v.white_mean for k, v in m.items()},
                filtered={k: v.filtered_mean for k, v in m.items()},
            )
        )
    rows.sort(key=lambda r: (r.mode, r.beta_tag, r.scenario, r.noise_level, r.seed))
    return {
        "plan": asdict(plan),
        "runs": [r.to_json() for r in runs],
        "rows": [r.to_json() for r in rows],
        "aggregate": [a.to_json() for a in aggregate(rows, plan)],
        "table4": [t.to_json() for t in table4(rows)],
        "structure": structure(plan),
        "lyapunov": [r.to_json() for r in lyapunov(plan, data.groups)],
        "two_share": two_share(rows, plan),
        "bags": data.bags,
        "groups": data.groups,
    }


#: The reductions Fig. 4's aggregate carries.
AGGREGATED = (
    "action_var_reduction_pct",
    "perturbation_var_reduction_pct",
    "cov_reduction_pct",
    "j_peak_reduction_pct",
    "state_rms_reduction_pct",
    "position_rms_reduction_pct",
    "pitch_rms_reduction_pct",
    "control_rms_reduction_pct",
)


def aggregate(rows: list[CI3Row], plan: CI3Plan) -> list[AggregateRow]:
    """Fig. 4: for each seed, the mean reduction over the scenarios; then mean +- std over seeds."""
    out: list[AggregateRow] = []
    for mode in plan.modes:
        for tag in plan.betas:
            for nl in plan.noise_levels:
                sel = [r for r in rows if r.mode == mode and r.beta_tag == tag and r.noise_level == nl]
                if not sel:
                    continue
                entry = AggregateRow(
                    mode=mode,
                    beta_tag=tag,
                    beta=sel[0].beta,
                    noise_level=nl,
                    paper=paper.CI3_REDUCTIONS.get(nl, (0.0, 0.0) if nl == 0 else None),
                )
                for metric in AGGREGATED:
                    values = [(r.seed, getattr(r, metric)) for r in sel]
                    per_seed = [
                        float(np.mean([v for sd, v in values if sd == s and v is not None]))
                        for s in plan.seeds
                        if any(sd == s and v is not None for sd, v in values)
                    ]
                    mean, std = _mean_std(per_seed)
                    entry.reductions[metric] = SeedStats(mean=mean, std=std, per_seed=per_seed)
                out.append(entry)
    return out


def table4(rows: list[CI3Row]) -> list[Table4Row]:
    """Per (mode, beta, noise, scenario): mean +- std across seeds (Table IV is noise 0.20)."""
    keys = sorted({(r.mode, r.beta_tag, r.noise_level, r.abbrev) for r in rows})
    out: list[Table4Row] = []
    for mode, tag, nl, ab in keys:
        sel = [r for r in rows if (r.mode, r.beta_tag, r.noise_level, r.abbrev) == (mode, tag, nl, ab)]
        out.append(
            Table4Row(
                mode=mode,
                beta_tag=tag,
                noise_level=nl,
                abbrev=ab,
                action_var_reduction_pct=_mean_std([r.action_var_reduction_pct for r in sel]),
                cov_reduction_pct=_mean_std([r.cov_reduction_pct for r in sel]),
                paper=paper.TABLE4.get(ab) if nl == paper.TABLE4_NOISE else None,
            )
        )
    return out


def structure(plan: CI3Plan) -> dict[str, Any]:
    """Each scenario's linearised closed loop (plant + policy), and the command-mode augmented
    loop (plant, policy, filter state) at every beta run, so the filter's effect is shown."""
    from analyzer_node.loop.structure import eigvec_condition, peak_gain
    from policy_node.linearise import closed_loop, command_mode_closed_loop
    from quad_sim.scenarios import get_scenario

    out = {}
    for key in plan.scenarios:
        sc = get_scenario(key)
        loop = closed_loop(sc, plan.load_policy(key))
        pk = peak_gain(loop.a_cl)
        entry = {
            "abbrev": sc.abbrev,
            "policy_file": plan.policy_file(key) or "(the node's default: nominal_hover_ppo)",
            "a_cl": loop.a_cl.tolist(),
            "b": loop.b.tolist(),
            "rho": loop.rho,
            "g_peak": pk.value,
            "k_peak": pk.k_peak,
            "kappa_v": eigvec_condition(loop.a_cl),
            "eigenvalues": [[float(z.real), float(z.imag)] for z in np.linalg.eigvals(loop.a_cl)],
            "paper_g_peak": paper.TABLE4.get(sc.abbrev, (None,))[0],
            "command_mode": [],
        }
        betas = sorted({round(plan.beta(t, nl), 12) for t in plan.betas for nl in plan.noise_levels})
        if "command" in plan.modes:
            for b in betas:
                aug = command_mode_closed_loop(loop, b)
                rho = float(np.max(np.abs(np.linalg.eigvals(aug))))
                entry["command_mode"].append(
                    {
                        "beta": b,
                        "rho": rho,
                        # the filter's lag inside the loop can cost stability: no peak gain then
                        "g_peak": peak_gain(aug).value if rho < 1 else None,
                        "schur_stable": rho < 1,
                        "kappa_v": eigvec_condition(aug),
                    }
                )
        out[sc.abbrev] = entry
    return out


def lyapunov(plan: CI3Plan, groups: list[Group]) -> list[LyapunovRow]:
    """Beside each measured covariance: the stationary Lyapunov prediction of the noise-driven
    Sigma_x of the linearised loop, and the measured noise-driven part, tr Sigma_x(noise) -
    tr Sigma_x(noise 0) of the same condition and rollouts (the initial-state transient, common
    to both, cancels in expectation for a linear loop)."""
    from analyzer_node.loop.structure import predicted_state_covariance
    from policy_node.linearise import closed_loop, command_mode_closed_loop
    from quad_sim.scenarios import get_scenario

    loops = {k: closed_loop(get_scenario(k), plan.load_policy(k)) for k in plan.scenarios}
    by = {
        (g.scenario, g.noise_level, g.suppressor_mode, g.condition, round(g.beta, 12), g.seed): g
        for g in groups
    }
    out: list[LyapunovRow] = []
    for (sc, nl, mode, cond, beta, seed), g in sorted(by.items(), key=lambda kv: tuple(map(str, kv[0]))):
        if nl == 0:
            continue
        if mode == "command" and cond != "white":  # the filter is in the loop: its own noise-0 run
            base = by.get((sc, 0.0, "command", "filtered", beta, seed))
        else:  # the raw loop: noise 0 is the same for every injection-mode condition
            base = by.get((sc, 0.0, "injection", "white", 1.0, seed))
        loop = loops[sc]
        aug = command_mode_closed_loop(loop, beta) if mode == "command" and beta != 1.0 else None
        stable = aug is None or float(np.max(np.abs(np.linalg.eigvals(aug)))) < 1
        pred = (
            float(np.trace(predicted_state_covariance(loop.a_cl, loop.b, nl, beta, mode, aug)))
            if stable
            else None
        )
        meas = g.metrics["trace_sigma_x"].mean
        out.append(
            LyapunovRow(
                scenario=sc,
                abbrev=get_scenario(sc).abbrev,
                noise_level=nl,
                mode=mode,
                condition=cond,
                beta=beta,
                seed=seed,
                measured_trace_sigma_x=meas,
                measured_noise_part=meas - base.metrics["trace_sigma_x"].mean if base else None,
                lyapunov_trace_sigma_x=pred,
            )
        )
    return out


def two_share(rows: list[CI3Row], plan: CI3Plan) -> dict[str, Any]:
    """The two-share fit of the paper's aggregate reductions and of ours (the mean over seeds
    and each seed), with the noise-independent share measured in the noise-0 runs beside the
    fitted one; the per-level implied betas only as a labelled diagnostic."""
    from planar_quad_eval.protocols.ci3.two_share import fit, measured_shares
    from suppressor_node.core import beta_for_variance_ratio

    levels = sorted(paper.CI3_REDUCTIONS)
    out: dict[str, Any] = {
        "paper": {
            "action_var": fit(levels, [paper.CI3_REDUCTIONS[s][0] for s in levels]),
            "cov": fit(levels, [paper.CI3_REDUCTIONS[s][1] for s in levels]),
        },
        "implied_beta_per_level_diagnostic": {
            f"{s:g}": beta_for_variance_ratio(1.0 - paper.CI3_REDUCTIONS[s][0] / 100.0) for s in levels
        },
        "ours": [],
    }
    agg = aggregate(rows, plan)
    for mode in plan.modes:
        for tag in plan.betas:
            sel = [a for a in agg if a.mode == mode and a.beta_tag == tag and a.noise_level > 0]
            if not sel:
                continue
            lv = [a.noise_level for a in sel]
            entry: dict[str, Any] = {"mode": mode, "beta_tag": tag, "beta": sel[0].beta}
            for name, metric in (("action_var", "action_var_reduction_pct"), ("cov", "cov_reduction_pct")):
                f = fit(lv, [a.reductions[metric].mean for a in sel])
                seeds = [
                    fit(lv, [a.reductions[metric].per_seed[i] for a in sel])
                    for i in range(min(len(a.reductions[metric].per_seed) for a in sel))
                ]
                rs = [x["r"] for x in seeds if "r" in x]
                f["r_across_seeds"] = _mean_std(rs) if rs else None
                entry[name] = f
            entry["measured_noise_independent_share"] = measured_shares(
                [r.to_json() for r in rows], mode, tag
            )
            out["ours"].append(entry)
    return out
