"""Start graph nodes as separate processes with ``ros2 run``, each graph in its own domain.

No rclpy: this is process management for tests, the harness and scripts. Every process gets
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and the graph's ``ROS_DOMAIN_ID``; a graph stops
the processes it started (by PID, SIGINT then SIGKILL) when it leaves its ``with`` block,
whatever happened inside.
"""

from __future__ import annotations

import fcntl
import os
import random
import shutil
import signal
import subprocess
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from planar_quad_eval.graph.shm import remove_stale_segments

#: Domains handed out by :func:`domain_lease`: the IDs the ROS 2 docs ("About domain ID") call
#: safe on Linux. The RTPS ports of domains 102-214 (7400 + 250 d + ...) fall inside the
#: ephemeral port range (32768-60999) every other socket draws from; 233+ fail; 0 is left to the
#: user's own graph.
SAFE_DOMAINS = (*range(1, 102), *range(215, 233))
_LOCK_DIR = Path(tempfile.gettempdir()) / "planar_quad_domains"


class NoFreeDomain(RuntimeError):
    """Every safe ROS_DOMAIN_ID is held by another run on this machine."""


def shell_lease_candidates() -> str:
    """The lock folder and the safe domains in random order, one line, for a shell script that
    takes the same lease as :func:`domain_lease` with ``flock`` (ros2_ws/examples/lease_domain.sh)."""
    _LOCK_DIR.mkdir(parents=True, exist_ok=True)
    candidates = list(SAFE_DOMAINS)
    random.shuffle(candidates)
    return " ".join([str(_LOCK_DIR), *map(str, candidates)])


@contextmanager
def domain_lease(domains: tuple[int, ...] = SAFE_DOMAINS) -> Iterator[int]:
    """Hold a ROS_DOMAIN_ID no other run on this machine holds (flock on a file per domain),
    from ``domains``; :class:`NoFreeDomain` says so when all of them are held."""
    _LOCK_DIR.mkdir(parents=True, exist_ok=True)
    candidates = list(domains)
    random.shuffle(candidates)
    for domain in candidates:
        fh = open(_LOCK_DIR / f"{domain}.lock", "w")
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            continue
        try:
            yield domain
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
            fh.close()
        return
    raise NoFreeDomain(
        f"no free ROS_DOMAIN_ID: all {len(candidates)} safe domains "
        f"({'1-101, 215-232' if domains == SAFE_DOMAINS else ', '.join(map(str, sorted(domains)))}) are held "
        f"by other runs on this machine (lock files in {_LOCK_DIR}); wait for one to end or run fewer "
        "at a time"
    )


def ros2_executable() -> str:
    """The ``ros2`` command: a real ROS 2 CLI or the workspace's stand-in (``source ros2_ws/env.sh``)."""
    exe = shutil.which("ros2")
    if exe is None:
        raise RuntimeError("no 'ros2' command on PATH: run 'source ros2_ws/env.sh' first")
    return exe


def ros_args(
    name: str,
    params: dict[str, Any] | None,
    remaps: dict[str, str] | None,
    params_dir: Path,
    params_files: list[str | Path] | None = None,
) -> list[str]:
    """A node's ``--ros-args``: the given params files, ``params`` written to
    ``params_dir/<name>.params.yaml``, and ``-r from:=to`` for each remap."""
    args = ["--ros-args"]
    for f in params_files or []:
        args += ["--params-file", str(f)]
    if params:
        pfile = Path(params_dir) / f"{name}.params.yaml"
        pfile.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}, sort_keys=True))
        args += ["--params-file", str(pfile)]
    for src, dst in (remaps or {}).items():
        args += ["-r", f"{src}:={dst}"]
    return args


