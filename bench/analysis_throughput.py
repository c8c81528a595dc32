"""Benchmark: offline analysis speed against rosbags' own raw reading of the same bags, and
peak memory of the analysis for 1x and 4x the data (it streams, so it should stay flat).

Bags are written with the real BagWriter in the shape of CI-3 runs (48 episodes x 80 steps,
state + raw command + applied command + episode info), so no ROS graph is needed.

    source ros2_ws/env.sh && python bench/analysis_throughput.py [--bags 4]
    source ros2_ws/env.sh && python bench/analysis_throughput.py --suite runs/<suite-dir>

With ``--suite`` it measures the real CI-3 bags of a ``run_suite`` output folder instead (fleet
recordings): throughput of ``analyze`` over the whole set against rosbags' raw iteration of the
same bags, and the peak RSS of that analysis.
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "analyzer_node"))


def make_bags(root: Path, n: int) -> list[Path]:
    from synthetic import write_run

    rng = np.random.default_rng(0)
    bags = []
    for i in range(n):
        states = rng.normal(size=(48, 81, 6))
        u_pi = rng.normal(size=(48, 80, 2)) * 0.3
        u_app = u_pi + 0.1 * rng.normal(size=u_pi.shape)
        cond = "white" if i % 2 == 0 else "filtered"
        write_run(
            root / f"bag{i}",
            states,
            u_app,
            u_pi,
            seed=i // 2,
            condition=cond,
            beta=1.0 if cond == "white" else 0.85,
        )
        bags.append(root / f"bag{i}")
    return bags


def rosbags_raw(bags: list[Path]) -> tuple[int, float]:
    from rosbags.rosbag2 import Reader

    t0 = time.perf_counter()
    n = 0
    for b in bags:
        with Reader(b) as r:
            for _ in r.messages():
                n += 1
    return n, time.perf_counter() - t0


def analysis_time(bags: list[Path], jobs: int | None = None) -> float:
    from analyzer_node.graph_bags.analysis import analyze

    t0 = time.perf_counter()
    analyze(bags, n_boot=200, jobs=jobs)
    return time.perf_counter() - t0


def paired(bags: list[Path], repeat: int, jobs: int | None) -> tuple[int, float, float]:
    """Median times of rosbags' raw iteration and of the analysis, run alternately ``repeat``
    times in this process (the same caches and neighbours for both)."""
    raw, an = [], []
    n = 0
    for _ in range(repeat):
        n, t = rosbags_raw(bags)
        raw.append(t)
        an.append(analysis_time(bags, jobs))
    return n, float(np.median(raw)), float(np.median(an))


def peak_rss_mb(bags: list[Path]) -> tuple[float, float]:
    """Peak resident memory of a fresh process analysing ``bags``, and of its largest worker."""
    code = (
        "import sys, resource; from analyzer_node.graph_bags.analysis import analyze; analyze(sys.argv[1:], "
        "n_boot=200); "
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, "
        "resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, *map(str, bags)], capture_output=True, text=True, check=True
    )
    main, worker = (int(v) / 1024 for v in out.stdout.strip().splitlines()[-1].split())
    return main, worker


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--bags", type=int, default=4, help="bags in the 1x set (the 4x set has four times as many)"
    )
    ap.add_argument("--suite", type=Path, default=None, help="a run_suite output folder: use its CI-3 bags")
    ap.add_argument("--repeat", type=int, default=5, help="alternating runs of each side (--suite)")
    args = ap.parse_args()
    if args.suite is not None:
        bags = sorted(p.parent for p in args.suite.glob("ci3/*/bag/metadata.yaml"))
        if not bags:
            raise SystemExit(f"no CI-3 bags under {args.suite}/ci3/*/bag")
        print(f"# analysis throughput on CI-3 bags, {time.strftime('%Y-%m-%d %H:%M')}, {platform.node()}")
        rosbags_raw(bags[:1])
        analysis_time(bags[:1])
        size = sum(f.stat().st_size for b in bags for f in b.glob("*.mcap")) / 1e6
        print(f"{len(bags)} bags, {size:.0f} MB of MCAP, medians of {args.repeat} alternating runs")
        from analyzer_node.graph_bags.parallel import effective_jobs

        for jobs in (None, 1):
            n, t_raw, t_an = paired(bags, args.repeat, jobs)
            label = f"{effective_jobs(jobs, len(bags))} process(es)"
            print(
                f"rosbags raw iteration {n / t_raw:7.0f} msg/s ({t_raw:.2f} s); analysis, {label}: "
                f"{n / t_an:7.0f} msg/s ({t_an:.2f} s) = {t_raw / t_an:.2f}x"
            )
        for part in (bags[: len(bags) // 4], bags):
            main, worker = peak_rss_mb(part)
            print(f"peak RSS analysing {len(part)} bags: {main:.0f} MB, largest worker {worker:.0f} MB")
        return
    print(
        f"# analysis throughput, {time.strftime('%Y-%m-%d %H:%M')}, {platform.node()}, {platform.machine()}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        bags = make_bags(Path(tmp), 4 * args.bags)
        one, four = bags[: args.bags], bags
        rosbags_raw(one[:1])
        analysis_time(one[:1])  # warm: imports and first-use costs are not throughput
        n, t_raw = rosbags_raw(one)
        t_an = analysis_time(one)
        print(f"1x: {len(one)} bags, {n} messages")
        print(f"rosbags raw iteration: {n / t_raw:9.0f} msg/s")
        print(
            f"analysis (decode + metrics + bootstrap + Koopman): {n / t_an:9.0f} msg/s "
            f"= {t_raw / t_an:.2f}x rosbags raw iteration"
        )
        rss1, rss4 = peak_rss_mb(one)[0], peak_rss_mb(four)[0]
        print(f"peak RSS of the analysis: 1x {rss1:.0f} MB, 4x {rss4:.0f} MB (ratio {rss4 / rss1:.2f})")
        print(
            json.dumps(
                {
                    "messages_1x": n,
                    "raw_msg_s": n / t_raw,
                    "analysis_msg_s": n / t_an,
                    "ratio": t_raw / t_an,
                    "rss_mb_1x": rss1,
                    "rss_mb_4x": rss4,
                }
            )
        )
    _ = resource  # imported for the child's measurement code above


if __name__ == "__main__":
    main()
