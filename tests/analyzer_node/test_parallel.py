"""The analysis on several processes: the same report as on one, and the rules that pick how many."""

import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from conftest import exited
from synthetic import write_fleet_run, write_run

from analyzer_node.bag.mcap_scan import scan_raw
from analyzer_node.graph_bags import parallel
from analyzer_node.graph_bags.analysis import analyze


def _bags(root, n=6):
    """White and filtered fleet bags of three seeds, a single-vehicle bag, and the same labels
    and seed in two bags (kept as repeats), so merging order matters."""
    rng = np.random.default_rng(5)
    bags = []
    for i in range(n):
        slots = [(i // 2, e) for e in range(7)]
        x = rng.normal(size=(len(slots), 13, 6))
        u = rng.normal(size=(len(slots), 12, 2))
        cond, beta = ("white", 1.0) if i % 2 == 0 else ("filtered", 0.4)
        bag = root / f"fleet{i}"
        aborted = {4: 5} if i == 3 else None
        write_fleet_run(bag, slots, x, u + 0.1, u, batch_size=3, condition=cond, beta=beta, aborted=aborted)
        bags.append(bag)
    x, u = rng.normal(size=(4, 13, 6)), rng.normal(size=(4, 12, 2))
    write_run(root / "single", x, u, u, seed=0)
    return [*bags, root / "single"]


_COMPARE = """
import json, sys
from analyzer_node.graph_bags import parallel
from analyzer_node.graph_bags.analysis import analyze
from analyzer_node.reporting.jsonio import to_jsonable
bags = sys.argv[1:]
assert parallel.effective_jobs(2, len(bags)) == 2, "a fresh process with two cores forks"
print(json.dumps([to_jsonable(analyze(bags, n_boot=300, jobs=j)) for j in (1, 2)]))
"""


def test_a_parallel_analysis_gives_the_serial_report_value_for_value(tmp_path):
    if parallel.default_jobs() < 2:
        pytest.skip("one core: the analysis never forks")
    bags = _bags(tmp_path)
    # a fresh process: no other thread, so it does fork (this one may run a test's ROS threads)
    out = subprocess.run(
        [sys.executable, "-c", _COMPARE, *map(str, bags)], capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr
    serial, two = json.loads(out.stdout)
    assert two == serial
    assert serial["reductions"] and any("also in another bag" in b["error"] for b in serial["bags"])


def test_an_undecodable_record_costs_its_bag_the_rest_not_the_analysis(tmp_path):
    bags = _bags(tmp_path, n=2)
    mcap = next((tmp_path / "fleet1").glob("*.mcap"))
    records = [raw for topic, _, _, _, raw in scan_raw(tmp_path / "fleet1") if topic == "/quad/fleet/state"]
    data = bytearray(mcap.read_bytes())
    at = data.find(bytes(records[len(records) // 2]))  # a state in the middle of the run
    data[at + 1] = 7  # its CDR encapsulation is now unknown
    mcap.write_bytes(bytes(data))
    out = analyze(bags, n_boot=50, jobs=2)
    rec = {b.bag: b for b in out.bags}
    assert "undecodable record" in rec[str(tmp_path / "fleet1")].error
    assert rec[str(tmp_path / "fleet0")].episodes == 7 and not rec[str(tmp_path / "fleet0")].error


def test_how_many_workers(monkeypatch):
    monkeypatch.setattr(parallel, "default_jobs", lambda: 4)
    monkeypatch.setattr(parallel.threading, "active_count", lambda: 1)
    assert parallel.effective_jobs(None, 1) == 1  # one bag: this process
    assert parallel.effective_jobs(None, 100) == 4
    assert parallel.effective_jobs(None, 3) == 3  # a worker per task at most
    assert parallel.effective_jobs(8, 100) == 8
    assert parallel.effective_jobs(1, 100) == 1
    for bad in (0, -2, 1.5, True, "2"):
        with pytest.raises(ValueError, match="expected a positive integer or None"):
            parallel.effective_jobs(bad, 10)


def test_no_fork_while_another_thread_runs():
    stop = threading.Event()
    t = threading.Thread(target=stop.wait, daemon=True)
    t.start()
    try:
        assert parallel.effective_jobs(2, 10) == 1
        with parallel.mapper(2, 10) as pmap:
            assert list(pmap(abs, [-1, -2])) == [1, 2]
    finally:
        stop.set()
        t.join()


_INTERRUPTED = """
import os, signal, sys, time
from pathlib import Path
# Ctrl-C as in a terminal: a shell that ran this session in the background left SIGINT ignored
signal.signal(signal.SIGINT, signal.default_int_handler)
import analyzer_node.graph_bags.analysis as A
real, ready = A._scan_bag, Path(sys.argv[1])
def slow(bag):  # each worker says it runs, then reads for at least half a second
    with open(ready, "a") as f:
        f.write(f"{os.getpid()}\\n")
    time.sleep(0.5)
    return real(bag)
A._scan_bag = slow
from analyzer_node.analyze_cli import main
sys.exit(main(sys.argv[2:]))
"""


def test_ctrl_c_ends_a_parallel_analysis_with_one_message_and_no_worker_left(tmp_path):
    if parallel.default_jobs() < 2:
        pytest.skip("one core: the analysis never forks")
    bags, ready, out_dir = _bags(tmp_path), tmp_path / "ready", tmp_path / "out"
    cmd = [sys.executable, "-c", _INTERRUPTED, str(ready), *map(str, bags), "--out", str(out_dir)]
    p = subprocess.Popen(  # a session of its own: Ctrl-C reaches the whole group, as a terminal's does
        [*cmd, "--jobs", "2", "--no-figures"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 120  # the import of the analysis takes ~2 s here
        while not (ready.exists() and ready.read_text().strip()):
            assert p.poll() is None, p.communicate()
            assert time.monotonic() < deadline, "no worker started"
            time.sleep(0.05)
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=60)  # running tasks end (0.5 s each), the rest is cancelled
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == 130, err
    assert "analyze: interrupted; no report written" in err and "Traceback" not in err
    assert not (out_dir / "report.json").exists()
    workers = {int(line) for line in ready.read_text().split()}
    assert workers and all(exited(pid) for pid in workers)
