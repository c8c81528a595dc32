"""Benchmark: lockstep cycles/s of the full graph against a bare 3-process rclpy ring, same run.

Baseline: ``bench/ring_node.py`` A -> B -> C -> A (PlanarQuadState, then RotorCommand twice,
STREAM_QOS, no work), as message objects (the bare rclpy ring of the target) and, as a second
baseline, as serialized bytes (``--raw``: the transport without message objects, which is how
the graph's one-vehicle chain takes and sends its messages), also with the graph's recorder
recording the ring's three topics (a second reader on every hop, as in the graph). Graph:
simulator, LQR policy, suppressor (injection, white 0.1, beta 0.85) and recorder, started by the harness
(``run_graph``) in lockstep; cycles/s is counted from the recorder's receive times of the
simulator's states over the episode phase (episode boundaries included). The graph is
measured recording every topic (state, cmd_raw, cmd, status, clock, episode) and recording the
set the analysis reads (``GraphRunSpec.record_all = False``). Rings and graphs are interleaved
``--repeats`` times (this machine is noisy) and the ratios are of the medians. Also prints
fleet mode (144 rollouts per message) in vehicle-steps/s.

    source ros2_ws/env.sh
    python bench/graph_cycle_rate.py [--episodes 25] [--repeats 3] [--executors events single]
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

from analyzer_node.bag import read_messages
from planar_quad_eval.graph.launcher import Graph, domain_lease
from planar_quad_eval.graph.run import run_graph
from planar_quad_eval.graph.spec import GraphRunSpec

HERE = Path(__file__).resolve().parent
SUPPRESSOR = {"mode": "injection", "beta": 0.85, "noise_kind": "white", "noise_std": 0.1}


def ring(executor: str, cycles: int, raw: bool = False, recorded: bool = False) -> float:
    """cycles/s of the bare ring with this executor (``raw``: serialized bytes in and out;
    ``recorded``: the graph's recorder node also records the ring's three topics)."""
    with (
        domain_lease() as domain,
        tempfile.TemporaryDirectory() as tmp,
        Graph(domain, Path(tmp), extra_env={"PLANAR_QUAD_EXECUTOR": executor}) as g,
    ):
        env = g.env()
        extra = ["--raw"] if raw else []
        if recorded:
            types = ["PlanarQuadState", "RotorCommand", "RotorCommand"]
            g.start(
                "analyzer_node",
                "recorder",
                "recorder",
                params={
                    "output": str(Path(tmp) / "bag"),
                    "topics": [
                        f"/ring/{t}=planar_quad_msgs/msg/{ty}" for t, ty in zip("abc", types, strict=True)
                    ],
                },
            )
            extra += ["--subscribers", "2"]
        procs = [
            subprocess.Popen(
                [sys.executable, str(HERE / "ring_node.py"), "--role", r, "--executor", executor, *extra],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                start_new_session=True,
            )
            for r in ("B", "C")
        ]
        try:
            out = subprocess.run(
                [
                    sys.executable,
                    str(HERE / "ring_node.py"),
                    "--role",
                    "A",
                    "--executor",
                    executor,
                    "--cycles",
                    str(cycles),
                    *extra,
                ],
                env=env,
                capture_output=True,
                text=True,
                timeout=180,
            )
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
    times = [
        t for _, t, m in read_messages(bag, [topic]) if (m.batch if hasattr(m, "batch") else m.episode) != hs
    ]
    return (len(times) - 1) * per_message / ((times[-1] - times[0]) * 1e-9)


def graph(executor: str, episodes: int, fleet: bool = False, record_all: bool = True) -> float:
    os.environ["PLANAR_QUAD_EXECUTOR"] = executor
    with tempfile.TemporaryDirectory() as tmp:
        if fleet:
            spec = GraphRunSpec(
                scenario="nominal_hover",
                seeds=[0, 1, 2],
                n_episodes=48,
                horizon=80,
                fleet_size=144,
                suppressor=SUPPRESSOR,
                policy_params={"policy": "torchscript"},
            )
        else:
            spec = GraphRunSpec(
                scenario="nominal_hover",
                n_episodes=episodes,
                horizon=80,
                suppressor=SUPPRESSOR,
                record_all=record_all,
            )
        res = run_graph(spec, Path(tmp), timeout=600)
        if not res.ok or res.problems:
            raise RuntimeError(f"graph run failed: {res.problems} {res.exit_codes}")
        if fleet:
            return episode_rate(res.bag, "/quad/fleet/state", 144)
        return episode_rate(res.bag, "/quad/state", 1)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--episodes", type=int, default=25, help="graph episodes x 80 steps (default 25 = 2000 cycles)"
    )
    ap.add_argument("--cycles", type=int, default=2000, help="ring cycles")
    ap.add_argument(
        "--repeats", type=int, default=3, help="interleaved rounds of rings and graphs (default 3)"
    )
    ap.add_argument("--executors", nargs="+", default=["events", "single"])
    ap.add_argument("--no-fleet", action="store_true", help="skip the fleet-mode figure")
    args = ap.parse_args()
    print(
        f"# graph cycle rate, {time.strftime('%Y-%m-%d %H:%M')}, {platform.node()}, {platform.machine()}, "
        f"{os.cpu_count()} cores; cycles/s per round, ratios of the medians"
    )
    for ex in args.executors:
        rows: dict[str, list[float]] = {
            "ring": [],
            "raw ring": [],
            "raw ring, recorded": [],
            "graph (every topic)": [],
            "graph (analysis set)": [],
        }
        for _ in range(args.repeats):
            rows["ring"].append(ring(ex, args.cycles))
            rows["graph (every topic)"].append(graph(ex, args.episodes))
            rows["raw ring"].append(ring(ex, args.cycles, raw=True))
            rows["graph (analysis set)"].append(graph(ex, args.episodes, record_all=False))
            rows["raw ring, recorded"].append(ring(ex, args.cycles, raw=True, recorded=True))
        med = {k: float(np.median(v)) for k, v in rows.items()}
        for k, v in rows.items():
            ratio = (
                ""
                if "ring" in k
                else (
                    f" = {med[k] / med['ring']:.2f}x the ring; "
                    f"{med[k] / med['raw ring']:.2f}x the raw ring, "
                    f"{med[k] / med['raw ring, recorded']:.2f}x recorded"
                )
            )
            print(f"{ex:>7}: {k:20s} {' '.join(f'{x:6.0f}' for x in v)}  median {med[k]:6.0f}{ratio}")
    if not args.no_fleet:
        for ex in args.executors:
            f = graph(ex, 0, fleet=True)
            print(f"{ex:>7}: fleet mode (144 rollouts per message, PPO policy) {f:9.0f} vehicle-steps/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
