"""Train the head-to-head's policies: every method x training seed on the nominal-hover plant,
each into ``OUT/<method>_s<seed>/`` (TorchScript, config, learning curve, evaluation), several at
a time (each training single-threaded and seeded, so a rerun gives the same weights).

    ros2 run policy_node train_methods [--out src/policy_node/policies] [--methods ...]
                                       [--seeds 0 1 2] [--jobs 2] [--skip-existing]

Prints one JSON line per policy (its wall time) and writes ``OUT/training_times.json``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from policy_node.methods import METHODS


def policy_dir_name(method: str, seed: int) -> str:
    """The shipped folder of one trained policy."""
    return f"{method}_s{seed}"


def _one(out: Path, method: str, seed: int) -> dict:
    """Train then evaluate one policy in child processes (a failure is that policy's alone)."""
    folder = out / policy_dir_name(method, seed)
    t0 = time.monotonic()
    train = subprocess.run(
        [
            sys.executable,
            "-m",
            "policy_node.train",
            "--out",
            str(folder),
            "--method",
            method,
            "--seed",
            str(seed),
            "--quiet",
        ],  # fmt: skip
        capture_output=True,
        text=True,
    )
    row: dict = {"policy": folder.name, "method": method, "seed": seed, "exit_code": train.returncode}
    if train.returncode == 0:
        ev = subprocess.run(
            [sys.executable, "-m", "policy_node.evaluate", "--policy-dir", str(folder), "--out", str(folder)],
            capture_output=True,
            text=True,
        )
        row["eval_exit_code"] = ev.returncode
        if ev.returncode:
            row["error"] = ev.stderr.strip().splitlines()[-1:] or ["evaluate failed"]
        config = json.loads((folder / "config.json").read_text())
        row["train_wall_s"] = config["wall_s"]
        row["timesteps"] = config["timesteps"]
    else:
        row["error"] = train.stderr.strip().splitlines()[-3:]
    row["wall_s"] = round(time.monotonic() - t0, 1)
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="train_methods", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "policies")
    ap.add_argument("--methods", nargs="+", choices=list(METHODS), default=list(METHODS))
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--jobs", type=int, default=2, help="trainings at a time (default 2, one per core)")
    ap.add_argument("--skip-existing", action="store_true", help="keep folders that already hold a policy.pt")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error(f"--jobs {args.jobs}: expected at least 1")
    todo = [
        (m, s)
        for m in args.methods
        for s in args.seeds
        if not (args.skip_existing and (args.out / policy_dir_name(m, s) / "policy.pt").is_file())
    ]
    # the off-policy trainings are the long ones: start them first
    todo.sort(key=lambda ms: METHODS[ms[0]].get("algorithm") != "SAC")
    rows = []
    with ThreadPoolExecutor(args.jobs) as pool:
        for row in pool.map(lambda ms: _one(args.out, *ms), todo):
            print(json.dumps(row), flush=True)
            rows.append(row)
    times = args.out / "training_times.json"
    old = json.loads(times.read_text()) if times.is_file() else []
    keep = {r["policy"]: r for r in old} | {r["policy"]: r for r in rows}
    times.write_text(json.dumps(sorted(keep.values(), key=lambda r: r["policy"]), indent=1) + "\n")
    return 0 if all(r["exit_code"] == 0 and r.get("eval_exit_code", 0) == 0 for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
