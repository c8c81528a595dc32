"""Worker mode of a node process: started once, handed run after run (docs/workers.md).

Started with ``PLANAR_QUAD_WORKER=1``, a node executable (``ros2 run quad_sim sim`` ...) does
not build its node at once. It reads one JSON request per line on stdin and answers each run
with one JSON line on what was its stdout; everything it logs goes to the file the run names
(between runs, to the process's own stderr).

- ``{"op": "run", "id": ID, "args": ["--ros-args", ...], "log": PATH}``: build a new node with
  these node-local ROS arguments (params files, remaps), spin it until it finishes, an ``end``
  request or a signal, stop it and destroy it, answer ``{"id": ID, "event": "done",
  "exit_code": N}``; then wait until the graph holds no topic endpoint of any node (its peers
  end their runs meanwhile) and answer ``{"id": ID, "event": "quiet", "quiet": true|false,
  "peak_rss_mb": MB}`` (false: endpoints still there after ``QUIET_TIMEOUT``).
- ``{"op": "end", "id": ID}``: end that run as SIGINT ends a node (a policy or a suppressor
  never finishes by itself).
- End of stdin, SIGINT, SIGTERM: end the current run, then the process.

Nothing of a run outlives it: each run's node is new (parameters, filter state, noise stream,
counters, publishers and their latched history), and a run is answered only once no endpoint
of it, or of its peers, is left in the graph, so a driver that starts the next run after every
process answered cannot have it match a past run's endpoint.
"""

from __future__ import annotations

import json
import os
import queue
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

from planar_quad_common.excerpt import excerpt

#: Node-local ROS arguments (``--ros-args ...``) the next node is built with (read by
#: :class:`planar_quad_common.node.ManagedNode`); set for each run a worker is handed.
NODE_ARGS: list[str] | None = None
#: Topics every node has whatever it does; the graph counts as quiet when only these remain.
_ALWAYS_THERE = {"/rosout", "/parameter_events"}
#: How long a finished run waits for its peers' endpoints to leave the graph.
QUIET_TIMEOUT = 10.0


class _Requests:
    """stdin read on a thread: run requests queued in order, ``end`` requests and end of input
    applied to the spin loop's stop flags at once."""

    def __init__(self, stop: dict[str, bool]) -> None:
        self.stop = stop
        self.runs: queue.Queue[dict[str, Any] | None] = queue.Queue()
        self.current: Any = None
        self.ended: set[Any] = set()
        self.lock = threading.Lock()
        #: Wakes the spin loop of the current run (its executor's ``wake``), so that an
        #: ``end`` takes effect at once rather than at the loop's next 50 ms check.
        self.wake: Callable[[], None] | None = None
        threading.Thread(target=self._read, name="worker-requests", daemon=True).start()

    def _read(self) -> None:
        try:
            for line in sys.stdin:
                self._take(line)
        finally:  # end of input (a driver or an actor gone) ends the process, whatever came before
            with self.lock:
                self.stop["requested"] = self.stop["exit"] = True
                if self.wake is not None:
                    self.wake()
            self.runs.put(None)

    def _take(self, line: str) -> None:
        """One request line; anything but a JSON object with a known ``op`` is refused by name
        (on the process's stderr) and the next line read."""
        try:
            req = json.loads(line)
        except (json.JSONDecodeError, RecursionError) as exc:
            _say(f"refused request {excerpt(line.strip())}: {excerpt(str(exc), 120)}")
            return
        if not isinstance(req, dict):
            _say(f"refused request {excerpt(line.strip())}: expected a JSON object with an 'op'")
            return
        if req.get("op") == "run":
            self.runs.put(req)
        elif req.get("op") == "end":
            with self.lock:
                self.ended.add(_hashable(req.get("id")))
                if _hashable(req.get("id")) == self.current:
                    self.stop["requested"] = True
                    if self.wake is not None:
                        self.wake()
        else:
            _say(f"refused request with op {excerpt(req.get('op'))}: expected 'run' or 'end'")

    def begin(self, run_id: Any) -> None:
        with self.lock:
            self.current = run_id = _hashable(run_id)
            self.stop["requested"] = self.stop["exit"] or run_id in self.ended

    def next(self) -> dict[str, Any] | None:
        while not self.stop["exit"]:
            try:
                return self.runs.get(timeout=0.2)
            except queue.Empty:
                continue
        return None


def _say(text: str) -> None:
    print(f"worker: {text}", file=sys.stderr, flush=True)


def _hashable(run_id: Any) -> Any:
    """A run id as a set member (ids are numbers or strings; anything else by its JSON text)."""
    return run_id if isinstance(run_id, (int, float, str, type(None))) else json.dumps(run_id)


