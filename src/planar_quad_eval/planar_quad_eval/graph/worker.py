"""A graph worker: the node processes started once in their own domain, handed run after run.

No rclpy. The four processes (recorder, policy, suppressor, simulator) are ``ros2 run`` with
``PLANAR_QUAD_WORKER=1`` (:mod:`planar_quad_common.worker`): for each run each builds a new
node from the run's params file, so a run's bag equals the bag of a graph started for it
alone (``tests/graph/test_graph_worker.py``). Start-up (processes, imports, DDS discovery of
the participants) is paid once per worker instead of once per run.

A run in which a process died, a node did not end or the graph did not empty is reported as
:func:`planar_quad_eval.graph.run.run_graph` reports it; the worker then stops its processes
and starts new ones in a new domain for the next run (a killed participant's endpoints stay
in its domain's graph until its lease expires).
"""

from __future__ import annotations

import json
import queue
import subprocess
import threading
import time
from contextlib import ExitStack
from pathlib import Path
from typing import Any

from planar_quad_eval.graph.launcher import Graph, NodeProcess, domain_lease, ros_args, stop_all, wait_all
from planar_quad_eval.graph.shm import remove_stale_segments
from planar_quad_eval.graph.spec import GraphRunResult, GraphRunSpec, graph_nodes, problems_of

#: The processes of a worker, in start order: (name, package, executable).
ROLES = (
    ("recorder", "analyzer_node", "recorder"),
    ("policy", "policy_node", "policy"),
    ("suppressor", "suppressor_node", "suppressor"),
    ("quad_sim", "quad_sim", "sim"),
)
#: What a worker run sets beyond the run's own parameters (none of it reaches the data): the
#: simulator starts at once after the handshake (the recorder said it is ready; the chain
#: answered) and probes every 20 ms; the recorder does not end on the run's last episode but
#: when the worker ends it, after the chain's nodes saw every command of theirs acknowledged,
#: so its drain only has to empty its own queue (2 ms without a message: an acknowledged
#: message is already in the recorder's reader and queued for its executor).
WORKER_DEFAULTS = {"quad_sim": {"startup_settle": 0.0, "handshake_period": 0.02}}
WORKER_OVERRIDES = {"recorder": {"stop_on_run_end": False, "drain_seconds": 0.002}}
#: Wall seconds a node has to end after its run's ``end`` request (a SIGINT's grace).
END_GRACE = 5.0
#: Wall seconds the recorder has to close its bag once asked to.
RECORDER_GRACE = 15.0


class _Processes:
    """The worker's processes in one domain, their replies gathered on one queue."""

    def __init__(self, log_dir: Path, plant: str = "quad_sim") -> None:
        #: The simulator's package (quad_sim, or gym_sim for a Gymnasium plant).
        self.plant = plant
        self.stack = ExitStack()
        self.domain = self.stack.enter_context(domain_lease())
        # Every node spins the EventsExecutor: the suppressor's default, the wait-set executor
        # (memory bounded by its QoS depth when a foreign stack floods it), costs it 0.14
        # core-seconds per CI-3 run more, and a worker's suppressor faces only its own graph.
        env = {"PLANAR_QUAD_WORKER": "1", "PLANAR_QUAD_EXECUTOR": "events"}
        self.graph = Graph(self.domain, log_dir, extra_env=env)
        self.replies: queue.Queue[tuple[str, dict[str, Any] | None]] = queue.Queue()
        self.procs: dict[str, NodeProcess] = {}
        for name, package, executable in ROLES:
            package = plant if name == "quad_sim" else package
            node = self.procs[name] = self.graph.start(package, executable, name, pipes=True)
            threading.Thread(target=self._read, args=(name, node.proc), daemon=True).start()

    def _read(self, name: str, proc: subprocess.Popen) -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            try:
                self.replies.put((name, json.loads(line)))
            except json.JSONDecodeError:
                self.replies.put((name, {"event": "garbled", "line": line.strip()}))
        self.replies.put((name, None))  # the process closed its stdout: it ended

    def send(self, name: str, request: dict[str, Any]) -> bool:
        proc = self.procs[name].proc
        try:
            assert proc.stdin is not None
            proc.stdin.write(json.dumps(request) + "\n")
            proc.stdin.flush()
        except (BrokenPipeError, OSError, ValueError):
            return False
        return True

    def close(self) -> dict[str, int]:
        """End of input first (each process ends its run and exits), then SIGINT, SIGKILL."""
        for node in self.procs.values():
            try:
                assert node.proc.stdin is not None
                node.proc.stdin.close()
            except (BrokenPipeError, OSError):
                pass
        wait_all(list(self.procs.values()), END_GRACE)
        codes = stop_all(list(self.procs.values()))
        remove_stale_segments(self.graph.t_created)
        self.stack.close()
        return codes


