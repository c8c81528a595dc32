"""``run_suite``: end-to-end lockstep runs of simulator + LQR policy through the node graph.

For each scenario it runs the graph (separate processes, own ROS domain, bag recorded),
checks the recorded states against the in-process reference runner, and prints and writes
per-scenario summary figures. The paper's protocols (CI-1..3) grow from here.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from datetime import datetime
from pathlib import Path

import numpy as np
from tqdm import tqdm

from analyzer_node import metrics
from analyzer_node.graph_run import GraphRunSpec, compare_with_reference, run_graph
from quad_sim.controllers import lqr_policy
from quad_sim.reference import run_reference
from quad_sim.scenarios import SCENARIO_KEYS, get_scenario


def summarise(scenario_key: str, seed: int, n_episodes: int, horizon: int, out_dir: Path) -> dict:
    """Run one scenario through the graph and summarise it against the reference runner."""
    spec = GraphRunSpec(scenario=scenario_key, seed=seed, n_episodes=n_episodes, horizon=horizon)
    result = run_graph(spec, out_dir / scenario_key)
    scenario = get_scenario(scenario_key)
    reference = run_reference(scenario, seed, n_episodes, horizon, lqr_policy(scenario))
    row: dict = {"scenario": scenario_key, "abbrev": scenario.abbrev, "exit_codes": result.exit_codes,
                 "wall_s": round(result.wall_s, 2), "bag": str(result.bag)}
    if not result.bag.joinpath("metadata.yaml").exists():
        row["error"] = "no bag was written; see logs in " + str(out_dir / scenario_key / "logs")
        return row
    rec = result.record()
    check = compare_with_reference(rec, reference)
    done = [e for e, info in sorted(rec.episodes.items()) if info["status"] == "completed"]
    row.update({
        "episodes_completed": len(done),
        "episodes_aborted": sum(info["status"] == "aborted" for info in rec.episodes.values()),
        "max_abs_diff_vs_reference": check["max_abs_state_diff"],
        "missing_states": len(check["missing"]),
        "duplicate_records": sum(check["duplicates"].values()),
    })
    if done:
        states = np.stack([rec.episode_states(e) for e in done])
        inputs = np.stack([rec.episode_commands("/quad/cmd", e) for e in done])
        row.update({
            "mean_final_state_norm": float(np.linalg.norm(states[:, -1], axis=1).mean()),
            "mean_trace_sigma_x": float(metrics.trace_state_covariance(states).mean()),
            "j_peak": float(metrics.peak_state_norm(states).mean()),
            "mean_action_variance": float(metrics.action_variance(inputs).mean()),
            "steps_per_s": round(len(done) * horizon / result.wall_s, 1),
        })
    return row


def _table(rows: list[dict]) -> str:
    head = ("| scenario | done/aborted | max abs diff vs ref | mean final norm x | mean tr Sigma_x "
            "| J_peak | action var | steps/s |")
    lines = [head, "|" + "---|" * 8]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['scenario']} | ERROR: {r['error']} |||||||")
            continue
        lines.append(
            f"| {r['abbrev']} {r['scenario']} | {r['episodes_completed']}/{r['episodes_aborted']} | "
            f"{r['max_abs_diff_vs_reference']:.3g} | {r.get('mean_final_state_norm', float('nan')):.4f} | "
            f"{r.get('mean_trace_sigma_x', float('nan')):.4f} | {r.get('j_peak', float('nan')):.4f} | "
            f"{r.get('mean_action_variance', float('nan')):.5f} | {r.get('steps_per_s', 0)} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="run_suite", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: runs/suite-<date-time>)")
    parser.add_argument("--quick", action="store_true", help="small run: 3 episodes x 40 steps per scenario")
    parser.add_argument("--episodes", type=int, default=None, help="episodes per scenario (default 10)")
    parser.add_argument("--horizon", type=int, default=None, help="steps per episode (default 80)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIO_KEYS), help="scenario keys or abbreviations")
    args = parser.parse_args(argv)
    episodes = args.episodes or (3 if args.quick else 10)
    horizon = args.horizon or (40 if args.quick else 80)
    try:
        keys = [get_scenario(s).key for s in args.scenarios]
        if episodes < 1 or horizon < 1 or args.seed < 0:
            raise ValueError(f"--episodes/--horizon must be >= 1 and --seed >= 0, got {episodes}, {horizon}, {args.seed}")
    except ValueError as exc:
        print(f"run_suite: error: {exc}", file=sys.stderr)
        return 2
    out = args.out or Path("runs") / datetime.now().strftime("suite-%Y%m%d-%H%M%S")
    if out.exists() and any(out.iterdir()):
        print(f"run_suite: error: output folder {str(out)!r} exists and is not empty", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    rows = [summarise(k, args.seed, episodes, horizon, out) for k in tqdm(keys, desc="scenarios", unit="run")]
    report = {"seed": args.seed, "episodes": episodes, "horizon": horizon, "wall_s": round(time.monotonic() - t0, 2),
              "rows": rows}
    (out / "summary.json").write_text(json.dumps(report, indent=2))
    table = _table(rows)
    (out / "summary.md").write_text(f"# Lockstep graph runs (seed {args.seed}, {episodes} x {horizon})\n\n{table}\n")
    print(table)
    print(f"\nwrote {out / 'summary.json'} and {out / 'summary.md'} ({report['wall_s']} s)")
    bad = [r["scenario"] for r in rows if "error" in r or r.get("max_abs_diff_vs_reference", 1) > 1e-12
           or r.get("missing_states", 1) or r.get("episodes_aborted", 1)]
    if bad:
        print(f"run_suite: FAILED for {bad}: graph differs from the reference runner or episodes aborted",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
