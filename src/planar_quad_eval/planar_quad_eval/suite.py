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
import platform
import sys
import time
from dataclasses import asdict
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from analyzer_node.jsonio import write_json
from planar_quad_eval import ci3, ci3_summary, paper
from planar_quad_eval.suite_report import CI2_TAGS, ci3_figure, markdown
from planar_quad_eval.synthetic_cli import figures
from planar_quad_eval.synthetic_protocols import ALPHAS, beta_for_variance_ratio, run_ci1, run_ci2

SCHEMA = "planar_quad.suite/1"
QUICK_PLAN = dict(
    scenarios=["nominal_hover", "payload_mismatch"],
    noise_levels=[0.0, 0.2],
    seeds=[0, 1],
    rollouts=8,
    horizon=40,
    betas=["paper", "implied"],
)


def run_synthetic(quick: bool, seed: int) -> tuple[Any, dict[str, Any], dict[str, Any]]:
    """CI-1 (21 alphas) and CI-2 at beta 0.85 and at the paper-implied beta; timings."""
    rollouts, n_boot = (64, 200) if quick else (512, 2000)
    t0 = time.perf_counter()
    res1 = run_ci1(seed, rollouts=rollouts, alphas=ALPHAS, n_boot=n_boot)
    t1 = time.perf_counter()
    implied = beta_for_variance_ratio(paper.CI2_ACTION_VAR[1] / paper.CI2_ACTION_VAR[0])
    res2 = {
        "at_beta_0.85": run_ci2(paper.BETA, seed, rollouts=rollouts, n_boot=n_boot),
        "at_implied_beta": run_ci2(implied, seed, rollouts=rollouts, n_boot=n_boot),
    }
    t2 = time.perf_counter()
    d1 = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in asdict(res1).items()}
    d1.update(
        {
            "rollouts": rollouts,
            "horizon": 80,
            "eigenvalues_spread": float(np.ptp(res1.eigenvalues, axis=0).max()),
            "rho_spread": float(np.ptp(res1.rho)),
            "wall_s": round(t1 - t0, 3),
            "paper": {
                "corr_trace": paper.CI1_CORR_TRACE,
                "corr_trace_ci": paper.CI1_CORR_TRACE_CI,
                "corr_gpeak": paper.CI1_CORR_GPEAK,
                "corr_gpeak_ci": paper.CI1_CORR_GPEAK_CI,
            },
        }
    )
    res2["wall_s"] = round(t2 - t1, 3)
    res2["paper"] = {
        "beta": paper.BETA,
        "action_var": paper.CI2_ACTION_VAR,
        "trace_sigma_x": paper.CI2_TRACE_SIGMA_X,
        "j_peak": paper.CI2_J_PEAK,
        "g_peak": paper.CI2_G_PEAK,
    }
    return res1, d1, res2


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="run_suite", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None, help="output folder (default: runs/suite-<date-time>)")
    ap.add_argument(
        "--quick",
        action="store_true",
        help="small version for tests (2 scenarios, noise 0/0.2, "
        "2 seeds x 8 rollouts x 40 steps; 64 synthetic rollouts)",
    )
    ap.add_argument("--only", nargs="+", choices=["ci1", "ci2", "ci3"], default=["ci1", "ci2", "ci3"])
    ap.add_argument("--jobs", type=int, default=2, help="graph runs at a time (default 2, one per core)")
    ap.add_argument("--seed", type=int, default=0, help="synthetic Monte Carlo seed")
    ap.add_argument("--no-reference-check", action="store_true", help="skip the fleet reference comparison")
    ap.add_argument(
        "--modes",
        nargs="+",
        choices=["injection", "command"],
        default=None,
        help="CI-3 suppressor modes (default both)",
    )
    ap.add_argument(
        "--betas",
        nargs="+",
        choices=["paper", "implied"],
        default=None,
        help=f"CI-3 filtered conditions: beta {paper.BETA} (paper) and/or the implied beta (default both)",
    )
    return ap


