"""``train_methods --backend ray``: each policy's training (and, on the quadrotor, its evaluation)
as a Ray task of one CPU on any node of a cluster, the finished folder shipped back to the
driver, which swaps it in whole as a local training does (a folder is one complete policy or
absent). Each training is single-threaded and seeded, so a policy trained on a Ray node is the
one a local training gives, weight for weight.

The task runs the same commands as a local job (``python -m policy_training.train``, then
``policy_training.evaluate``), in a scratch folder of its node; a node that dies costs a retry of
its task (Ray's ``max_retries``). Ctrl-C cancels every pending task.
"""

from __future__ import annotations

import io
import json
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path
from typing import Any

#: Times Ray reruns a task whose worker or node died.
TASK_RETRIES = 1


def train_task_commands(out: Path, method: str, seed: int, timesteps: int | None, env_id: str | None):
    """The commands of one policy, in order (the same as a local job's): train, then evaluate on
    the quadrotor (a Gymnasium task's evaluation is the graph's)."""
    train = [
        "-m",
        "policy_training.train",
        "--out",
        str(out),
        "--method",
        method,
        "--seed",
        str(seed),
        "--quiet",
    ]
    train += ["--timesteps", str(timesteps)] if timesteps else []
    train += ["--env", env_id] if env_id else []
    cmds = [train]
    if not env_id:
        cmds.append(["-m", "policy_training.evaluate", "--policy-dir", str(out), "--out", str(out)])
    return cmds


def _remote_training(method: str, seed: int, timesteps: int | None, env_id: str | None):
    """On a Ray node: the policy's commands in a scratch folder; ``(exit code, last lines, the
    folder as a gzipped tar or None)``."""
    scratch = Path(tempfile.mkdtemp(prefix="policy_training_ray_"))
    try:
        out = scratch / "policy"
        for cmd in train_task_commands(out, method, seed, timesteps, env_id):
            proc = subprocess.run([sys.executable, *cmd], capture_output=True, text=True)
            if proc.returncode:
                lines = [ln for ln in (proc.stdout + proc.stderr).splitlines() if ln.strip()]
                return proc.returncode, lines[-3:], None
        buf = io.BytesIO()
        with tarfile.open(fileobj=buf, mode="w:gz") as tar:
            tar.add(out, arcname="policy")
        return 0, [], buf.getvalue()
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _unpack(blob: bytes, staging: Path) -> None:
    """The shipped folder into ``staging`` (fresh)."""
    shutil.rmtree(staging, ignore_errors=True)
    staging.parent.mkdir(parents=True, exist_ok=True)
    unpacked = staging.parent / f"{staging.name}.unpack"
    shutil.rmtree(unpacked, ignore_errors=True)
    with tarfile.open(fileobj=io.BytesIO(blob), mode="r:gz") as tar:
        tar.extractall(unpacked, filter="data")
    (unpacked / "policy").rename(staging)
    shutil.rmtree(unpacked, ignore_errors=True)


def run_on_ray(
    out: Path,
    todo: list[tuple[str, int]],
    jobs: int,
    rows: list[dict[str, Any]],
    timesteps: int | None = None,
    env_id: str | None = None,
    address: str | None = None,
) -> None:
    """Every (method, seed) of ``todo`` as Ray tasks, ``jobs`` at a time, each one's row appended
    to ``rows`` (and printed) as it ends; joins the cluster at ``address`` (None: ``RAY_ADDRESS``
    or a new local one). Pending tasks are cancelled when interrupted."""
    import ray

    from policy_node.folders import policy_dir_name, read_config, staging_path, swap_in

    own = not ray.is_initialized()
    if own:
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    remote = ray.remote(num_cpus=1, max_retries=TASK_RETRIES)(_remote_training)
    queue = list(todo)
    pending: dict[Any, tuple[str, int, float]] = {}
    try:
        while queue or pending:
            while queue and len(pending) < jobs:
                m, s = queue.pop(0)
                pending[remote.remote(m, s, timesteps, env_id)] = (m, s, time.monotonic())
            ready, _ = ray.wait(list(pending), num_returns=1)
            m, s, t0 = pending.pop(ready[0])
            folder = out / policy_dir_name(m, s)
            row: dict[str, Any] = {"policy": folder.name, "method": m, "seed": s, "backend": "ray"}
            try:
                rc, tail, blob = ray.get(ready[0])
            except ray.exceptions.RayError as exc:
                rc, tail, blob = 1, [str(exc).splitlines()[-1] if str(exc) else type(exc).__name__], None
            row["exit_code"] = rc
            if rc == 0 and blob is not None:
                staging = staging_path(folder)
                _unpack(blob, staging)
                config = read_config(staging)
                row["train_wall_s"], row["timesteps"] = config["wall_s"], config["timesteps"]
                swap_in(staging, folder)
            else:
                row["error"] = tail
            row["wall_s"] = round(time.monotonic() - t0, 1)
            print(json.dumps(row), flush=True)
            rows.append(row)
    except BaseException:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
    finally:
        if own:
            ray.shutdown()
