"""CPU seconds of a graph worker's run, process by process, beside the in-process reference's.

One local graph worker runs ``--runs`` CI-3 fleet runs (3 seeds x 48 rollouts x 80 steps,
nominal policy, injection at the stated beta), then as many minimal runs of the same graph (one
rollout of 2 steps: what a run costs whatever it does: nodes built and destroyed, endpoints
discovered, handshake, acknowledgements, bag opened and closed, the graph emptied). Each
process's CPU (user + system, its threads and children, from /proc) is read before and after,
and the driver's own; the in-process fleet reference runner (the same cores, no ROS) runs the
same full runs in this process, warm. From these it prints what a CI-3 protocol on ``--jobs``
workers costs at best: every run's CPU spread over the cores, with and without the fixed part.

    source ros2_ws/env.sh && python bench/worker_cpu.py [--runs 12] [--jobs 2]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import tempfile
import time
from pathlib import Path

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

from planar_quad_eval.graph import tasks as runs  # noqa: E402
from planar_quad_eval.graph import worker as gw  # noqa: E402
from planar_quad_eval.protocols.ci3 import plan as ci3  # noqa: E402

_TICK = os.sysconf("SC_CLK_TCK")


def _cpu(pid: int) -> float:
    """CPU seconds of a process and its live descendants."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        own = (int(fields[11]) + int(fields[12])) / _TICK
        kids = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except OSError:
        return 0.0
    return own + sum(_cpu(int(k)) for k in kids)


def _per_run(worker: gw.GraphWorker, specs: list, out: Path) -> tuple[dict[str, float], float, float]:
    """(CPU seconds a run per process, the driver's, wall seconds a run) over ``specs``."""
    procs = {name: p.proc.pid for name, p in worker._procs.procs.items()}  # type: ignore[union-attr]
    before = {n: _cpu(pid) for n, pid in procs.items()}
    me, t0 = time.process_time(), time.monotonic()
    for i, spec in enumerate(specs):
        res = worker.run(spec, out / f"run{i}")
        if not res.ok:
            raise SystemExit(f"run {i} failed: {res.problems}")
    wall, me = time.monotonic() - t0, time.process_time() - me
    return (
        {n: (_cpu(pid) - before[n]) / len(specs) for n, pid in procs.items()},
        me / len(specs),
        wall / len(specs),
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=12)
    ap.add_argument("--jobs", type=int, default=2, help="workers (cores) the floor is computed for")
    args = ap.parse_args()
    plan = ci3.CI3Plan(modes=["injection"], betas=["stated"], jobs=1)
    full = [plan.spec(r) for r in plan.runs()][: args.runs]
    minimal = [dataclasses.replace(s, seeds=[s.seeds[0]], n_episodes=1, horizon=2) for s in full]
    with tempfile.TemporaryDirectory() as tmp:
        worker = gw.GraphWorker(Path(tmp) / "workers")
        try:
            worker.start()
            worker.run(full[0], Path(tmp) / "warm-up")  # start-up is not a run's cost
            rows = {
                "full": _per_run(worker, full, Path(tmp) / "full"),
                "minimal": _per_run(worker, minimal, Path(tmp) / "minimal"),
            }
        finally:
            worker.close()
    runs.reference_rollouts(full[0])  # warm
    ref = []
    for spec in full:
        t = time.process_time()
        runs.reference_rollouts(spec)
        ref.append(time.process_time() - t)
    ref_cpu = statistics.median(ref)
    when = time.strftime("%Y-%m-%d %H:%M")
    print(f"# graph worker CPU per run, {when}, {args.runs} runs of each kind, one worker")
    names = list(rows["full"][0])
    print(f"{'':22s}" + "".join(f"{n:>11s}" for n in names) + f"{'driver':>9s}{'total':>8s}{'wall':>8s}")
    for kind, (cpu, driver, wall) in rows.items():
        total = sum(cpu.values()) + driver
        label = "full run (144 x 80)" if kind == "full" else "minimal run (1 x 2)"
        print(
            f"{label:22s}"
            + "".join(f"{cpu[n]:11.3f}" for n in names)
            + f"{driver:9.3f}{total:8.3f}{wall:8.3f}"
        )
    full_total = sum(rows["full"][0].values()) + rows["full"][1]
    fixed = sum(rows["minimal"][0].values()) + rows["minimal"][1]
    print(f"in-process reference runner, the same full run: {ref_cpu:.3f} CPU-s (warm, median)")
    print(
        f"graph / in-process CPU per full run: {full_total / ref_cpu:.1f}x; of the graph's, "
        f"{fixed:.3f} s ({100 * fixed / full_total:.0f} %) is what a minimal run costs too"
    )
    n = 32  # bench/graph_vs_inprocess.py's runs
    for what, per in (("as now", full_total), ("with no per-run fixed cost", full_total - fixed)):
        print(
            f"{n} runs on {args.jobs} cores, {what}: at least {n * per / args.jobs:.2f} s after start-up = "
            f"{n * per / args.jobs / (n * ref_cpu):.2f}x the in-process {n * ref_cpu:.2f} s"
        )


if __name__ == "__main__":
    main()
