"""Issue 32 item 18: a Ray cluster started as docs/workers.md says (token authentication on, one
host on loopback) runs graph runs through ``--backend ray --address``, and a client whose
settings differ is exit 2 naming what it needs. The cluster is this test's own: its processes
in one session, its temporary folder and token under the test's folders, ended in teardown."""

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from conftest import end_session, pids_naming

pytestmark = pytest.mark.graph


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def cluster(tmp_path):
    """``ray start --head`` the documented way, in its own session; (address, its shell's env)."""
    ray = Path(sys.executable).parent / "ray"
    home = tmp_path / "home"
    home.mkdir()
    temp = Path(tempfile.mkdtemp(prefix="pqray", dir="/tmp"))  # short: Ray's sockets live there
    env = {
        **os.environ,
        "HOME": str(home),  # ~/.ray/auth_token is this test's
        "RAY_AUTH_MODE": "token",
        "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0",
        "RAY_USAGE_STATS_ENABLED": "0",
    }
    env.pop("RAY_ADDRESS", None)
    gen = subprocess.run([str(ray), "get-auth-token", "--generate"], env=env, capture_output=True, text=True)
    assert gen.returncode == 0 and (home / ".ray" / "auth_token").is_file(), gen.stderr
    port = _free_port()
    log = (tmp_path / "ray_start.log").open("w")  # not a pipe: nobody reads it while the test runs
    head = subprocess.Popen(
        [str(ray), "start", "--head", "--port", str(port), "--num-cpus", "2", "--include-dashboard=false",
         "--temp-dir", str(temp), "--block"],
        env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and head.poll() is None:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.5)
        assert head.poll() is None, (tmp_path / "ray_start.log").read_text()
        yield f"127.0.0.1:{port}", env
    finally:
        end_session(head, grace=10)  # SIGINT: ray start --block ends its cluster (it ignores SIGTERM)
        log.close()
        for pid in pids_naming(str(temp)):  # any Ray process of this cluster that left the session
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def test_the_documented_cluster_runs_graph_runs_and_a_client_without_the_token_is_exit_2(cluster, tmp_path):
    address, env = cluster
    cmd = [sys.executable, "-m", "planar_quad_eval.suite", "--quick", "--only", "ci3", "--modes", "injection"]
    cmd += ["--betas", "stated", "--jobs", "1", "--backend", "ray", "--address", address]  # 8 graph runs
    ok = subprocess.run(
        [*cmd, "--out", str(tmp_path / "ok")], env=env, capture_output=True, text=True, timeout=600
    )
    assert ok.returncode == 0, ok.stderr[-3000:]
    rep = json.loads((tmp_path / "ok" / "report.json").read_text())
    runs = rep["ci3"]["runs"]
    assert rep["backend"] == "ray" and len(runs) == 8
    assert all(r["ok"] and r["max_abs_diff_vs_reference"] == 0 for r in runs)
    # the same client without the cluster's authentication setting: refused, named, exit 2
    bare = {k: v for k, v in env.items() if k != "RAY_AUTH_MODE"}
    bare["RAY_NUM_REDIS_GET_RETRIES"] = "2"  # Ray's retries of a refused connection: 2 s, not 20
    refused = subprocess.run([*cmd, "--out", str(tmp_path / "no")], env=bare, capture_output=True, text=True,
                             timeout=300)  # fmt: skip
    assert refused.returncode == 2, refused.stderr[-3000:]
    last = refused.stderr.strip().splitlines()[-1]
    assert (
        last.startswith("run_suite: error: ") and "RAY_AUTH_MODE=token" in last and "docs/workers.md" in last
    )
    assert "this shell has RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0" in last
