"""Train the head-to-head's policies: every method x training seed on the nominal-hover plant,
each into ``OUT/<method>_s<seed>/`` (TorchScript, config, learning curve, evaluation), several at
a time (each training single-threaded and seeded, so a rerun gives the same weights).

    ros2 run policy_training train_methods [--out DIR] [--methods ...] [--seeds 0 1 2] [--jobs 2]
                                       [--timesteps N] [--skip-existing] [--env ENV_ID]
                                       [--backend local|ray [--address HOST:PORT]]

With ``--env`` (a Gymnasium task) the policies are trained with the field's recipe into
``OUT/<method>_s<seed>/`` (SB3 zip, TorchScript, config, curve) and not evaluated here.

Each policy is trained and evaluated in a staging folder beside its own and replaces it whole
when both are done, so a folder is always one complete policy or absent (``--skip-existing``
keeps the complete ones and redoes the rest). Ctrl-C or SIGTERM stops every training and
evaluation it started, removes their staging folders and exits 130 (143) with one line.
Prints one JSON line per policy (its wall time) and writes ``OUT/training_times.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from planar_quad_common.protocol import U32_MAX
from policy_node.folders import (
    EVALUATED_FILES,
    TASK_FILES,
    field_root,
    incomplete,
    policy_dir_name,
    read_config,
    staging_path,
    swap_in,
    trained_root,
)
from policy_training.interrupt import interruptible
from policy_training.method_table import FIELD_METHODS, METHODS
from policy_training.ray_training import train_task_commands

#: Seconds a stopped child gets to clean up after SIGINT before it is killed.
STOP_GRACE = 10.0


@dataclass
class _Job:
    """One policy's training, then its evaluation, in its staging folder."""

    out: Path
    method: str
    seed: int
    timesteps: int | None = None
    #: A Gymnasium task (``train --env``): trained only; its evaluation is the graph's (gym_eval).
    env_id: str | None = None
    t0: float = field(default_factory=time.monotonic)
    proc: subprocess.Popen | None = None
    log: IO[str] | None = None
    stage: str = "train"
    row: dict[str, Any] = field(default_factory=dict)

    @property
    def folder(self) -> Path:
        return self.out / policy_dir_name(self.method, self.seed)

    @property
    def staging(self) -> Path:
        return staging_path(self.folder)

    def start(self) -> None:
        """The child of the current stage (a training starts from an empty staging folder)."""
        if self.log is not None:
            self.log.close()
        cmds = train_task_commands(self.staging, self.method, self.seed, self.timesteps, self.env_id)
        if self.stage == "train":
            self.t0 = time.monotonic()  # the policy's wall time: from its training's start
            shutil.rmtree(self.staging, ignore_errors=True)
            cmd = cmds[0]
        else:
            cmd = cmds[1]
        self.log = tempfile.TemporaryFile("w+")
        # its own session: a Ctrl-C in the terminal reaches this process, which stops the children
        self.proc = subprocess.Popen(
            [sys.executable, *cmd],
            stdout=self.log,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
        )

    def _tail(self, n: int) -> list[str]:
        assert self.log is not None
        self.log.seek(0)
        return [line for line in self.log.read().strip().splitlines() if line.strip()][-n:]

    def advance(self) -> bool:
        """Poll the running child; True when the job is done (its row filled)."""
        assert self.proc is not None
        rc = self.proc.poll()
        if rc is None:
            return False
        tail = self._tail(3)
        if self.stage == "train":
            self.row = {"policy": self.folder.name, "method": self.method, "seed": self.seed, "exit_code": rc}
            if rc:
                self.row["error"] = tail
                return self._finish()
            if self.env_id:
                return self._swap_in()
            self.stage = "evaluate"
            self.start()
            return False
        self.row["eval_exit_code"] = rc
        if rc:
            self.row["error"] = tail[-1:] or ["evaluate failed"]
            return self._finish()
        return self._swap_in()

    def _swap_in(self) -> bool:
        config = read_config(self.staging)
        self.row["train_wall_s"], self.row["timesteps"] = config["wall_s"], config["timesteps"]
        swap_in(self.staging, self.folder)
        return self._finish()

    def _finish(self) -> bool:
        shutil.rmtree(self.staging, ignore_errors=True)  # a failed one leaves nothing
        if self.log is not None:
            self.log.close()
        self.row["wall_s"] = round(time.monotonic() - self.t0, 1)
        return True

    def stop(self) -> None:
        """SIGINT to the child's group (it removes its own staging), SIGKILL after the grace."""
        if self.proc is not None and self.proc.poll() is None:
            with_group = os.getpgid(self.proc.pid)
            os.killpg(with_group, signal.SIGINT)
            try:
                self.proc.wait(STOP_GRACE)
            except subprocess.TimeoutExpired:
                os.killpg(with_group, signal.SIGKILL)
                self.proc.wait()
        # the training's own staging folder (train stages too), had it no time to remove it
        for leftover in [self.staging, *self.staging.parent.glob(f".{self.staging.name}.partial-*")]:
            shutil.rmtree(leftover, ignore_errors=True)


