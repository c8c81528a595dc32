"""A Gymnasium plant's fleet graph run against the same rollouts in-process.

    python bench/gym_fleet.py [--env Hopper-v5] [--episodes 48] [--horizon 1000] [--repeat 3]
                              [--policy-file FILE] [--no-suppressor]

One fleet graph run of ``--episodes`` rollouts (seed 0) of up to ``--horizon`` steps, the policy
(an SB3 zip; default a fresh PPO of the env's sizes) and the suppressor's smoother at beta 0.5
with white action noise; timed from the graph's start (processes, imports, discovery, handshake)
to its bag closed, by a graph worker started beforehand (its second run: what a protocol's runs
cost) and by a graph started for the run alone. In-process: the fleet reference runner over the
same rollouts in this process, everything imported (*warm*). The measurements alternate over
``--repeat`` rounds; the medians and the ratios are printed, and the bag is compared with the
reference (largest difference, which must be 0).
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

from planar_quad_eval.graph.gym_reference import gym_differences, gym_reference_rollouts  # noqa: E402
from planar_quad_eval.graph.run import run_graph  # noqa: E402
from planar_quad_eval.graph.spec import GraphRunSpec  # noqa: E402
from planar_quad_eval.graph.worker import GraphWorker  # noqa: E402


def _policy(env_id: str, out: Path) -> str:
    from stable_baselines3 import PPO

    from gym_sim.envs import make_plant_env

    model = PPO("MlpPolicy", make_plant_env(env_id), seed=0, device="cpu", n_steps=64)
    model.save(out / "policy.zip")
    return str(out / "policy.zip")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="Hopper-v5")
    ap.add_argument("--episodes", type=int, default=48)
    ap.add_argument("--horizon", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--policy-file", default=None)
    ap.add_argument("--no-suppressor", action="store_true")
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="gym_fleet_"))
    try:
        policy = args.policy_file or _policy(args.env, tmp)
        spec = GraphRunSpec.fleet_run(
            args.env,
            [0],
            args.episodes,
            args.horizon,
            env_id=args.env,
            policy_params={"policy": "sb3", "policy_file": policy},
            suppressor=None if args.no_suppressor else {"beta": 0.5, "noise_kind": "white", "noise_std": 0.1},
            record_all=False,
        )
        times: dict[str, list[float]] = {"in-process": [], "worker": [], "graph": []}
        steps = 0
        with GraphWorker(tmp / "worker") as worker:
            worker.run(spec, tmp / "warm-up")  # the worker's processes started and warm
            for r in range(args.repeat):
                t0 = time.perf_counter()
                ref = gym_reference_rollouts(spec)
                times["in-process"].append(time.perf_counter() - t0)
                steps = sum(len(x.u_app) for x in ref)
                t0 = time.perf_counter()
                res = worker.run(spec, tmp / f"worker-{r}")
                times["worker"].append(time.perf_counter() - t0)
                assert res.ok, res.problems
                t0 = time.perf_counter()
                res2 = run_graph(spec, tmp / f"graph-{r}")
                times["graph"].append(time.perf_counter() - t0)
                assert res2.ok, res2.problems
                diff = max(max(gym_differences(b.bag, ref).values()) for b in (res, res2))
                print(
                    f"round {r}: "
                    + ", ".join(f"{k} {v[-1]:.2f} s" for k, v in times.items())
                    + f"; diff {diff}"
                )
        med = {k: statistics.median(v) for k, v in times.items()}
        print(
            f"{args.env}: {args.episodes} episodes, {steps} env steps; medians of {args.repeat}: "
            + ", ".join(f"{k} {v:.2f} s" for k, v in med.items())
        )
        print(
            f"ratio to in-process: worker {med['worker'] / med['in-process']:.2f}x, "
            f"graph started for the run {med['graph'] / med['in-process']:.2f}x"
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
