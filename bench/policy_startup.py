"""Benchmark: start-up of a policy per file format (TorchScript, ONNX, stable-baselines3 .zip).

One network in the three formats (``policy_training.train.three_formats``). For each format, a new
Python process imports the policy node's module, loads the policy through the node's loader
(``policy_from_params``) and answers one state; the figure is that process's wall time (Python's
own start included), median of ``--repeats`` runs alternated between the formats, against the
import of the node's module alone (and the LQR policy, no file) in the same run. Also says
whether torch was imported.

    source ros2_ws/env.sh
    python bench/policy_startup.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CODE = """
import json, sys
import policy_node.node
from policy_node.policies import policy_from_params
from quad_sim.scenarios import get_scenario
params = json.loads(sys.argv[1])
if params:
    policy_from_params(params, get_scenario("nominal_hover"))([0.1] * 6)
print(json.dumps({"torch": "torch" in sys.modules}))
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    from policy_training.train import three_formats

    with tempfile.TemporaryDirectory() as tmp:
        files = three_formats(Path(tmp))
        cases = {"node import": {}, "lqr": {"policy": "lqr"}} | {
            f: {"policy": f, "policy_file": str(p)} for f, p in files.items()
        }
        times: dict[str, list[float]] = {k: [] for k in cases}
        torch_used: dict[str, bool] = {}
        for _ in range(args.repeats):
            for name, params in cases.items():
                t0 = time.perf_counter()
                out = subprocess.run(
                    [sys.executable, "-c", CODE, json.dumps(params)],
                    capture_output=True,
                    text=True,
                    check=True,
                )
                times[name].append(time.perf_counter() - t0)
                torch_used[name] = json.loads(out.stdout.splitlines()[-1])["torch"]
    base = statistics.median(times["node import"])
    print(f"# policy start-up, {time.strftime('%Y-%m-%d %H:%M')}, median of {args.repeats} new processes")
    for name, ts in times.items():
        med = statistics.median(ts)
        print(
            f"{name:12s} {med:6.2f} s  ({med - base:+5.2f} s over the node's import; min {min(ts):.2f}, "
            f"max {max(ts):.2f}; "
            f"torch imported: {torch_used[name]})"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