def _run(
    out: Path,
    todo: list[tuple[str, int]],
    jobs: int,
    rows: list[dict[str, Any]],
    timesteps: int | None = None,
    env_id: str | None = None,
) -> None:
    """Every (method, seed) of ``todo``, ``jobs`` at a time, each one's row appended to ``rows``
    as it ends; stops them all when interrupted."""
    pending = [_Job(out, m, s, timesteps, env_id) for m, s in todo]
    running: list[_Job] = []
    try:
        while pending or running:
            while pending and len(running) < jobs:
                job = pending.pop(0)
                job.start()
                running.append(job)
            time.sleep(0.2)
            for job in [j for j in running if j.advance()]:
                running.remove(job)
                print(json.dumps(job.row), flush=True)
                rows.append(job.row)
    except BaseException:
        for job in running:
            job.stop()
        raise


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="train_methods", description=" ".join(__doc__.split("\n\n")[0].split()))
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="the folder of <method>_s<seed>/ policies (default: the one the head-to-head runs, "
        f"{trained_root()}; a rebuild installs src/policy_node/policies there again)",
    )
    ap.add_argument(
        "--methods", nargs="+", default=None, help="training methods (default: every one of the plant's)"
    )
    ap.add_argument(
        "--env",
        default=None,
        help="a Gymnasium env id: train on that task (the field's recipe; trained only, no quadrotor "
        "evaluation) into OUT/<method>_s<seed> (default OUT: the shipped field/<env> folder)",
    )
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2], help="training seeds (default 0 1 2)")
    ap.add_argument("--jobs", type=int, default=2, help="trainings at a time (default 2, one per core)")
    ap.add_argument(
        "--backend",
        choices=["local", "ray"],
        default="local",
        help="local processes (default) or Ray tasks of one CPU each on the cluster of --address "
        "(each finished folder shipped back and swapped in here)",
    )
    ap.add_argument(
        "--address",
        default=None,
        help="--backend ray: the cluster to join (default: RAY_ADDRESS, else a new local one)",
    )
    ap.add_argument(
        "--timesteps",
        type=int,
        default=None,
        help="environment steps of each training (default: the method's)",
    )
    ap.add_argument(
        "--skip-existing",
        action="store_true",
        help="keep the complete policy folders, redo the incomplete ones",
    )
    return ap


def main(argv: list[str] | None = None) -> int:
    from planar_quad_common.outputs import output_folder_refusal

    ap = _parser()
    args = ap.parse_args(argv)
    table = FIELD_METHODS if args.env else METHODS
    methods = args.methods or list(table)
    unknown = [m for m in methods if m not in table]
    if unknown:
        plant = f"Gymnasium task {args.env}" if args.env else "quadrotor"
        ap.error(f"--methods {unknown}: no such training method for the {plant}; expected {', '.join(table)}")
    if args.env:
        from policy_training.train import check_task

        try:
            for m in methods:
                check_task(args.env, m, None)
        except ValueError as exc:
            ap.error(str(exc))
    out = args.out or (field_root() / args.env if args.env else trained_root())
    if args.jobs < 1:
        ap.error(f"--jobs {args.jobs}: expected at least 1")
    if args.address is not None and args.backend != "ray":
        ap.error(f"--address {args.address!r} is for --backend ray")
    if args.timesteps is not None and args.timesteps < 1:
        ap.error(f"--timesteps {args.timesteps}: expected a positive number of environment steps")
    bad = [s for s in args.seeds if not 0 <= s <= U32_MAX]
    if bad:
        ap.error(f"--seeds {bad}: expected integers in [0, {U32_MAX}]")
    refused = output_folder_refusal(out, must_be_empty=False)
    if refused:
        ap.error(refused)
    files = TASK_FILES if args.env else EVALUATED_FILES
    todo = [
        (m, s)
        for m in methods
        for s in args.seeds
        if not (args.skip_existing and incomplete(out / policy_dir_name(m, s), files) is None)
    ]
    # the off-policy trainings are the long ones: start them first
    todo.sort(key=lambda ms: table[ms[0]].get("algorithm") != "SAC")
    rows: list[dict[str, Any]] = []
    with interruptible("train_methods") as stopped:
        if args.backend == "ray":
            from policy_training.ray_training import run_on_ray

            run_on_ray(out, todo, args.jobs, rows, args.timesteps, args.env, args.address)
        else:
            _run(out, todo, args.jobs, rows, args.timesteps, args.env)
    _write_times(out, rows)
    if stopped.signal:
        print(
            f"train_methods: interrupted ({stopped.signal}); every training it started was stopped, the "
            f"{len(rows)} policies completed before are kept in {out}",
            file=sys.stderr,
        )
        return stopped.exit_code
    return 0 if all(r["exit_code"] == 0 and r.get("eval_exit_code", 0) == 0 for r in rows) else 1


def _write_times(out: Path, rows: list[dict[str, Any]]) -> None:
    """OUT/training_times.json: the rows of this run over those of earlier runs, by policy."""
    times = out / "training_times.json"
    old = json.loads(times.read_text()) if times.is_file() else []
    keep = {r["policy"]: r for r in old} | {r["policy"]: r for r in rows}
    times.write_text(json.dumps(sorted(keep.values(), key=lambda r: r["policy"]), indent=1) + "\n")


if __name__ == "__main__":
    sys.exit(main())
