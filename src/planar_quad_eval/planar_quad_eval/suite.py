"""``run_suite``: the paper's three protocols, CI-1, CI-2 and CI-3, into one report.

    ./ros2_ws/run_suite.sh [--quick] [--out DIR] [--only ci1 ci2 ci3 sweep h2h] [--jobs 2]
                           [--backend local|ray [--address ADDR]]

CI-1 and CI-2 are batched Monte Carlo on the synthetic family (:mod:`synthetic_protocols`);
CI-3 runs the planar quadrotor through the node graph (:mod:`ci3`), one graph per (scenario,
noise, condition), handed to graph workers that each keep their node processes and ROS domain
from run to run (:mod:`backends`: on this machine or on a Ray cluster), bags kept under
``DIR/ci3/``, analysis from the bags.
Writes ``DIR/report.json``, ``DIR/report.md`` and figures mirroring the paper's Fig. 2-4 and
Tables II and IV, with the paper's published figure beside each of ours.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from datetime import datetime
from pathlib import Path
from typing import Any

from analyzer_node.jsonio import write_json
from planar_quad_common.outputs import output_folder_refusal
from planar_quad_eval import ci3, ci3_summary, paper
from planar_quad_eval.backends import BACKENDS, make_backend
from planar_quad_eval.suite_report import ci3_figure, markdown
from planar_quad_eval.synthetic_report import figures, run_synthetic
from policy_node.policies import POLICY_SETS

SCHEMA = "planar_quad.suite/1"
QUICK_PLAN = dict(
    scenarios=["nominal_hover", "payload_mismatch"],
    noise_levels=[0.0, 0.2],
    seeds=[0, 1],
    rollouts=8,
    horizon=40,
    betas=list(paper.BETA_READINGS),
)


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= 2**32 - 1:
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer in [0, 4294967295]")
    return value


def _output_folder(out: Path) -> str | None:
    """Why ``out`` cannot be the suite's output folder (made here when missing), or None."""
    return output_folder_refusal(out)


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="run_suite", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None, help="output folder (default: runs/suite-<date-time>)")
    ap.add_argument(
        "--quick",
        action="store_true",
        help="small version for tests (2 scenarios, noise 0/0.2, "
        "2 seeds x 8 rollouts x 40 steps; 64 synthetic rollouts)",
    )
    ap.add_argument(
        "--only",
        nargs="+",
        choices=["ci1", "ci2", "ci3", "sweep", "h2h"],
        default=["ci1", "ci2", "ci3"],
        help="protocols to run (default ci1 ci2 ci3; sweep, the filter sweep of `sweep`, about 9 min in "
        "full, into DIR/sweep/; h2h, the head-to-head against training-time smoothing of `h2h`, "
        "1512 graph runs in full, into DIR/h2h/)",
    )
    ap.add_argument(
        "--jobs",
        type=int,
        default=2,
        help="graph workers, i.e. graph runs at a time (default 2, one per core)",
    )
    ap.add_argument(
        "--backend",
        choices=list(BACKENDS),
        default="local",
        help="where the graph workers run: local (this machine, the default) or ray (one Ray actor "
        "per worker; docs/workers.md)",
    )
    ap.add_argument(
        "--address",
        default=None,
        help="--backend ray: the cluster to join (e.g. HEAD:6379; default: RAY_ADDRESS, else a new "
        "local cluster)",
    )
    ap.add_argument("--seed", type=_seed, default=0, help="synthetic Monte Carlo seed, in [0, 2^32 - 1]")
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
        choices=list(paper.BETA_READINGS),
        default=None,
        help="CI-3 filtered conditions, one fixed beta per reading of the paper's 0.85: "
        + ", ".join(f"{k} = {v}" for k, v in paper.BETA_READINGS.items())
        + " (default both)",
    )
    ap.add_argument(
        "--policy-sets",
        nargs="+",
        choices=list(POLICY_SETS),
        default=None,
        help="CI-3 raw controllers: nominal (one policy for every plant) and/or matched (each plant "
        "its own; only the plants whose policy differs run again). Default both; --quick: nominal",
    )
    return ap


