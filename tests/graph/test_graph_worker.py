"""Graph workers: run after run on the same node processes, each run equal to a graph started
for it alone, nothing carried from one run into the next."""

import os
import signal

import numpy as np
import pytest
import yaml

from analyzer_node.graph_bags.episodes import iter_episodes
from planar_quad_eval.graph.run import run_graph
from planar_quad_eval.graph.spec import GraphRunSpec
from planar_quad_eval.graph.tasks import reference_check
from planar_quad_eval.graph.worker import GraphWorker

pytestmark = pytest.mark.graph

#: Single-vehicle run: command-mode smoother with white noise (filter state, noise stream and
#: per-vehicle counters in the suppressor; a watchdog; the LQR policy).
VEHICLE = GraphRunSpec(
    scenario="agile_pitch",
    seed=3,
    n_episodes=3,
    horizon=30,
    suppressor={"mode": "command", "beta": 0.15, "noise_kind": "white", "noise_std": 0.1, "seed": 5},
    condition="filtered",
)
#: Fleet run of other seeds, scenario, noise and policy in between: whatever it left behind
#: in a process would show in the next run's bag.
FLEET = GraphRunSpec(
    scenario="heavy_payload",
    seed=7,
    seeds=[7, 8],
    n_episodes=4,
    horizon=25,
    fleet_size=8,
    policy_params={"policy": "torchscript"},
    suppressor={"mode": "injection", "beta": 0.5, "noise_kind": "ou", "noise_std": 0.2},
    condition="filtered",
)


def _episodes(bag):
    return {(ep.run["seed"], ep.episode): ep for ep in iter_episodes(bag)}


def _counts(bag):
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}


def _assert_same_run(a, b):
    """Every episode of bag ``a`` bit for bit in bag ``b``, with the same labels and status."""
    ea, eb = _episodes(a), _episodes(b)
    assert ea.keys() == eb.keys() and ea
    for key, x in ea.items():
        y = eb[key]
        labels = {k: v for k, v in x.run.items() if k != "bag"}
        assert labels == {k: v for k, v in y.run.items() if k != "bag"}
        assert x.status == y.status == "completed"
        assert np.array_equal(x.states, y.states) and np.array_equal(x.u_app, y.u_app)
        assert np.array_equal(x.u_pi, y.u_pi)
    ca, cb = _counts(a), _counts(b)
    assert ca["/quad/episode"] == cb["/quad/episode"]  # no latched info of another run


def test_runs_on_one_worker_equal_graphs_started_for_each_and_carry_nothing_over(tmp_path):
    """Vehicle and fleet runs alternated on one worker: each vehicle run equal, episode by episode,
    to a graph started for it alone; each fleet run equal to the other and to the in-process
    reference bit for bit (as a graph started for it is: tests/graph/test_fleet_graph.py)."""
    fresh = run_graph(VEHICLE, tmp_path / "fresh", timeout=120)
    assert fresh.ok, fresh.problems
    with GraphWorker(tmp_path / "worker") as worker:
        order = ["vehicle", "fleet", "vehicle", "fleet"]
        results = [
            worker.run({"vehicle": VEHICLE, "fleet": FLEET}[n], tmp_path / f"w{i}_{n}")
            for i, n in enumerate(order)
        ]
        assert worker.generation == 1  # one set of processes took every run
        pids = {n.name: n.pid for n in worker._procs.graph.nodes}
    assert all(res.ok for res in results), [res.problems for res in results]
    _assert_same_run(fresh.bag, results[0].bag)
    _assert_same_run(fresh.bag, results[2].bag)
    _assert_same_run(results[1].bag, results[3].bag)
    assert reference_check(FLEET, results[1].bag) == 0.0 == reference_check(FLEET, results[3].bag)
    # a worker's logs: one file per node per run, the run's own lines only
    assert "episodes=3" in results[2].logs["quad_sim"] and "episodes=4" not in results[2].logs["quad_sim"]
    for pid in pids.values():  # and every process of it ended with the worker
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def test_a_run_whose_node_dies_is_reported_and_the_next_run_gets_new_processes(tmp_path):
    spec = GraphRunSpec(n_episodes=3, horizon=80, cmd_timeout=0.5)
    with GraphWorker(tmp_path / "worker") as worker:
        worker.start()
        policy = worker._procs.procs["policy"]
        killer = _kill_when_logged(tmp_path / "b" / "logs" / "quad_sim.log", "handshake answered", policy.pid)
        broken = worker.run(spec, tmp_path / "b")
        killer.join()
        assert not broken.ok
        assert any(p.startswith("policy was killed by SIGKILL") for p in broken.problems), broken.problems
        assert worker._procs is None  # stopped: a killed participant stays in its domain a while
        again = GraphRunSpec(n_episodes=2, horizon=10, suppressor={"beta": 0.5})
        after = worker.run(again, tmp_path / "c")
        assert after.ok, after.problems
        assert worker.generation == 2 and reference_check(again, after.bag) <= 1e-12


def _kill_when_logged(log, text, pid):
    import threading
    import time

    def watch():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if log.exists() and text in log.read_text(errors="replace"):
                os.kill(pid, signal.SIGKILL)
                return
            time.sleep(0.01)

    th = threading.Thread(target=watch, daemon=True)
    th.start()
    return th
