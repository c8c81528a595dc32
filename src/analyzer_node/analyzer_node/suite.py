"""``run_suite``: the paper's three protocols, CI-1, CI-2 and CI-3, into one report.

    ./ros2_ws/run_suite.sh [--quick] [--out DIR] [--only ci1 ci2 ci3] [--jobs 2]

CI-1 and CI-2 are batched Monte Carlo on the synthetic family (:mod:`synthetic_protocols`);
CI-3 runs the planar quadrotor through the node graph (:mod:`ci3`), one graph per (scenario,
noise, condition) in its own ROS domain, bags kept under ``DIR/ci3/``, analysis from the bags.
Writes ``DIR/report.json``, ``DIR/report.md`` and figures mirroring the paper's Fig. 2-4 and
Tables II and IV, with the paper's published figure beside each of ours.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from dataclasses import asdict
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from analyzer_node import ci3
from analyzer_node.synthetic_cli import PAPER, figures
from analyzer_node.synthetic_protocols import ALPHAS, beta_for_variance_ratio, run_ci1, run_ci2

SCHEMA = "planar_quad.suite/1"
CI2_TAGS = ("at_beta_0.85", "at_implied_beta")
QUICK_PLAN = dict(scenarios=["nominal_hover", "payload_mismatch"], noise_levels=[0.0, 0.2], seeds=[0, 1],
                  rollouts=8, horizon=40, betas=["paper", "implied"])


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.floating | np.integer):
        return v.item()
    if isinstance(v, float) and not np.isfinite(v):
        return None if np.isnan(v) else ("inf" if v > 0 else "-inf")
    return v


def run_synthetic(quick: bool, seed: int) -> tuple[Any, dict[str, Any], dict[str, Any]]:
    """CI-1 (21 alphas) and CI-2 at beta 0.85 and at the paper-implied beta; timings."""
    rollouts, n_boot = (64, 200) if quick else (512, 2000)
    t0 = time.perf_counter()
    res1 = run_ci1(seed, rollouts=rollouts, alphas=ALPHAS, n_boot=n_boot)
    t1 = time.perf_counter()
    implied = beta_for_variance_ratio(PAPER["ci2_action_var"][1] / PAPER["ci2_action_var"][0])
    res2 = {"at_beta_0.85": run_ci2(0.85, seed, rollouts=rollouts, n_boot=n_boot),
            "at_implied_beta": run_ci2(implied, seed, rollouts=rollouts, n_boot=n_boot)}
    t2 = time.perf_counter()
    d1 = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in asdict(res1).items()}
    d1.update({"rollouts": rollouts, "horizon": 80, "eigenvalues_spread": float(np.ptp(res1.eigenvalues, axis=0).max()),
               "rho_spread": float(np.ptp(res1.rho)), "wall_s": round(t1 - t0, 3),
               "paper": {"corr_trace": PAPER["ci1_corr_trace"], "corr_trace_ci": PAPER["ci1_corr_trace_ci"],
                         "corr_gpeak": PAPER["ci1_corr_gpeak"], "corr_gpeak_ci": (0.993, 1.0)}})
    res2["wall_s"] = round(t2 - t1, 3)
    res2["paper"] = {"beta": 0.85, "action_var": PAPER["ci2_action_var"], "trace_sigma_x": PAPER["ci2_trace"],
                     "j_peak": PAPER["ci2_jpeak"], "g_peak": PAPER["ci2_gpeak"]}
    return res1, d1, res2


def _pm(d: dict[str, Any]) -> str:
    return f"{d['mean']:.2f} ± {d['std']:.2f}"


def markdown(report: dict[str, Any]) -> str:
    """The report as Markdown: every table with the paper's figure beside ours."""
    lines = [f"# Evaluation suite ({'quick' if report['quick'] else 'full'})", "",
             f"Run {report['started']} on {report['machine']}; wall time {report['wall_s']:.1f} s.", ""]
    if "ci1" in report:
        c1 = report["ci1"]
        p = c1["paper"]
        lines += ["## Table II: CI-1 and CI-2 key results (paper beside ours)", "",
                  f"Synthetic family (see `analyzer_node.synthetic_protocols`): Lambda = diag(0.93, 0.80, 0.60), "
                  f"S(alpha) upper shear, G = e3, W = 0.2^2; {len(c1['alphas'])} alphas in [0, 10], "
                  f"{c1['rollouts']} rollouts, T = 80, x_0 = 0. Eigenvalues across the sweep vary by at most "
                  f"{c1['eigenvalues_spread']:.1e}, rho by {c1['rho_spread']:.1e}.", "",
                  "| metric | paper | ours |", "|---|---|---|",
                  f"| CI-1 corr(kappa, tr Sigma_x) | {p['corr_trace']} [{p['corr_trace_ci'][0]}, {p['corr_trace_ci'][1]}] "
                  f"| {c1['corr_trace']:.3f} [{c1['corr_trace_ci'][0]:.3f}, {c1['corr_trace_ci'][1]:.3f}] |",
                  f"| CI-1 corr(kappa, G_peak) | {p['corr_gpeak']} [0.993, 1.000) "
                  f"| {c1['corr_gpeak']:.3f} [{c1['corr_gpeak_ci'][0]:.3f}, {c1['corr_gpeak_ci'][1]:.4f}] |"]
    if "ci2" in report:
        c2, p = report["ci2"], report["ci2"]["paper"]
        for tag in CI2_TAGS:
            r = c2[tag]
            w, f = r["white"], r["filtered"]
            lines += [f"| CI-2 action var (beta {r['beta']:.3f}) | {p['action_var'][0]} → {p['action_var'][1]} (92.0%) "
                      f"| {w['action_var']:.4g} → {f['action_var']:.4g} ({r['action_var_reduction_pct']:.1f}%) |",
                      f"| CI-2 tr Sigma_x (beta {r['beta']:.3f}) | {p['trace_sigma_x'][0]} → {p['trace_sigma_x'][1]} "
                      f"(21.8%) | {w['trace_sigma_x']:.4g} → {f['trace_sigma_x']:.4g} "
                      f"({r['trace_sigma_x_reduction_pct']:.1f}%); Lyapunov {w['lyapunov_trace_sigma_x']:.4g} → "
                      f"{f['lyapunov_trace_sigma_x']:.4g} |",
                      f"| CI-2 J_peak (beta {r['beta']:.3f}) | {p['j_peak'][0]} → {p['j_peak'][1]} "
                      f"| {w['j_peak']:.4g} → {f['j_peak']:.4g} |",
                      f"| CI-2 G_peak (beta {r['beta']:.3f}) | {p['g_peak'][0]} → {p['g_peak'][1]} "
                      f"| {w['g_peak']:.4g} → {f['g_peak']:.4g} |"]
        r = c2["at_implied_beta"]
        lines += ["", f"CI-2 uses A_cl(alpha = {r['alpha']}), kappa(V) = {r['kappa_v']:.3g}, rho = {r['rho']:.2f}. "
                  f"The implied beta {r['beta']:.4f} is the "
                  "one whose white-noise variance ratio beta/(2-beta) equals the paper's 0.00317/0.0399.", ""]
    if "ci3" in report:
        lines += ci3_markdown(report["ci3"])
    if report.get("figures"):
        lines += ["## Figures", ""] + [f"- `{f}`" for f in report["figures"]]
    return "\n".join(lines) + "\n"