def _synthetic(args: argparse.Namespace, out: Path, report: dict[str, Any]) -> None:
    """CI-1 and/or CI-2 on every synthetic family into the report, with Fig. 2 and 3."""
    syn = run_synthetic(args.quick, args.seed)
    report["synthetic_families"] = syn["families"]
    report["reproducing_family"] = syn["reproducing_family"]
    for key in ("ci1", "ci2"):
        if key in args.only:
            report[key] = syn[key]
    report["figures"] += figures(syn, out)
    fam = syn["reproducing_family"]
    c1, rep = syn["ci1"]["families"][fam], syn["ci2"]["families"][fam]["reproduction"]
    best = rep["combinations"][0]
    print(
        f"CI-1 ({fam}): corr(kappa, tr Sigma) = {c1['corr_trace']:.3f}, corr(kappa, G_peak) = "
        f"{c1['corr_gpeak']:.3f} (paper {paper.CI1_CORR_TRACE}, {paper.CI1_CORR_GPEAK}); CI-2 ({fam}): "
        f"{best['figures_reproduced']} of {rep['of']} Table II figures under {best['convention']}"
    )


def _ci3_set(
    args: argparse.Namespace, out: Path, policy_set: str, nominal_rows: list | None, backend: Any
) -> dict:
    """One policy set's CI-3 through the graph, summarised from its bags."""
    plan = ci3.CI3Plan(**QUICK_PLAN, jobs=args.jobs) if args.quick else ci3.CI3Plan(jobs=args.jobs)
    plan.policy_set = policy_set
    if args.modes:
        plan.modes = list(args.modes)
    if args.betas:
        plan.betas = list(args.betas)
    todo = [r for r in plan.runs() if not (r["same_as_nominal"] and nominal_rows is not None)]
    rows, graph_wall = ci3.execute_with_bar(
        plan,
        out / "ci3",
        f"CI-3 graph runs ({policy_set})",
        total=len(todo),
        check_reference=not args.no_reference_check,
        nominal_rows=nominal_rows,
        backend=backend,
    )
    print(f"CI-3 ({policy_set}): {len(todo)} graph runs in {graph_wall:.1f} s; analysing the bags ...")
    t4 = time.monotonic()
    c3 = ci3_summary.summarise(plan, rows, n_boot=200 if args.quick else 1000)
    c3.update(
        {
            "bag_root": str(out / "ci3"),
            "graph_wall_s": round(graph_wall, 1),
            "analysis_wall_s": round(time.monotonic() - t4, 1),
            "vehicle_steps": len(todo) * len(plan.seeds) * plan.rollouts * plan.horizon,
        }
    )
    return c3


def _ci3(args: argparse.Namespace, out: Path, report: dict[str, Any], backend: Any) -> int:
    """CI-3 through the graph into the report (``ci3``: nominal policy; ``ci3_matched``), with
    Fig. 4; 1 when a run failed or differs from the reference."""
    sets = args.policy_sets or (["nominal"] if args.quick else list(POLICY_SETS))
    nominal_rows = None
    runs = []
    for ps in sets:
        c3 = _ci3_set(args, out, ps, nominal_rows, backend)
        report["ci3" if ps == "nominal" else f"ci3_{ps}"] = c3
        report["figures"].append(ci3_figure(c3, out, ps) + f" (Fig. 4, {ps} policies)")
        runs += c3["runs"]
        if ps == "nominal":
            nominal_rows = c3["runs"]
    for r in runs:
        for w in r.get("warnings", []) if "reused_from" not in r else []:
            print(f"run_suite: warning: {r['name']}: {w} (stack in its log)", file=sys.stderr)
    failed = [r["name"] for r in runs if not r["ok"]]
    mism = [r["name"] for r in runs if (r.get("max_abs_diff_vs_reference") or 0) > 1e-12]
    if failed or mism:
        print(f"run_suite: FAILED graph runs {failed}; differing from the reference {mism}", file=sys.stderr)
        return 1
    return 0


