"""One lockstep (or realtime) run of the node graph, started with ``ros2 run``. No rclpy.

Starts the recorder, the policy, the suppressor (when the spec asks for one) and the simulator
as separate processes in a fresh ``ROS_DOMAIN_ID``, waits for the simulator to finish its
episodes and the recorder to close its bag, and always stops what it started.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from analyzer_node.graph_bags.records import RunRecord
from planar_quad_eval.graph.launcher import Graph, domain_lease, stop_all, wait_all
from planar_quad_eval.graph.spec import GraphRunResult, GraphRunSpec, graph_nodes, problems_of


def _start_nodes(graph: Graph, spec: GraphRunSpec, bag: Path, domain: int) -> tuple[Any, Any, list[Any], Any]:
    """Recorder, policy, suppressor (when asked for) and simulator, in that order."""
    started = [
        graph.start(n.package, n.executable, n.name, n.params, n.remaps)
        for n in graph_nodes(spec, bag, domain)
    ]
    return started[0], started[1], started[2:-1], started[-1]


def run_graph(
    spec: GraphRunSpec,
    out_dir: Path,
    timeout: float = 300.0,
    on_started: Callable[[dict[str, Any], int], None] | None = None,
) -> GraphRunResult:
    """Run the graph for ``spec`` and record it into ``out_dir/bag``. ``on_started(nodes,
    domain)`` is called once every process is started (fault-injection tests use it)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    bag = out_dir / "bag"
    with domain_lease() as domain, Graph(domain, out_dir / "logs") as graph:
        t0 = time.monotonic()
        recorder, policy, others, sim = _start_nodes(graph, spec, bag, domain)
        if on_started is not None:
            on_started({n.name: n for n in graph.nodes}, domain)
        peaks: dict[str, float] = {}
        chain_nodes, events = _supervise(
            graph, sim, recorder, [policy, *others], spec.respawn, timeout, t0, peaks
        )
        codes = {"quad_sim": sim.proc.poll()}
        if codes["quad_sim"] is None:
            events.append({"node": "quad_sim", "event": "timeout", "t": round(time.monotonic() - t0, 3)})
            codes["quad_sim"] = sim.stop()
        # The run is over: the chain has nothing left to answer (and a watchdog's safe commands
        # would only keep the recorder busy). A simulator that finished normally ends the
        # recording itself; otherwise the recorder gets SIGINT now.
        codes.update(stop_all(chain_nodes))
        codes.update(wait_all([recorder], 15.0 if codes["quad_sim"] == 0 else 0.0))
        if codes["recorder"] is None:
            codes["recorder"] = recorder.stop()  # SIGINT: it drains and closes the bag
        wall = time.monotonic() - t0
        logs = {n.name: n.log() for n in graph.nodes}
    result = GraphRunResult(
        bag=bag, exit_codes=codes, wall_s=wall, domain=domain, logs=logs, events=events, peak_rss_mb=peaks
    )
    result.problems = problems_of(result, codes)
    return result


def _peak_rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def _supervise(
    graph: Graph, sim, recorder, chain: list, respawn: int, timeout: float, t0: float, peaks: dict[str, float]
) -> tuple[list, list[dict[str, Any]]]:
    """Wait for the simulator to end; restart chain nodes that die on the way (up to
    ``respawn`` times in all) and note every death; keep each node's peak RSS in ``peaks``.
    Returns the chain and the events."""
    events: list[dict[str, Any]] = []
    dead: set[str] = set()
    restarts = 0
    deadline = time.monotonic() + timeout
    while sim.proc.poll() is None and time.monotonic() < deadline:
        for i, node in enumerate(chain):
            code = node.proc.poll()
            if code is None or node.name in dead:
                continue
            ev = {
                "node": node.name,
                "event": "exited",
                "exit_code": code,
                "t": round(time.monotonic() - t0, 3),
                "restarted": restarts < respawn,
            }
            if ev["restarted"]:
                chain[i] = graph.restart(node)
                restarts += 1
            else:
                dead.add(node.name)
            events.append(ev)
        for node in (sim, recorder, *chain):
            if node.proc.poll() is None and (mb := _peak_rss_mb(node.pid)) is not None:
                peaks[node.name] = max(peaks.get(node.name, 0.0), mb)
        if recorder.proc.poll() not in (None, 0) and "recorder" not in dead:  # 0: it saw the run end
            dead.add("recorder")
            events.append(
                {
                    "node": "recorder",
                    "event": "exited",
                    "exit_code": recorder.proc.returncode,
                    "t": round(time.monotonic() - t0, 3),
                    "restarted": False,
                }
            )
        time.sleep(0.05)
    return chain, events


def compare_with_reference(record: RunRecord, reference: list) -> dict[str, Any]:
    """Largest |state difference| between a recorded run and reference rollouts, plus
    every (episode, step) missing from or duplicated in the recording."""
    max_abs = 0.0
    missing: list[tuple[int, int]] = []
    for ref in reference:
        for k, x in enumerate(ref.states):
            got = record.states.get((ref.episode, k))
            if got is None:
                missing.append((ref.episode, k))
            else:
                max_abs = max(max_abs, float(np.max(np.abs(got - x))))
    return {"max_abs_state_diff": max_abs, "missing": missing, "duplicates": dict(record.duplicates)}
