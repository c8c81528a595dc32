"""A bounded CPU hog: N busy processes at normal priority, ending by themselves.

    python bench/cpu_hog.py [--procs N] [--seconds S]

The load condition of the project's "under load" runs: the test suite with
``PLANAR_QUAD_LOAD=N ./ros2_ws/test.sh`` (tests/conftest.py starts this for the session and
stops it at the end), and benches run beside it (``bench/realtime_rate.py --hog``). Each
process spins in pure Python (one core each) until ``--seconds`` have passed or it is stopped;
the parent stops its children on SIGINT/SIGTERM, so nothing outlives the run.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import signal
import sys
import time


def _spin(seconds: float) -> None:
    end = time.monotonic() + seconds
    x = 0
    while time.monotonic() < end:
        for _ in range(10_000):
            x += 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="cpu_hog", description=__doc__.splitlines()[0])
    ap.add_argument(
        "--procs", type=int, default=os.cpu_count() or 2, help="busy processes (default: one per core)"
    )
    ap.add_argument("--seconds", type=float, default=600.0, help="each ends after this long (default 600)")
    args = ap.parse_args(argv)
    if args.procs < 1 or not args.seconds > 0:
        print(
            f"cpu_hog: error: --procs must be >= 1 and --seconds > 0, got {args.procs}, {args.seconds}",
            file=sys.stderr,
        )
        return 2
    procs = [mp.Process(target=_spin, args=(args.seconds,), daemon=True) for _ in range(args.procs)]
    for p in procs:
        p.start()

    def stop(_signum: int, _frame: object) -> None:
        for p in procs:
            p.terminate()

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    print(f"cpu_hog: {args.procs} busy processes for at most {args.seconds:g} s", flush=True)
    for p in procs:
        p.join()
    return 0


if __name__ == "__main__":
    sys.exit(main())
