"""Where graph runs execute (docs/workers.md). No rclpy.

- :class:`LocalBackend` (``--backend local``, the default): ``jobs`` graph workers on this
  machine, each a thread driving one :class:`~planar_quad_eval.graph.worker.GraphWorker`.
- :class:`RayBackend` (``--backend ray [--address ADDR]``): ``jobs`` Ray actors, each holding
  its graph worker on whichever host Ray placed it, its domain leased on that host.

Both run every task through :func:`planar_quad_eval.graph.tasks.run_row` (the same retries, the same
reference check, the same row), so the report does not depend on the backend.
"""

from __future__ import annotations

import dataclasses
import io
import os
import queue
import secrets
import shutil
import tarfile
import threading
from pathlib import Path
from typing import Any

from planar_quad_eval.graph.contracts import BACKENDS, Backend, Progress, RunRow, RunTask
from planar_quad_eval.graph.tasks import RUN_RETRIES, run_row
from planar_quad_eval.graph.worker import GraphWorker

#: A file the driver writes into ``--out`` so a Ray worker can tell whether it sees the same
#: folder (shared storage): when it does not, it writes under a folder of its own and ships the
#: run's folder back.
_MARK = ".planar_quad_out"


class LocalBackend:
    """``jobs`` graph workers on this machine; a task goes to the next free one."""

    def __init__(self, jobs: int, log_dir: Path | str) -> None:
        if jobs < 1:
            raise ValueError(f"jobs={jobs} refused: expected at least 1 graph worker")
        self.workers = [GraphWorker(Path(log_dir) / f"worker-{i}") for i in range(jobs)]

    def run_all(self, tasks: list[RunTask[Any]], progress: Progress = None) -> list[RunRow[Any]]:
        todo: queue.Queue[RunTask[Any]] = queue.Queue()
        for t in tasks:
            todo.put(t)
        rows: list[RunRow[Any]] = []
        lock = threading.Lock()
        errors: list[BaseException] = []

        def drive(worker: GraphWorker) -> None:
            while not errors:
                try:
                    task = todo.get_nowait()
                except queue.Empty:
                    return
                try:
                    row = run_row(task, worker.run)
                except BaseException as exc:  # said by the caller, after the other workers stop
                    errors.append(exc)
                    return
                with lock:
                    rows.append(row)
                    if progress is not None:
                        progress(row)

        threads = [threading.Thread(target=drive, args=(w,), daemon=True) for w in self.workers]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
        if errors:
            raise errors[0]
        return rows

    def close(self) -> None:
        for w in self.workers:
            w.close()


def _ray_actor_class() -> Any:
    import ray

    @ray.remote(num_cpus=1, max_restarts=0)
    class RayGraphWorker:
        """One graph worker on a Ray node; runs tasks, ships their folders back if need be."""

        def __init__(self) -> None:
            import tempfile

            self.scratch = Path(tempfile.mkdtemp(prefix="planar_quad_ray_"))
            self.worker = GraphWorker(self.scratch / "worker")

        def run(self, task: RunTask[Any], mark: str) -> tuple[RunRow[Any], bytes | None]:
            shared = _sees(Path(task.out), mark)
            local = task if shared else dataclasses.replace(task, out=str(self.scratch / "out"))
            row = run_row(local, self.worker.run)
            if shared:
                return row, None
            folder = Path(local.out) / task.name
            buf = io.BytesIO()
            with tarfile.open(fileobj=buf, mode="w:gz") as tar:
                tar.add(folder, arcname=task.name)
            shutil.rmtree(folder, ignore_errors=True)
            return row, buf.getvalue()

        def close(self) -> None:
            self.worker.close()
            shutil.rmtree(self.scratch, ignore_errors=True)

    return RayGraphWorker


def _sees(out: Path, mark: str) -> bool:
    if not mark:
        return False
    try:
        return (out / _MARK).read_text() == mark
    except OSError:
        return False


