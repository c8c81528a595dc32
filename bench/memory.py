"""Benchmark: peak RSS (VmHWM) of every node for a short and a 10x longer run, same process.

Flat memory means the ratio stays near 1: nothing grows with the number of episodes. Runs
the full graph (simulator, PPO policy, suppressor, recorder) single-vehicle and in fleet mode.

    source ros2_ws/env.sh && python bench/memory.py [--episodes 20]
"""

from __future__ import annotations

import argparse
import platform
import tempfile
import time
from pathlib import Path

from planar_quad_eval.graph.run import run_graph
from planar_quad_eval.graph.spec import GraphRunSpec

SUPPRESSOR = {"mode": "injection", "beta": 0.85, "noise_kind": "white", "noise_std": 0.1}


def peaks(spec: GraphRunSpec) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        res = run_graph(spec, Path(tmp), timeout=1800)
        if not res.ok:
            raise RuntimeError(f"run failed: {res.problems}")
        return res.peak_rss_mb


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=20, help="episodes of the short single-vehicle run")
    args = ap.parse_args()
    print(f"# memory, {time.strftime('%Y-%m-%d %H:%M')}, {platform.node()}, {platform.machine()}")
    common = {"policy_params": {"policy": "torchscript"}, "suppressor": SUPPRESSOR, "horizon": 80}
    cases = [
        (
            "single vehicle",
            GraphRunSpec(n_episodes=args.episodes, **common),
            GraphRunSpec(n_episodes=10 * args.episodes, **common),
        ),
        (
            "fleet of 144",
            GraphRunSpec(n_episodes=48, seeds=[0, 1, 2], fleet_size=144, **common),
            GraphRunSpec(n_episodes=480, seeds=[0, 1, 2], fleet_size=144, **common),
        ),
    ]
    for name, short, long in cases:
        a, b = peaks(short), peaks(long)
        n_a, n_b = len(short.rollouts()), len(long.rollouts())
        row = ", ".join(f"{k} {a[k]:.0f} -> {b[k]:.0f} MB ({b[k] / a[k]:.2f}x)" for k in sorted(a))
        print(f"{name}: {n_a} -> {n_b} rollouts: {row}")


if __name__ == "__main__":
    main()
