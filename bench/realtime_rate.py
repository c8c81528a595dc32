"""Benchmark: the highest control rate the graph holds in realtime mode for ``--seconds`` (60):
p99 period jitter under 10% of the period and no missed (late) command, no aborted episode.

Full graph (simulator in realtime mode, PPO policy, suppressor, recorder) via the harness, at
50 Hz x ``realtime_factor``. The period is measured from the recorder's receive times of
consecutive states of an episode (transport and recorder included) and, the figure judged, by
the simulator itself (EpisodeInfo.period_jitter_p99: the ticks the plant really took, worst
episode); late commands are the simulator's own count.

    source ros2_ws/env.sh && python bench/realtime_rate.py [--seconds 60] [--factors 1 2 4 8 16]
        [--priority 50 | --chain-priority 50 | --chain-slice 0.0002] [--hog 2] [--threshold 10]
        [--margins 0 0.002]

``--margins`` compares the simulator's ``deadline_margin`` (sleep to shortly before each tick,
then wait actively, the margin following the measured wake-ups, at most this), with the whole
graph's CPU per wall second beside each.

``--chain-slice S`` gives the simulator, the policy and the suppressor ``sched_slice:=S``: a
shorter fair-scheduler slice than the kernel's, so each preempts a busy neighbour when its tick
or message comes (normal scheduling, any user, Linux 6.12+).

``--hog N`` runs the whole measurement beside N busy processes at normal priority
(bench/cpu_hog.py, the project's load condition); ``--threshold`` is the p99 jitter, in % of
the period, a rate must stay under to count as held.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import resource
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from analyzer_node.bag import read_messages
from planar_quad_eval.graph.run import run_graph
from planar_quad_eval.graph.spec import GraphRunSpec

SUPPRESSOR = {"mode": "injection", "beta": 0.85, "noise_kind": "white", "noise_std": 0.1}


def one_rate(
    factor: float,
    seconds: float,
    priority: int = 0,
    margin: float = 0.0,
    chain_slice: float = 0.0,
    sim_slice: float | None = None,
) -> dict:
    dt = 0.02 / factor
    horizon = 500  # long episodes: the simulator's per-episode p99 is over 500 periods
    episodes = max(1, math.ceil(seconds / dt / (horizon + 1)))
    spec = GraphRunSpec(
        n_episodes=episodes,
        horizon=horizon,
        timing_mode="realtime",
        cmd_timeout=1.0,
        policy_params={"policy": "torchscript", "sched_slice": chain_slice},
        suppressor={**SUPPRESSOR, "sched_slice": chain_slice},
        sim_params={
            "realtime_factor": float(factor),
            "sched_priority": priority,
            "deadline_margin": margin,
            "sched_slice": chain_slice if sim_slice is None else sim_slice,
        },
        record_all=False,
    )
    with tempfile.TemporaryDirectory() as tmp:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.monotonic()
        res = run_graph(spec, Path(tmp), timeout=seconds * 3 + 120)
        wall = time.monotonic() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        last: dict[int, int] = {}
        periods = []
        late, aborted, sim_p99, sim_max = 0, 0, 0.0, 0.0
        for topic, t, m in read_messages(res.bag, ["/quad/state", "/quad/episode"]):
            if topic == "/quad/episode":
                if m.status != 0:
                    late += int(m.late_commands)
                    aborted += int(m.status == 2)
                    sim_p99, sim_max = max(sim_p99, m.period_jitter_p99), max(sim_max, m.period_max)
                continue
            if m.episode == 2**32 - 1:
                continue
            if m.episode in last:
                periods.append((t - last[m.episode]) * 1e-9)
            last[m.episode] = t
    p = np.asarray(periods)
    jitter = np.abs(p - dt)
    return {
        "rate_hz": 1 / dt,
        "steps": len(p),
        "rec_p99_jitter_pct": 100 * float(np.quantile(jitter, 0.99)) / dt,
        "p99_jitter_pct": 100 * sim_p99 / dt,
        "max_period_ms": 1e3 * sim_max,
        "median_period_ms": 1e3 * float(np.median(p)),
        "late": late,
        "aborted": aborted,
        "ok": res.ok,
        "margin_ms": 1e3 * margin,
        "graph_cpu_pct": 100 * cpu / wall,  # every node's CPU (reaped children), % of one core
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--factors", type=float, nargs="+", default=[1, 2, 4, 8, 16])
    ap.add_argument("--priority", type=int, default=0, help="simulator SCHED_FIFO priority (0 = normal)")
    ap.add_argument(
        "--chain-priority",
        type=int,
        default=0,
        help="SCHED_FIFO priority of every node of the graph (this process's, inherited; the hog "
        "stays at normal priority); needs CAP_SYS_NICE or root",
    )
    ap.add_argument(
        "--chain-slice",
        type=float,
        default=0.0,
        help="the chain's nodes' (simulator, policy, suppressor) sched_slice, s: the fair scheduler's "
        "slice of their threads, normal scheduling, any user, Linux 6.12+ (0: the kernel's default)",
    )
    ap.add_argument(
        "--sim-slice",
        type=float,
        default=None,
        help="the simulator's sched_slice, s, when it differs from --chain-slice's",
    )
    ap.add_argument("--hog", type=int, default=0, help="busy processes beside the graph (0 = none)")
    ap.add_argument("--threshold", type=float, default=10.0, help="p99 jitter limit, %% of the period")
    ap.add_argument(
        "--margins",
        type=float,
        nargs="+",
        default=[0.0],
        help="simulator deadline_margin values to compare, s (default 0, the node's default: sleep to "
        "each tick)",
    )
    args = ap.parse_args()
    sim_slice = "" if args.sim_slice is None else f"simulator slice {args.sim_slice * 1e3:g} ms, "
    print(
        f"# realtime rate, {time.strftime('%Y-%m-%d %H:%M')}, {platform.node()}, {platform.machine()}, "
        f"{args.seconds:.0f} s per rate, simulator priority {args.priority or 'normal'}, "
        f"chain priority {args.chain_priority or 'normal'}, "
        f"chain slice {f'{args.chain_slice * 1e3:g} ms' if args.chain_slice else 'default'}, {sim_slice}"
        f"{args.hog or 'no'} busy processes beside it, held = p99 jitter < {args.threshold:g}%"
    )
    hog = None
    if args.hog:
        script = Path(__file__).with_name("cpu_hog.py")
        total = len(args.margins) * len(args.factors) * (3 * args.seconds + 150)
        hog = subprocess.Popen(
            [sys.executable, str(script), "--procs", str(args.hog), "--seconds", str(total)],
            start_new_session=True,
        )
    try:
        if args.chain_priority:  # after the hog started: only the graph's processes inherit it
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.chain_priority))
        best = _measure(args)
    finally:
        if hog is not None:
            os.killpg(hog.pid, signal.SIGTERM)
            hog.wait(timeout=10)
    print(f"highest control rate held for {args.seconds:.0f} s: {best} Hz")


def _measure(args: argparse.Namespace) -> float | None:
    """Every margin at every rate, up to the first rate a margin does not hold; the best rate
    held by the last margin given."""
    best = None
    for margin in args.margins:
        best = None
        for f in args.factors:
            r = one_rate(f, args.seconds, args.priority, margin, args.chain_slice, args.sim_slice)
            held = r["ok"] and r["p99_jitter_pct"] < args.threshold and r["late"] == 0 and r["aborted"] == 0
            print(
                f"{r['rate_hz']:6.0f} Hz, margin {r['margin_ms']:.1f} ms: {r['steps']} periods, median "
                f"{r['median_period_ms']:.3f} ms, p99 jitter "
                f"{r['p99_jitter_pct']:.1f}% of the period at the simulator (worst episode; longest period "
                f"{r['max_period_ms']:.2f} ms), {r['rec_p99_jitter_pct']:.1f}% as received by the recorder, "
                f"{r['late']} late commands, {r['aborted']} aborted, graph CPU {r['graph_cpu_pct']:.0f}% of "
                f"a core -> {'held' if held else 'NOT held'}",
                flush=True,
            )
            if not held:
                break
            best = r["rate_hz"]
    return best


if __name__ == "__main__":
    main()
