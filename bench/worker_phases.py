"""Where a graph worker's run goes, phase by phase: one local worker, ``--runs`` CI-3 fleet runs
(3 seeds x 48 rollouts x 80 steps, nominal policy), every reply of every node process timed by
the driver from the run's request (the worker protocol's ``done`` and ``quiet`` answers), and
each node's own log lines timed against the same clock (the nodes log on the monotonic clock's
wall equivalent: ROS log time). Medians over the runs after the first.

    source ros2_ws/env.sh && python bench/worker_phases.py [--runs 8]
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import tempfile
import time
from pathlib import Path

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

from planar_quad_eval.graph import worker as gw  # noqa: E402
from planar_quad_eval.protocols.ci3 import plan as ci3  # noqa: E402

_LINE = re.compile(r"\[(\d+\.\d+)\]\s*\[([^\]]+)\]:\s*(.*)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=8)
    args = ap.parse_args()
    plan = ci3.CI3Plan(modes=["injection"], betas=["stated"], jobs=1)
    specs = [plan.spec(r) for r in plan.runs()][: args.runs]
    replies: list[tuple[float, str, dict]] = []
    take = gw._RunSession._take

    def traced(self: gw._RunSession, timeout: float) -> None:
        n = self.procs.replies.qsize()
        take(self, timeout)
        _ = n

    # the reply queue, timed as the driver sees each reply
    orig_put = None
    with tempfile.TemporaryDirectory() as tmp:
        t_start = time.monotonic()
        worker = gw.GraphWorker(Path(tmp) / "workers")
        worker.start()
        q = worker._procs.replies  # type: ignore[union-attr]
        orig_put = q.put

        def put(item: tuple, *a: object, **k: object) -> None:  # each reply timed as it arrives
            replies.append((time.monotonic(), item[0], item[1] or {}))
            orig_put(item, *a, **k)

        q.put = put  # type: ignore[method-assign]
        rows = []
        try:
            for i, spec in enumerate(specs):
                replies.clear()
                t0 = time.monotonic()
                t0_wall = time.time()
                res = worker.run(spec, Path(tmp) / f"run{i}")
                t1 = time.monotonic()
                phases = {}
                for t, node, msg in replies:
                    ev = msg.get("event")
                    if ev in ("done", "quiet"):
                        phases[f"{node} {ev}"] = t - t0
                logs = {}
                for node, text in res.logs.items():
                    lines = [m for m in (_LINE.search(ln) for ln in text.splitlines()) if m]
                    if lines:
                        logs[f"{node} first log"] = float(lines[0].group(1)) - t0_wall
                        logs[f"{node} last log"] = float(lines[-1].group(1)) - t0_wall
                rows.append({"wall": t1 - t0, **phases, **logs, "ok": res.ok})
                if i == 0:
                    print(f"worker start to first run's end: {t1 - t_start:.2f} s; run 0 {t1 - t0:.3f} s")
        finally:
            worker.close()
    keys = sorted(
        {k for r in rows[1:] for k in r if k != "ok"},
        key=lambda k: statistics.median([r[k] for r in rows[1:] if k in r]),
    )
    print(f"# {len(rows) - 1} runs after the first, seconds from the run's request, median (min-max)")
    for k in keys:
        v = [r[k] for r in rows[1:] if k in r]
        print(f"{k:28s} {statistics.median(v):7.3f}  ({min(v):.3f}-{max(v):.3f})")
    print("all ok" if all(r["ok"] for r in rows) else "FAILED runs")


if __name__ == "__main__":
    main()