@dataclass
class NodeProcess:
    """One started node: its command, process and log file."""

    name: str
    argv: list[str]
    proc: subprocess.Popen
    log_path: Path

    @property
    def pid(self) -> int:
        return self.proc.pid

    def wait(self, timeout: float) -> int | None:
        """Exit code, or None if still running after ``timeout`` seconds."""
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def log(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def stop(self, grace: float = 5.0) -> int:
        """SIGINT, then SIGKILL after ``grace`` seconds; only this process's own group."""
        if self.proc.poll() is None:
            _signal_group(self.proc.pid, signal.SIGINT)
            try:
                self.proc.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                self._dump_stacks()
                _signal_group(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=grace)
        return self.proc.returncode

    def _dump_stacks(self) -> None:
        """Before the SIGKILL of a node that ignored SIGINT: SIGUSR1 makes it write every
        thread's stack to its log (``run_node`` registers faulthandler), so the hang can be read."""
        try:
            os.kill(self.proc.pid, signal.SIGUSR1)
        except ProcessLookupError:
            return
        time.sleep(0.5)


def _signal_group(pid: int, sig: int) -> None:
    try:
        os.killpg(pid, sig)  # started with start_new_session: group id == our child's pid
    except ProcessLookupError:
        pass


@dataclass
class Graph:
    """Processes of one graph run, sharing a domain and a log directory."""

    domain: int
    log_dir: Path
    extra_env: dict[str, str] = field(default_factory=dict)
    nodes: list[NodeProcess] = field(default_factory=list)
    #: Wall time the graph was made: shared-memory segments its killed processes left after it
    #: are removed when it ends (:mod:`planar_quad_eval.graph.shm`).
    t_created: float = field(default_factory=time.time)

    def env(self) -> dict[str, str]:
        env = dict(os.environ)
        env.update(self.extra_env)
        env["ROS_DOMAIN_ID"] = str(self.domain)
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        env.pop("ROS_LOCALHOST_ONLY", None)
        env["PYTHONUNBUFFERED"] = "1"
        # rcl's own log files stay with the run (beside the nodes' logs), not in ~/.ros/log,
        # unless the caller named a place
        env.setdefault("ROS_LOG_DIR", str(Path(self.log_dir).resolve() / "rcl"))
        return env

    def start(
        self,
        package: str,
        executable: str,
        name: str,
        params: dict[str, Any] | None = None,
        remaps: dict[str, str] | None = None,
        params_files: list[str | Path] | None = None,
        pipes: bool = False,
    ) -> NodeProcess:
        """``ros2 run package executable --ros-args [--params-file F] [-r from:=to]``. ``pipes``:
        stdin and stdout are pipes to this process (a graph worker's requests and answers) and
        only stderr goes to the log."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        argv = [ros2_executable(), "run", package, executable]
        argv += ros_args(name, params, remaps, self.log_dir, params_files)
        log_path = self.log_dir / f"{name}.log"
        with open(log_path, "w") as log:
            streams: dict[str, Any] = (
                {
                    "stdin": subprocess.PIPE,
                    "stdout": subprocess.PIPE,
                    "stderr": log,
                    "text": True,
                    "bufsize": 1,
                }
                if pipes
                else {"stdin": subprocess.DEVNULL, "stdout": log, "stderr": subprocess.STDOUT}
            )
            proc = subprocess.Popen(argv, env=self.env(), start_new_session=True, **streams)
        node = NodeProcess(name, argv, proc, log_path)
        self.nodes.append(node)
        return node

    def restart(self, node: NodeProcess) -> NodeProcess:
        """Start an exited node again with the same command line (log appended); the new
        process takes the old one's place in :attr:`nodes`."""
        if node.proc.poll() is None:
            raise RuntimeError(
                f"node {node.name!r} (pid {node.pid}) is still running; stop it before a restart"
            )
        with open(node.log_path, "a") as log:
            log.write(f"\n--- restarted after exit code {node.proc.returncode} ---\n")
            log.flush()
            proc = subprocess.Popen(
                node.argv,
                stdout=log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                env=self.env(),
                start_new_session=True,
            )
        new = NodeProcess(node.name, node.argv, proc, node.log_path)
        self.nodes[self.nodes.index(node)] = new
        return new

    def stop_all(self) -> None:
        """Stop every process this graph started (see :func:`stop_all`)."""
        stop_all(list(reversed(self.nodes)))

    def __enter__(self) -> Graph:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop_all()
        remove_stale_segments(self.t_created)


def stop_all(nodes: list[NodeProcess], grace: float = 5.0) -> dict[str, int]:
    """SIGINT to every node at once, then wait; SIGKILL whatever is left after ``grace`` s.
    Stopping them together rather than one by one saves a shutdown time per node."""
    for n in nodes:
        if n.proc.poll() is None:
            _signal_group(n.pid, signal.SIGINT)
    codes = wait_all(nodes, grace)
    return {n.name: (codes[n.name] if codes[n.name] is not None else n.stop(grace)) for n in nodes}


def wait_all(nodes: list[NodeProcess], timeout: float) -> dict[str, int | None]:
    """Wait up to ``timeout`` seconds in total for the nodes to exit; their exit codes."""
    deadline = time.monotonic() + timeout
    return {n.name: n.wait(max(0.0, deadline - time.monotonic())) for n in nodes}
