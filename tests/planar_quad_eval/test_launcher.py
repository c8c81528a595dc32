"""Domain leases: only the IDs safe on Linux, and a clear error when none is free."""

import pytest

from planar_quad_eval.graph.launcher import SAFE_DOMAINS, NoFreeDomain, domain_lease


def test_only_safe_domain_ids_are_leased():
    assert set(SAFE_DOMAINS) == set(range(1, 102)) | set(range(215, 233))
    seen = set()
    for _ in range(40):
        with domain_lease() as d:
            seen.add(d)
    assert seen <= set(SAFE_DOMAINS) and not seen & set(range(102, 215))


def test_no_free_domain_says_so():
    with domain_lease() as d, pytest.raises(NoFreeDomain, match=r"no free ROS_DOMAIN_ID: all 1 safe domains"):
        with domain_lease((d,)):
            pass


@pytest.mark.graph
def test_a_sigkilled_node_leaves_no_shared_memory_segment_behind(tmp_path):
    """The SIGKILL tests left Fast DDS segments in /dev/shm, one pair per killed participant."""
    import os
    import signal
    import time

    from planar_quad_eval.graph.launcher import Graph
    from planar_quad_eval.graph.shm import stale_segments

    t0 = time.time()
    with domain_lease() as domain, Graph(domain, tmp_path) as graph:
        node = graph.start("quad_sim", "sim", "sim", params={"wait_for_subscribers": 5})
        deadline = time.monotonic() + 60
        while "scenario=" not in node.log():  # up: its participant exists
            assert time.monotonic() < deadline and node.proc.poll() is None, node.log()
            time.sleep(0.05)
        time.sleep(1.0)  # older than the removal's minimum age
        os.killpg(node.pid, signal.SIGKILL)
        node.proc.wait(timeout=10)
        left = stale_segments(t0, min_age=0.0)
        assert left, "a SIGKILLed participant leaves its segments (else this test shows nothing)"
    assert not set(stale_segments(t0, min_age=0.0)) & set(left)


def test_graph_processes_write_rcls_logs_beside_their_own(tmp_path, monkeypatch):
    """Every node process wrote an rcl log under ~/.ros/log (900 files after the tests)."""
    from planar_quad_eval.graph.launcher import Graph

    monkeypatch.delenv("ROS_LOG_DIR", raising=False)
    assert Graph(5, tmp_path / "logs").env()["ROS_LOG_DIR"] == str((tmp_path / "logs" / "rcl").resolve())
    monkeypatch.setenv("ROS_LOG_DIR", "/elsewhere")
    assert Graph(5, tmp_path / "logs").env()["ROS_LOG_DIR"] == "/elsewhere"  # the caller's choice