class GraphWorker:
    """Run after run on one graph's processes (see the module docstring). A context manager;
    :meth:`close` stops every process it started, whatever happened."""

    def __init__(self, log_dir: Path | str) -> None:
        self.log_dir = Path(log_dir)
        self.generation = 0
        self.runs = 0
        self._procs: _Processes | None = None

    @property
    def domain(self) -> int | None:
        return None if self._procs is None else self._procs.domain

    def start(self) -> None:
        """Start the processes now (a run starts them when they are not running)."""
        self._processes()

    def _processes(self, plant: str = "quad_sim") -> _Processes:
        """The running processes, started anew when none run or they run another plant."""
        if self._procs is not None and self._procs.plant != plant:
            self.restart()
        if self._procs is None:
            self.generation += 1
            self._procs = _Processes(self.log_dir / f"generation-{self.generation}", plant)
        return self._procs

    def run(self, spec: GraphRunSpec, out_dir: Path | str, timeout: float = 300.0) -> GraphRunResult:
        """Run ``spec`` on the worker's processes into ``out_dir/bag``, as
        :func:`~planar_quad_eval.graph.run.run_graph` would; logs in ``out_dir/logs``."""
        if spec.respawn:
            raise ValueError(
                f"respawn={spec.respawn} refused: a worker does not restart a node mid-run; "
                "use run_graph for a run that must carry on after a node dies"
            )
        out_dir = Path(out_dir)
        bag, logs = out_dir / "bag", out_dir / "logs"
        logs.mkdir(parents=True, exist_ok=True)
        procs = self._processes("gym_sim" if spec.env_id else "quad_sim")
        self.runs += 1
        run_id = self.runs
        t0 = time.monotonic()
        nodes = graph_nodes(spec, bag, procs.domain)
        for n in nodes:
            params = {**WORKER_DEFAULTS.get(n.name, {}), **n.params, **WORKER_OVERRIDES.get(n.name, {})}
            args = ros_args(n.name, params, n.remaps, logs)
            procs.send(n.name, {"op": "run", "id": run_id, "args": args, "log": str(logs / f"{n.name}.log")})
        session = _RunSession(procs, run_id, [n.name for n in nodes], t0)
        codes, events, peaks, healthy = session.follow(timeout)
        wall = time.monotonic() - t0
        result = GraphRunResult(
            bag=bag,
            exit_codes=codes,
            wall_s=wall,
            domain=procs.domain,
            logs={
                n.name: (logs / f"{n.name}.log").read_text(errors="replace")
                for n in nodes
                if (logs / f"{n.name}.log").exists()
            },
            events=events,
            peak_rss_mb=peaks,
        )
        result.problems = problems_of(result, codes)
        if not healthy:
            self.restart()
        return result

    def restart(self) -> None:
        """Stop the processes; the next run starts new ones in a new domain."""
        if self._procs is not None:
            self._procs.close()
            self._procs = None

    def close(self) -> None:
        self.restart()

    def __enter__(self) -> GraphWorker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _RunSession:
    """Follows one run's replies: the simulator's end, then the chain's, then the recorder's."""

    def __init__(self, procs: _Processes, run_id: int, names: list[str], t0: float) -> None:
        self.procs, self.run_id, self.names, self.t0 = procs, run_id, names, t0
        self.done: dict[str, int] = {}
        self.quiet: dict[str, bool] = {}
        self.peaks: dict[str, float] = {}
        self.gone: set[str] = set()
        self.events: list[dict[str, Any]] = []

    def _t(self) -> float:
        return round(time.monotonic() - self.t0, 3)

    def _take(self, timeout: float) -> None:
        """Handle the next reply, if one arrives within ``timeout`` seconds."""
        try:
            name, msg = self.procs.replies.get(timeout=timeout)
        except queue.Empty:
            return
        if msg is None:
            if name not in self.gone:
                self.gone.add(name)
                code = self.procs.procs[name].wait(END_GRACE)
                if name in self.names and name not in self.done:
                    self.events.append(
                        {
                            "node": name,
                            "event": "exited",
                            "exit_code": code,
                            "t": self._t(),
                            "restarted": False,
                        }
                    )
            return
        if msg.get("id") != self.run_id:
            return
        if msg.get("event") == "done":
            self.done[name] = int(msg["exit_code"])
            if msg.get("error"):  # the worker refused the run's arguments or log path
                self.events.append({"node": name, "event": "refused", "error": msg["error"], "t": self._t()})
        elif msg.get("event") == "quiet":
            self.quiet[name] = bool(msg.get("quiet"))
            self.peaks[name] = float(msg.get("peak_rss_mb", 0.0))

    def _wait(self, names: list[str], what: dict, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while any(n not in what and n not in self.gone for n in names):
            left = deadline - time.monotonic()
            if left <= 0:
                return
            self._take(min(left, 0.5))

    def _end(self, names: list[str]) -> None:
        for n in names:
            if n not in self.done and n not in self.gone:
                self.procs.send(n, {"op": "end", "id": self.run_id})

    def follow(
        self, timeout: float
    ) -> tuple[dict[str, int | None], list[dict[str, Any]], dict[str, float], bool]:
        """Exit codes, events, peak RSS and whether the worker can take the next run."""
        self._wait(["quad_sim"], self.done, timeout)
        if "quad_sim" not in self.done and "quad_sim" not in self.gone:
            self.events.append({"node": "quad_sim", "event": "timeout", "t": self._t()})
            self._end(["quad_sim"])
            self._wait(["quad_sim"], self.done, END_GRACE)
        chain = [n for n in self.names if n not in ("quad_sim", "recorder")]
        self._end(chain)  # the run is over: the chain has nothing left to answer
        self._wait(chain, self.done, END_GRACE)  # ... and saw its last commands acknowledged
        self._end(["recorder"])  # it drains what it holds and closes the bag
        self._wait(["recorder"], self.done, RECORDER_GRACE)
        if not self.gone:  # (after a death the worker restarts anyway: its graph cannot empty soon)
            self._wait(self.names, self.quiet, END_GRACE + 10.0)  # (an idle process has no run to end)
        codes: dict[str, int | None] = {n: self.done.get(n, self._code(n)) for n in self.names}
        healthy = not self.gone and all(self.quiet.get(n) for n in self.names)
        return codes, self.events, self.peaks, healthy

    def _code(self, name: str) -> int | None:
        return self.procs.procs[name].proc.poll()