def ci3_markdown(c3: dict[str, Any]) -> list[str]:
    plan = c3["plan"]
    lines = ["", "## CI-3: planar quadrotor through the node graph", "",
             f"{len(plan['scenarios'])} scenarios x noise {plan['noise_levels']} x seeds {plan['seeds']} x "
             f"{plan['rollouts']} rollouts x T = {plan['horizon']}, policy `{plan['policy']}`, lockstep, fleet mode "
             f"({len(c3['runs'])} graph runs, each its own ROS domain). Reductions are pooled over the rollouts and "
             "steps of a seed (100 (mean_white - mean_filtered) / mean_white of the per-rollout metric); Fig. 4: "
             "per seed the mean over scenarios, then mean ± std over seeds. `action var` is the applied input "
             "u_app (policy reaction included), `perturbation var` is u_app - u_pi (the injected path alone).", "",
             "### Fig. 4 aggregate (paper beside ours)", "",
             "| mode | beta | noise | action var red. % | paper | cov red. % | paper | perturbation var red. % "
             "| J_peak red. % |", "|---|---|---|---|---|---|---|---|---|"]
    for a in c3["aggregate"]:
        pap = a["paper"] or ("-", "-")
        lines.append(f"| {a['mode']} | {a['beta']:.3f} ({a['beta_tag']}) | {a['noise_level']:.2f} | "
                     f"{_pm(a['action_var_reduction_pct'])} | {pap[0]} | {_pm(a['cov_reduction_pct'])} | {pap[1]} | "
                     f"{_pm(a['perturbation_var_reduction_pct'])} | {_pm(a['j_peak_reduction_pct'])} |")
    lines += ["", "### Table IV (noise 0.20, mean ± std across seeds; paper beside ours)", "",
              "| mode | beta | scen. | G_peak ours | G_peak paper | action red. % | paper | cov red. % | paper |",
              "|---|---|---|---|---|---|---|---|---|"]
    st = c3["structure"]
    for t in c3["table4"]:
        if t["noise_level"] != max(plan["noise_levels"]):
            continue
        p = t["paper"] or (None, "-", "", "-", "")
        gp = st.get(t["abbrev"], {}).get("g_peak", float("nan"))
        pa = f"{p[1]} ± {p[2]}" if p[0] else "-"
        pc = f"{p[3]} ± {p[4]}" if p[0] else "-"
        lines.append(f"| {t['mode']} | {t['beta_tag']} | {t['abbrev']} | {gp:.2f} | {p[0] or '-'} | "
                     f"{t['action_var_reduction_pct'][0]:.2f} ± {t['action_var_reduction_pct'][1]:.2f} | {pa} | "
                     f"{t['cov_reduction_pct'][0]:.2f} ± {t['cov_reduction_pct'][1]:.2f} | {pc} |")
    lines += ["", "### Closed-loop structure (linearised at hover; A_cl = plant RK4 map + policy Jacobian)", "",
              "| scen. | rho | G_peak (k) | paper G_peak | kappa(V) | command mode: beta → rho, G_peak |",
              "|---|---|---|---|---|---|"]
    for ab, s in st.items():
        cm = "; ".join(f"{c['beta']:.3f} → {c['rho']:.4f}, {c['g_peak']:.2f}" for c in s["command_mode"]) or "-"
        lines.append(f"| {ab} | {s['rho']:.4f} | {s['g_peak']:.2f} ({s['k_peak']}) | {s['paper_g_peak']} | "
                     f"{s['kappa_v']:.1f} | {cm} |")
    lines += ["", "### Lyapunov prediction beside the measured covariance (mean over seeds)", "",
              "Measured noise-driven part = tr Sigma_x(noise) - tr Sigma_x(noise 0), same rollouts and condition; "
              "the prediction is the stationary dlyap of the linearised loop (a T-step rollout from a transient "
              "is not stationary, so expect the same order, not the same digits).", "",
              "| scen. | noise | mode | beta | measured tr Sigma_x | measured noise part | Lyapunov |",
              "|---|---|---|---|---|---|---|"]
    keyset = sorted({(r["abbrev"], r["noise_level"], r["mode"], r["condition"], r["beta"]) for r in c3["lyapunov"]})
    for ab, nl, mode, cond, beta in keyset:
        sel = [r for r in c3["lyapunov"] if (r["abbrev"], r["noise_level"], r["mode"], r["condition"], r["beta"])
               == (ab, nl, mode, cond, beta)]
        parts = [r["measured_noise_part"] for r in sel if r["measured_noise_part"] is not None]
        part = f"{np.mean(parts):.4g}" if parts else "- (no noise-0 run at this beta)"
        lines.append(f"| {ab} | {nl:.2f} | {mode if cond != 'white' else 'white'} | {beta:.3f} | "
                     f"{np.mean([r['measured_trace_sigma_x'] for r in sel]):.4g} | {part} | "
                     f"{sel[0]['lyapunov_trace_sigma_x']:.4g} |")
    runs = c3["runs"]
    diffs = [r.get("max_abs_diff_vs_reference") for r in runs if r.get("max_abs_diff_vs_reference") is not None]
    lines += ["", f"Graph runs: {sum(r['ok'] for r in runs)}/{len(runs)} ok; largest |state difference| against the "
              f"in-process fleet reference: {max(diffs) if diffs else 'n/a'}; bags under `{c3['bag_root']}`.", ""]
    return lines