class RayBackend:
    """``jobs`` Ray actors, one graph worker each (see the module docstring). Connects to the
    cluster at ``address`` (None: start a local one, or join ``RAY_ADDRESS``). ``ship_bags``:
    every run's folder comes back to the driver even where the actor sees ``--out``."""

    def __init__(
        self,
        jobs: int,
        address: str | None = None,
        init_kwargs: dict[str, Any] | None = None,
        ship_bags: bool = False,
    ) -> None:
        import ray

        if jobs < 1:
            raise ValueError(f"jobs={jobs} refused: expected at least 1 Ray actor")
        self._own = not ray.is_initialized()
        if self._own:
            target = address if address is not None else os.environ.get("RAY_ADDRESS")
            check_reachable(target)
            try:
                ray.init(address=address, include_dashboard=False, log_to_driver=False, **(init_kwargs or {}))
            except ConnectionError as exc:
                raise ConnectionError(f"{exc}; {connect_hint(target)}") from None
        cls = _ray_actor_class()
        self.actors = [cls.remote() for _ in range(jobs)]
        self.mark = secrets.token_hex(8)
        self.ship_bags = ship_bags

    def run_all(self, tasks: list[RunTask[Any]], progress: Progress = None) -> list[RunRow[Any]]:
        import ray

        outs = {Path(t.out) for t in tasks}
        for out in outs:
            out.mkdir(parents=True, exist_ok=True)
            (out / _MARK).write_text(self.mark)
        todo = list(reversed(tasks))
        free = list(self.actors)
        pending: dict[Any, tuple[Any, RunTask[Any], int]] = {}
        rows: list[RunRow[Any]] = []
        while todo or pending:
            while todo and free:
                task, actor = todo.pop(), free.pop()
                pending[actor.run.remote(task, "" if self.ship_bags else self.mark)] = (actor, task, 0)
            ready, _ = ray.wait(list(pending), num_returns=1)
            actor, task, lost = pending.pop(ready[0])
            try:
                row, shipped = ray.get(ready[0])
            except ray.exceptions.RayActorError:
                # the actor (or its host) died: a new actor takes the task, same seeds
                if lost >= RUN_RETRIES:
                    raise
                new = _ray_actor_class().remote()
                self.actors[self.actors.index(actor)] = new
                pending[new.run.remote(task, "" if self.ship_bags else self.mark)] = (new, task, lost + 1)
                continue
            free.append(actor)
            if shipped is not None:
                row = _unpack(shipped, Path(task.out), task.name, row)
            rows.append(row)
            if progress is not None:
                progress(row)
        return rows

    def close(self) -> None:
        import ray

        for a in self.actors:
            try:
                ray.get(a.close.remote(), timeout=30)
            except Exception:
                pass
            ray.kill(a)
        if self._own:
            ray.shutdown()


def _unpack(shipped: bytes, out: Path, name: str, row: RunRow[Any]) -> RunRow[Any]:
    """Unpack a run folder shipped back by a Ray worker into ``out/name``; the row's bag path
    then points there."""
    target = out / name
    shutil.rmtree(target, ignore_errors=True)
    with tarfile.open(fileobj=io.BytesIO(shipped), mode="r:gz") as tar:
        tar.extractall(out, filter="data")
    return dataclasses.replace(row, bag=str(target / "bag"))


def check_reachable(address: str | None, timeout: float = 5.0) -> None:
    """ConnectionError at once when nothing answers at a Ray cluster's ``host:port`` (ray.init
    retries for minutes without a word); None, ``auto`` and ``local`` are not addresses."""
    if address in (None, "", "auto", "local"):
        return
    assert address is not None
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        raise ConnectionError(f"Ray address {address!r}: expected HOST:PORT (e.g. 127.0.0.1:6379)")
    import socket

    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as exc:
        raise ConnectionError(
            f"no Ray cluster answers at {address!r} ({exc.strerror or exc}); start one with "
            "`ray start --head` there, or leave --address out for a local cluster (docs/workers.md)"
        ) from None


#: What a client needs to join a cluster of this Ray (docs/workers.md).
AUTH_VARS = ("RAY_AUTH_MODE", "RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH")
SINGLE_HOST_VAR = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


def connect_hint(address: str | None) -> str:
    """Why a cluster that answers may still refuse this client, and what to set: Ray's token
    authentication and, for a cluster kept on one host's loopback, Ray's single-host setting,
    each as the cluster has it (Ray never falls back between modes)."""
    shown = {v: "***" if v == "RAY_AUTH_TOKEN" else os.environ.get(v) for v in (*AUTH_VARS, SINGLE_HOST_VAR)}
    have = ", ".join(f"{v}={val}" for v, val in shown.items() if os.environ.get(v))
    hint = (
        "a cluster with token authentication (RAY_AUTH_MODE=token) takes clients that set "
        "RAY_AUTH_MODE=token and its token (RAY_AUTH_TOKEN, RAY_AUTH_TOKEN_PATH, or ~/.ray/auth_token), "
        "one without it clients that set neither"
    )
    host = (address or "").removeprefix("ray://").rpartition(":")[0]
    if host in ("127.0.0.1", "localhost", "::1"):
        hint += (
            f"; a cluster kept on loopback (started with {SINGLE_HOST_VAR}=0) takes clients that set "
            f"{SINGLE_HOST_VAR}=0 too (Ray otherwise turns 127.0.0.1 into this host's external address)"
        )
    return f"{hint}; this shell has {have or 'none of them'} (docs/workers.md)"


def make_backend(kind: str, jobs: int, log_dir: Path, address: str | None = None) -> Backend:
    """The backend ``--backend`` names (``address``: for ``ray`` only; run_suite refuses it
    with ``local``)."""
    if kind == "local":
        return LocalBackend(jobs, log_dir)
    if kind == "ray":
        return RayBackend(jobs, address)
    raise ValueError(f"backend {kind!r} unknown; expected one of {', '.join(BACKENDS)}")
