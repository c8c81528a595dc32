"""The test session itself: SIGTERM to a ``-n 2`` session's controller (a CI timeout) ends every
worker through its teardowns, however long they take (bounded), and no node a test started is
left running."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from conftest import exited

pytestmark = pytest.mark.graph

HOLD = """
import os
import time
from pathlib import Path

import pytest


@pytest.fixture
def slow_teardown():
    yield
    time.sleep(16)  # outlasts what xdist gives a worker once its controller ends (5 s + 10 s)


@pytest.mark.parametrize("k", [0, 1])
def test_hold_a_node(graph, slow_teardown, k):
    node = graph.start("suppressor_node", "suppressor", "suppressor", params={"watchdog_timeout": 0.0})
    Path(os.environ["HOLD_DIR"], str(k)).write_text(str(node.pid))
    os.waitpid(node.pid, 0)  # blocked in C, as a worker waiting on its graph: only a signal wakes it
"""


def test_sigterm_to_the_controller_ends_both_workers_nodes(tmp_path):
    tests, held = tmp_path / "tests", tmp_path / "held"
    tests.mkdir()
    held.mkdir()
    (tests / "test_hold.py").write_text(textwrap.dedent(HOLD))
    env = {
        **os.environ,
        "HOLD_DIR": str(held),
        "PYTHONPATH": os.pathsep.join([str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")]),
    }
    argv = [sys.executable, "-m", "pytest", "-p", "conftest", "-p", "no:cacheprovider", "-n", "2"]
    argv += ["--dist", "load", "--rootdir", str(tests), "-q", str(tests)]
    proc = subprocess.Popen(argv, env=env, cwd=tests, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 120  # two workers' start-up and a node each
        while len(list(held.iterdir())) < 2 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.1)
        pids = [int(p.read_text()) for p in held.iterdir()]
        assert len(pids) == 2 and all(not exited(p) for p in pids), proc.poll()
        proc.send_signal(signal.SIGTERM)
        out = proc.communicate(timeout=120)[0].decode()
        left = [p for p in pids if not exited(p)]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        for f in held.iterdir():  # the test's own nodes: never left behind, whatever happened
            text = f.read_text()
            if text and not exited(int(text)):
                os.killpg(int(text), signal.SIGKILL)
    assert "KeyboardInterrupt: signal 15" in out, out[-2000:]
    assert not left, out[-2000:]
