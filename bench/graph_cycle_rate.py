"""Benchmark: lockstep cycles/s of the full graph against a bare 3-process rclpy ring, same run.

Baseline: ``bench/ring_node.py`` A -> B -> C -> A (PlanarQuadState, then RotorCommand twice,
STREAM_QOS, no work). Graph: simulator, LQR policy, suppressor (injection, white 0.1, beta
0.85) and recorder, started by the harness (``run_graph``) in lockstep; cycles/s is counted
from the recorder's receive times of the simulator's states in the episode phase. Each
executor (``PLANAR_QUAD_EXECUTOR``) is measured for both, ring before and after the graph.
The graph is measured recording every topic (state, cmd_raw, cmd, status, clock, episode) and
recording the set the analysis reads (``GraphRunSpec.record_all = False``). Also prints fleet
mode (144 rollouts per message) in vehicle-steps/s.

    source ros2_ws/env.sh && python bench/graph_cycle_rate.py [--episodes 25] [--executors single events]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from analyzer_node.bag_io import read_messages
from analyzer_node.graph_run import GraphRunSpec, run_graph
from analyzer_node.launcher import Graph, domain_lease

HERE = Path(__file__).resolve().parent
SUPPRESSOR = {"mode": "injection", "beta": 0.85, "noise_kind": "white", "noise_std": 0.1}


def ring(executor: str, cycles: int) -> float:
    """cycles/s of the bare ring with this executor."""
    with domain_lease() as domain:
        env = Graph(domain, Path(tempfile.gettempdir())).env()
        env["PLANAR_QUAD_EXECUTOR"] = executor
        procs = [subprocess.Popen([sys.executable, str(HERE / "ring_node.py"), "--role", r, "--executor", executor],
                                  env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
                 for r in ("B", "C")]
        try:
            out = subprocess.run([sys.executable, str(HERE / "ring_node.py"), "--role", "A", "--executor", executor,
                                  "--cycles", str(cycles)], env=env, capture_output=True, text=True, timeout=180)
            if out.returncode != 0:
                raise RuntimeError(out.stderr[-2000:])
            return json.loads(out.stdout.strip().splitlines()[-1])["cycles_per_s"]
        finally:
            for p in procs:
                os.killpg(p.pid, 2)
            for p in procs:
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    os.killpg(p.pid, 9)


def episode_rate(bag: Path, topic: str, per_message: int) -> float:
    """Cycles (or vehicle-steps) per second between the first and last recorded state."""
    hs = 2**32 - 1
    times = [t for _, t, m in read_messages(bag, [topic]) if (m.batch if hasattr(m, "batch") else m.episode) != hs]
    return (len(times) - 1) * per_message / ((times[-1] - times[0]) * 1e-9)


def graph(executor: str, episodes: int, fleet: bool = False, record_all: bool = True) -> float:
    os.environ["PLANAR_QUAD_EXECUTOR"] = executor
    with tempfile.TemporaryDirectory() as tmp:
        if fleet:
            spec = GraphRunSpec(scenario="nominal_hover", seeds=[0, 1, 2], n_episodes=48, horizon=80, fleet_size=144,
                                suppressor=SUPPRESSOR, policy_params={"policy": "torchscript"})
        else:
            spec = GraphRunSpec(scenario="nominal_hover", n_episodes=episodes, horizon=80, suppressor=SUPPRESSOR,
                                record_all=record_all)
        res = run_graph(spec, Path(tmp), timeout=600)
        if not res.ok:
            raise RuntimeError(f"graph run failed: {res.problems} {res.exit_codes}")
        if fleet:
            return episode_rate(res.bag, "/quad/fleet/state", 144)
        return episode_rate(res.bag, "/quad/state", 1)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=25, help="graph episodes x 80 steps (default 25 = 2000 cycles)")
    ap.add_argument("--cycles", type=int, default=2000, help="ring cycles")
    ap.add_argument("--executors", nargs="+", default=["single", "events"])
    args = ap.parse_args()
    print(f"# graph cycle rate, {time.strftime('%Y-%m-%d %H:%M')}, {platform.node()}, {platform.machine()}")
    for ex in args.executors:
        r1 = ring(ex, args.cycles)
        g = graph(ex, args.episodes)
        g2 = graph(ex, args.episodes, record_all=False)
        r2 = ring(ex, args.cycles)
        base = float(np.mean([r1, r2]))
        print(f"{ex:>7}: ring {r1:7.0f} / {r2:7.0f} cycles/s; graph recording every topic {g:7.0f} cycles/s = "
              f"{g / base:.2f}x the ring; recording the analysis set (state, cmd_raw, cmd, episode) {g2:7.0f} "
              f"cycles/s = {g2 / base:.2f}x")
    for ex in args.executors:
        f = graph(ex, 0, fleet=True)
        print(f"{ex:>7}: fleet mode (144 rollouts per message, PPO policy) {f:9.0f} vehicle-steps/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