def _synthetic(args: argparse.Namespace, out: Path, report: dict[str, Any]) -> None:
    """CI-1 and/or CI-2 into the report, with Fig. 2 and 3."""
    res1, d1, d2 = run_synthetic(args.quick, args.seed)
    if "ci1" in args.only:
        report["ci1"] = d1
    if "ci2" in args.only:
        report["ci2"] = d2
    figures(res1, {f"{d2[t]['beta']:.4f}": d2[t] for t in CI2_TAGS}, out)
    report["figures"] += ["ci1.png (Fig. 2)", "ci2.png (Fig. 3)"]
    print(
        f"CI-1: corr(kappa, tr Sigma) = {d1['corr_trace']:.3f}, corr(kappa, G_peak) = {d1['corr_gpeak']:.3f} "
        f"(paper {paper.CI1_CORR_TRACE}, {paper.CI1_CORR_GPEAK}); CI-2 done ({d1['wall_s']} s, "
        f"{d2['wall_s']} s)"
    )


def _ci3(args: argparse.Namespace, out: Path, report: dict[str, Any]) -> int:
    """CI-3 through the graph into the report, with Fig. 4; 1 when a run failed or differs
    from the reference."""
    plan = ci3.CI3Plan(**QUICK_PLAN, jobs=args.jobs) if args.quick else ci3.CI3Plan(jobs=args.jobs)
    if args.modes:
        plan.modes = list(args.modes)
    if args.betas:
        plan.betas = list(args.betas)
    bar = tqdm(total=len(plan.runs()), desc="CI-3 graph runs", unit="run")

    def progress(row: dict) -> None:
        bar.set_postfix_str(f"{row['name']} {'ok' if row['ok'] else 'FAILED'}")
        bar.update(1)

    t3 = time.monotonic()
    rows = ci3.execute(plan, out / "ci3", progress, check_reference=not args.no_reference_check)
    bar.close()
    graph_wall = time.monotonic() - t3
    print(f"CI-3: {len(rows)} graph runs in {graph_wall:.1f} s; analysing the bags ...")
    t4 = time.monotonic()
    c3 = ci3_summary.summarise(plan, rows, n_boot=200 if args.quick else 1000)
    c3.update(
        {
            "bag_root": str(out / "ci3"),
            "graph_wall_s": round(graph_wall, 1),
            "analysis_wall_s": round(time.monotonic() - t4, 1),
            "vehicle_steps": len(rows) * len(plan.seeds) * plan.rollouts * plan.horizon,
        }
    )
    report["ci3"] = c3
    report["figures"].append(ci3_figure(c3, out) + " (Fig. 4)")
    failed = [r["name"] for r in rows if not r["ok"]]
    mism = [r["name"] for r in rows if (r.get("max_abs_diff_vs_reference") or 0) > 1e-12]
    if failed or mism:
        print(f"run_suite: FAILED graph runs {failed}; differing from the reference {mism}", file=sys.stderr)
        return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.jobs < 1:
        print(f"run_suite: error: --jobs must be >= 1, got {args.jobs}", file=sys.stderr)
        return 2
    out = args.out or Path("runs") / datetime.now().strftime("suite-%Y%m%d-%H%M%S")
    if out.exists() and any(out.iterdir()):
        print(f"run_suite: error: output folder {str(out)!r} exists and is not empty", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    report: dict[str, Any] = {
        "schema": SCHEMA,
        "quick": args.quick,
        "started": datetime.now().isoformat(timespec="seconds"),
        "machine": f"{platform.node()} {platform.machine()} {platform.python_version()}",
        "figures": [],
    }
    if {"ci1", "ci2"} & set(args.only):
        _synthetic(args, out, report)
    status = _ci3(args, out, report) if "ci3" in args.only else 0
    report["wall_s"] = round(time.monotonic() - t0, 1)
    write_json(out / "report.json", report)
    (out / "report.md").write_text(markdown(report))
    print(f"wrote {out / 'report.md'} and {out / 'report.json'} in {report['wall_s']} s")
    return status


if __name__ == "__main__":
    sys.exit(main())
