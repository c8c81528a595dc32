"""Benchmark: start-up of a protocol driver's plan, and of ``--help`` of every protocol command.

For each, a new Python process imports what the driver imports before its first graph run
(the head-to-head's plan, listing its seven methods and 1512 runs; a CLI's parser) and the
figure is that process's wall time (Python's own start included), median of ``--repeats``
runs, against ``import torch`` alone (what listing the methods cost before the method table
was torch-free) in the same run. Also says whether torch was imported.

    source ros2_ws/env.sh
    python bench/driver_startup.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

CASES = {
    "h2h plan (H2HPlan().runs())": (
        "from planar_quad_eval.protocols.h2h.plan import H2HPlan\nassert len(H2HPlan().runs()) == 1512\n"
    ),
    "sweep plan (SweepPlan().runs())": (
        "from planar_quad_eval.protocols.sweep.plan import SweepPlan\nSweepPlan().runs()\n"
    ),
    "run_suite --help": (
        "import contextlib, io\nfrom planar_quad_eval import suite\n"
        "with contextlib.suppress(SystemExit), contextlib.redirect_stdout(io.StringIO()):\n"
        "    suite.main(['--help'])\n"
    ),
    "import torch (baseline)": "import torch\n",
}
TAIL = "import sys\nprint(int('torch' in sys.modules))\n"


def once(code: str) -> tuple[float, bool]:
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code + TAIL], capture_output=True, text=True, check=True)
    return time.perf_counter() - t0, out.stdout.strip().endswith("1")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    times: dict[str, list[float]] = {k: [] for k in CASES}
    torch_seen: dict[str, bool] = {}
    for _ in range(args.repeats):  # alternated, so a busy moment costs every case alike
        for name, code in CASES.items():
            t, torch = once(code)
            times[name].append(t)
            torch_seen[name] = torch
    base = statistics.median(times["import torch (baseline)"])
    print(f"{'case':36s} {'median s':>9s} {'/ torch':>8s}  torch imported")
    for name, ts in times.items():
        m = statistics.median(ts)
        print(f"{name:36s} {m:9.3f} {m / base:8.2f}  {torch_seen[name]}")


if __name__ == "__main__":
    main()
