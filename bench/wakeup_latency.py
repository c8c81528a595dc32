"""How late a loop sleeping to absolute deadlines wakes up, by fair-scheduler slice and load.

No ROS: one process sleeps (``time.sleep``) to each ``--period`` deadline for ``--seconds`` and
records how late it woke, with the kernel's default slice and with each ``--slices`` value
(``planar_quad_common.sched``: normal scheduling, any user, Linux 6.12+), alone and beside
``--hog`` busy processes at the default slice (bench/cpu_hog.py), alternated ``--repeats``
times. What the realtime simulator's tick can do at best on this machine, without the graph.

    source ros2_ws/env.sh && python bench/wakeup_latency.py [--period 0.01] [--seconds 8]
        [--slices 0.0001 0.0003] [--hog 2] [--repeats 3]
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from planar_quad_common.sched import fair_slice, set_fair_slice


def lateness(period: float, seconds: float) -> np.ndarray:
    """Seconds each wake-up came after its deadline."""
    late = []
    t = time.monotonic()
    for _ in range(int(seconds / period)):
        t += period
        wait = t - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        late.append(time.monotonic() - t)
    return np.asarray(late)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--period", type=float, default=0.01)
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--slices", type=float, nargs="+", default=[0.0001, 0.0003])
    ap.add_argument("--hog", type=int, default=2, help="busy processes in the loaded rounds (0: quiet only)")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    default = fair_slice()
    print(
        f"# wake-up lateness, {time.strftime('%Y-%m-%d %H:%M')}, period {args.period * 1e3:g} ms, "
        f"{args.seconds:g} s a round, kernel's default slice {default * 1e3:g} ms; us: p50 p99 max"
    )
    hog_script = Path(__file__).with_name("cpu_hog.py")
    for load in [0] + ([args.hog] if args.hog else []):
        for r in range(args.repeats):
            hog = None
            if load:
                cmd = [sys.executable, str(hog_script), "--procs", str(load), "--seconds", "600"]
                hog = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL)
                time.sleep(0.5)
            try:
                for s in [0.0, *args.slices]:
                    set_fair_slice(s)  # (0: back to the kernel's default)
                    late = 1e6 * lateness(args.period, args.seconds)
                    p50, p99 = np.quantile(late, [0.5, 0.99])
                    label = f"slice {s * 1e3:g} ms" if s else "default slice"
                    print(
                        f"{'quiet' if not load else f'{load} busy':7s} [{r + 1}] {label:16s} "
                        f"{p50:7.0f} {p99:7.0f} {late.max():7.0f}",
                        flush=True,
                    )
            finally:
                if hog is not None:
                    hog.send_signal(signal.SIGTERM)
                    hog.wait(timeout=10)
    set_fair_slice(0.0)


if __name__ == "__main__":
    main()