def _graph_protocols(args: argparse.Namespace, out: Path, report: dict[str, Any], backend: Any) -> int:
    """CI-3, the sweep and/or the head-to-head on one set of graph workers."""
    status = _ci3(args, out, report, backend) if "ci3" in args.only else 0
    if "sweep" in args.only:
        from planar_quad_eval.sweep import SweepPlan
        from planar_quad_eval.sweep_cli import QUICK, run_sweep

        plan = SweepPlan(**(QUICK if args.quick else {}), jobs=args.jobs)
        sweep, sweep_status = run_sweep(plan, out / "sweep", args.quick, backend)
        report["sweep"] = {k: sweep[k] for k in ("points", "pareto", "graph_wall_s", "figures")}
        report["figures"] += [f"sweep/{f}" for f in sweep["figures"]]
        status = status or sweep_status
    if "h2h" in args.only:
        from planar_quad_eval.h2h_cli import run_h2h

        h2h, h2h_status = run_h2h(_h2h_plan(args), out / "h2h", args.quick, backend)
        report["h2h"] = {
            k: h2h[k]
            for k in ("leaderboard", "composition", "structure", "graph_runs", "graph_wall_s", "pooling")
        }
        report["figures"] += [f"h2h/{f}" for f in h2h["figures"]]
        status = status or h2h_status
    return status


def _h2h_plan(args: argparse.Namespace) -> Any:
    from planar_quad_eval.h2h import QUICK as H2H_QUICK
    from planar_quad_eval.h2h import H2HPlan

    return H2HPlan(**(H2H_QUICK if args.quick else {}), jobs=args.jobs)


def _h2h_problems(args: argparse.Namespace) -> list[str]:
    """Why the head-to-head's policies cannot run, found before any protocol starts."""
    if "h2h" not in args.only:
        return []
    plan = _h2h_plan(args)
    missing = plan.missing_policies()
    return [f"trained policies missing: {', '.join(missing)}"] if missing else plan.policy_problems()


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.jobs < 1:
        print(f"run_suite: error: --jobs must be >= 1, got {args.jobs}", file=sys.stderr)
        return 2
    if args.address is not None and args.backend != "ray":
        print(f"run_suite: error: --address {args.address!r} is for --backend ray", file=sys.stderr)
        return 2
    problems = _h2h_problems(args)
    if problems:
        print("run_suite: error: h2h: " + "\nrun_suite: error: h2h: ".join(problems), file=sys.stderr)
        return 2
    out = args.out or Path("runs") / datetime.now().strftime("suite-%Y%m%d-%H%M%S")
    refused = _output_folder(out)
    if refused is not None:
        print(f"run_suite: error: {refused}", file=sys.stderr)
        return 2
    try:
        return _run(args, out)
    except KeyboardInterrupt:  # every graph worker was stopped by the backend's close
        print(f"run_suite: interrupted; no report written (runs done so far: {out})", file=sys.stderr)
        return 130
    except ConnectionError as exc:
        print(f"run_suite: error: {exc}", file=sys.stderr)
        return 2


def _run(args: argparse.Namespace, out: Path) -> int:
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
    status = 0
    if {"ci3", "sweep", "h2h"} & set(args.only):
        backend = make_backend(args.backend, args.jobs, out / "workers", args.address)
        report["backend"] = args.backend
        try:
            status = _graph_protocols(args, out, report, backend)
        finally:
            backend.close()
    report["wall_s"] = round(time.monotonic() - t0, 1)
    write_json(out / "report.json", report)
    (out / "report.md").write_text(markdown(report))
    print(f"wrote {out / 'report.md'} and {out / 'report.json'} in {report['wall_s']} s")
    return status


if __name__ == "__main__":
    sys.exit(main())