def ci3_figure(c3: dict[str, Any], out: Path) -> str:
    """Fig. 4: mean ± std (over seeds) reductions against noise, ours beside the paper's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for ax, metric, idx, title in ((axes[0], "action_var_reduction_pct", 0, "applied-input variance reduction [%]"),
                                   (axes[1], "cov_reduction_pct", 1, "state-covariance reduction [%]"),
                                   (axes[2], "perturbation_var_reduction_pct", 0,
                                    "perturbation (u_app - u_pi) variance reduction [%]")):
        for a_mode, style in (("injection", "-"), ("command", "--")):
            for tag, color in (("paper", "tab:blue"), ("implied", "tab:green")):
                sel = [a for a in c3["aggregate"] if a["mode"] == a_mode and a["beta_tag"] == tag]
                if not sel:
                    continue
                ax.errorbar([a["noise_level"] for a in sel], [a[metric]["mean"] for a in sel],
                            yerr=[a[metric]["std"] for a in sel], fmt="o" + style, color=color, capsize=3,
                            label=f"{a_mode}, beta {'0.85' if tag == 'paper' else 'implied'}")
        levels = sorted(ci3.PAPER_CI3)
        ax.plot([0.0, *levels], [0.0, *[ci3.PAPER_CI3[lv][idx] for lv in levels]], "s:", color="black",
                label="paper")
        ax.set_xlabel("noise level (std, normalised units)")
        ax.set_title(title, fontsize=9)
        lo = min([0.0] + [a[metric]["mean"] for a in c3["aggregate"] if np.isfinite(a[metric]["mean"])])
        if lo < -60:  # keep the paper's range readable; say what is off scale
            ax.set_ylim(-60, 100)
            ax.text(0.02, 0.03, f"off scale: down to {lo:.0f}%", transform=ax.transAxes, fontsize=7)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    path = out / "ci3_fig4.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="run_suite", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None, help="output folder (default: runs/suite-<date-time>)")
    ap.add_argument("--quick", action="store_true", help="small version for tests (2 scenarios, noise 0/0.2, "
                    "2 seeds x 8 rollouts x 40 steps; 64 synthetic rollouts)")
    ap.add_argument("--only", nargs="+", choices=["ci1", "ci2", "ci3"], default=["ci1", "ci2", "ci3"])
    ap.add_argument("--jobs", type=int, default=2, help="graph runs at a time (default 2, one per core)")
    ap.add_argument("--seed", type=int, default=0, help="synthetic Monte Carlo seed")
    ap.add_argument("--no-reference-check", action="store_true", help="skip the fleet reference comparison")
    ap.add_argument("--modes", nargs="+", choices=["injection", "command"], default=None,
                    help="CI-3 suppressor modes (default both)")
    ap.add_argument("--betas", nargs="+", choices=["paper", "implied"], default=None,
                    help="CI-3 filtered conditions: beta 0.85 (paper) and/or the implied beta (default both)")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        print(f"run_suite: error: --jobs must be >= 1, got {args.jobs}", file=sys.stderr)
        return 2
    out = args.out or Path("runs") / datetime.now().strftime("suite-%Y%m%d-%H%M%S")
    if out.exists() and any(out.iterdir()):
        print(f"run_suite: error: output folder {str(out)!r} exists and is not empty", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    report: dict[str, Any] = {"schema": SCHEMA, "quick": args.quick, "started": datetime.now().isoformat(timespec="seconds"),
                              "machine": f"{platform.node()} {platform.machine()} {platform.python_version()}",
                              "figures": []}
    if {"ci1", "ci2"} & set(args.only):
        res1, d1, d2 = run_synthetic(args.quick, args.seed)
        if "ci1" in args.only:
            report["ci1"] = d1
        if "ci2" in args.only:
            report["ci2"] = d2
        figures(res1, {f"{d2[t]['beta']:.4f}": d2[t] for t in CI2_TAGS}, out)
        report["figures"] += ["ci1.png (Fig. 2)", "ci2.png (Fig. 3)"]
        print(f"CI-1: corr(kappa, tr Sigma) = {d1['corr_trace']:.3f}, corr(kappa, G_peak) = {d1['corr_gpeak']:.3f} "
              f"(paper 0.970, 0.996); CI-2 done ({d1['wall_s']} s, {d2['wall_s']} s)")
    status = 0
    if "ci3" in args.only:
        plan = ci3.CI3Plan(**QUICK_PLAN, jobs=args.jobs) if args.quick else ci3.CI3Plan(jobs=args.jobs)
        if args.modes:
            plan.modes = list(args.modes)
        if args.betas:
            plan.betas = list(args.betas)
        runs = plan.runs()
        bar = tqdm(total=len(runs), desc="CI-3 graph runs", unit="run")

        def progress(row: dict) -> None:
            bar.set_postfix_str(f"{row['name']} {'ok' if row['ok'] else 'FAILED'}")
            bar.update(1)

        t3 = time.monotonic()
        rows = ci3.execute(plan, out / "ci3", progress, check_reference=not args.no_reference_check)
        bar.close()
        graph_wall = time.monotonic() - t3
        print(f"CI-3: {len(rows)} graph runs in {graph_wall:.1f} s; analysing the bags ...")
        t4 = time.monotonic()
        c3 = ci3.summarise(plan, rows, n_boot=200 if args.quick else 1000)
        c3.update({"bag_root": str(out / "ci3"), "graph_wall_s": round(graph_wall, 1),
                   "analysis_wall_s": round(time.monotonic() - t4, 1),
                   "vehicle_steps": len(rows) * len(plan.seeds) * plan.rollouts * plan.horizon})
        report["ci3"] = c3
        report["figures"].append(ci3_figure(c3, out) + " (Fig. 4)")
        failed = [r["name"] for r in rows if not r["ok"]]
        mism = [r["name"] for r in rows if (r.get("max_abs_diff_vs_reference") or 0) > 1e-12]
        if failed or mism:
            print(f"run_suite: FAILED graph runs {failed}; differing from the reference {mism}", file=sys.stderr)
            status = 1
    report["wall_s"] = round(time.monotonic() - t0, 1)
    (out / "report.json").write_text(json.dumps(_jsonable(report), indent=1))
    (out / "report.md").write_text(markdown(report))
    print(f"wrote {out / 'report.md'} and {out / 'report.json'} in {report['wall_s']} s")
    return status


if __name__ == "__main__":
    sys.exit(main())