def _peak_rss_mb() -> float:
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


def _wait_quiet(probe: Any, timeout: float, stop: dict[str, bool]) -> bool:
    """Wait until the graph holds no topic endpoint but the ever-present ones (or the process
    is asked to end: a driver that stops a worker after a death does not wait for it)."""
    deadline = time.monotonic() + timeout
    while not stop["exit"]:
        topics = {name for name, _types in probe.get_topic_names_and_types()} - _ALWAYS_THERE
        if not topics:
            return True
        if time.monotonic() > deadline:
            print(f"worker: endpoints left in the graph after the run: {sorted(topics)}", file=sys.stderr)
            return False
        time.sleep(0.005)  # (each look at the graph costs about 0.1 ms of CPU)
    return False


_Serving = tuple[Callable[[], Any], _Requests, str, Callable[..., Any], Callable[..., int]]


def _one_run(ctx: _Serving, req: dict[str, Any], first: bool) -> int:
    global NODE_ARGS
    factory, requests, prog, build_node, spin_node = ctx
    NODE_ARGS = list(req.get("args") or [])
    try:
        built = build_node(factory, prog)
    finally:
        NODE_ARGS = None
    if built is None:
        return 2
    node, executor = built
    with requests.lock:
        requests.wake = executor.wake
    try:
        return spin_node(node, executor, requests.stop, prog, freeze=first)
    finally:
        with requests.lock:
            requests.wake = None
        executor.shutdown(timeout_sec=0.0)
        node.destroy_node()


def _refusal(req: dict[str, Any]) -> str | None:
    """Why a run request cannot be run (its node arguments or its log path), or None."""
    args, log = req.get("args") or [], req.get("log")
    if not isinstance(args, list) or not all(isinstance(a, str) for a in args):
        return f"args={excerpt(args)}: expected a list of strings (--ros-args ...)"
    for flag, value in zip(args, args[1:], strict=False):
        if flag == "--params-file" and not os.path.isfile(value):
            what = "a directory" if os.path.isdir(value) else "not found"
            return f"params file {value!r} is {what}: expected a YAML parameter file"
    if log is not None:
        if not isinstance(log, str):
            return f"log={excerpt(log)}: expected a file path"
        try:
            with open(log, "a"):
                pass
        except OSError as exc:
            return f"log file {log!r} cannot be written: {exc.strerror}"
    return None


def _answer(reply: Any, message: dict[str, Any]) -> None:
    reply.write(json.dumps(message) + "\n")
    reply.flush()


def serve(
    factory: Callable[[], Any],
    stop: dict[str, bool],
    prog: str,
    build_node: Callable[..., Any],
    spin_node: Callable[..., int],
) -> int:
    """The worker loop (see the module docstring), building each run's node with
    ``build_node(factory, prog)`` and spinning it with ``spin_node`` (those of
    :mod:`planar_quad_common.node`); returns the process's exit code."""
    import rclpy

    reply = os.fdopen(os.dup(1), "w", buffering=1)
    own_log = os.dup(2)
    os.dup2(2, 1)  # a stray print goes to the log, never into the replies
    probe = rclpy.create_node(
        f"worker_probe_{os.getpid()}", enable_rosout=False, start_parameter_services=False
    )
    requests = _Requests(stop)
    runs = 0
    try:
        while (req := requests.next()) is not None:
            requests.begin(req.get("id"))
            sys.stdout.flush()
            sys.stderr.flush()
            refused = _refusal(req)
            if refused is not None:  # answered as a node that refused its start-up values
                _say(f"run {excerpt(req.get('id'))} refused: {refused}")
                _answer(reply, {"id": req.get("id"), "event": "done", "exit_code": 2, "error": refused})
                quiet = _wait_quiet(probe, QUIET_TIMEOUT, stop)
            else:
                with open(req.get("log") or os.devnull, "a") as log:
                    os.dup2(log.fileno(), 1)
                    os.dup2(log.fileno(), 2)
                    try:
                        code = _one_run(
                            (factory, requests, prog, build_node, spin_node), req, first=runs == 0
                        )
                        runs += 1
                        _answer(reply, {"id": req.get("id"), "event": "done", "exit_code": code})
                        quiet = _wait_quiet(probe, QUIET_TIMEOUT, stop)
                    finally:
                        sys.stdout.flush()
                        sys.stderr.flush()
                        os.dup2(own_log, 1)
                        os.dup2(own_log, 2)
            _answer(
                reply, {"id": req.get("id"), "event": "quiet", "quiet": quiet, "peak_rss_mb": _peak_rss_mb()}
            )
        return 0
    finally:
        probe.destroy_node()
