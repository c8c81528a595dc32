"""Recording the graph: nothing lost, crash-safe, and replayable through a suppressor."""

import os
import re
import signal
import subprocess
import time

import numpy as np
import pytest

from analyzer_node.bag import read_messages, read_metadata, recover_bag
from planar_quad_common import protocol
from planar_quad_eval.graph.launcher import ros2_executable
from planar_quad_eval.graph.run import run_graph
from planar_quad_eval.graph.spec import GraphRunSpec
from planar_quad_msgs.msg import RotorCommand

pytestmark = pytest.mark.graph

SUPPRESSOR = {"beta": 0.85, "mode": "command", "noise_kind": "white", "noise_std": 0.1, "seed": 2}
STREAMS = ["/quad/state", "/quad/cmd_raw", "/quad/cmd", "/quad/suppressor/status"]


def test_48_episodes_x_80_steps_recorded_without_loss(tmp_path):
    spec = GraphRunSpec(
        "heavy_payload", seed=2, n_episodes=48, horizon=80, suppressor=SUPPRESSOR, condition="filtered"
    )
    result = run_graph(spec, tmp_path, timeout=300)
    assert result.ok, result.exit_codes
    rec = result.record()
    missing = rec.missing_steps(list(range(48)), 80)
    assert missing == {"state": [], "/quad/cmd_raw": [], "/quad/cmd": [], "/quad/suppressor/status": []}
    assert not rec.duplicates  # every (episode, step) exactly once on every stream
    assert sorted(rec.episodes) == list(range(48))
    meta = read_metadata(result.bag)
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    assert counts["/quad/cmd"] >= 48 * 80  # plus the start-up handshake answers
    assert counts["/quad/episode"] == 96


def test_a_recorder_stalled_mid_run_still_records_every_step(tmp_path):
    """A recorder stopped for 0.3 s early in a short run (SIGSTOP, as a starved process on a busy
    machine; loaded suite runs lost 24-47 steps at random). Its shared-memory port overflowed,
    and what it missed came back only if the writer still held it (100 samples: 55-220 steps lost
    for good) and a heartbeat asked for it before the bag closed (Fast DDS's 3 s: every later
    command of the run lost). Writers keep WRITER_DEPTH samples and heartbeat every 50 ms."""
    import threading

    log = tmp_path / "logs" / "quad_sim.log"
    stall: dict[str, float] = {}

    def stall_recorder(nodes: dict, domain: int) -> None:
        def run() -> None:
            deadline = time.monotonic() + 60
            started = lambda: log.exists() and "handshake answered" in log.read_text()  # noqa: E731
            while time.monotonic() < deadline and not started():
                time.sleep(0.002)
            time.sleep(0.1)
            pid = nodes["recorder"].pid
            os.killpg(pid, signal.SIGSTOP)
            stall["t_stop"] = time.time()
            time.sleep(0.3)
            os.killpg(pid, signal.SIGCONT)

        threading.Thread(target=run, daemon=True).start()

    spec = GraphRunSpec(
        "heavy_payload", seed=2, n_episodes=10, horizon=80, suppressor=SUPPRESSOR, condition="filtered"
    )
    result = run_graph(spec, tmp_path, timeout=300, on_started=stall_recorder)
    assert result.ok, result.exit_codes
    done = re.search(r"\[INFO\] \[(\d+\.\d+)\] \[quad_sim\]: run done", result.logs["quad_sim"])
    assert "t_stop" in stall and done and stall["t_stop"] < float(done.group(1)), "the stall missed the run"
    rec = result.record()
    missing = rec.missing_steps(list(range(10)), 80)
    assert missing == {t if t != "/quad/state" else "state": [] for t in STREAMS}, {
        t: (len(v), v[:1]) for t, v in missing.items()
    }
    assert not rec.duplicates


def test_sigkill_of_the_recorder_loses_at_most_the_pending_chunk(graph, tmp_path):
    common = {
        "stop_on_run_end": True,
        "topics": ["/quad/state", "/quad/cmd", "/quad/episode"],
        "expected_publishers": ["/quad/state=1", "/quad/cmd=1", "/quad/episode=1"],
    }
    victim, witness = (
        graph.start(
            "analyzer_node",
            "recorder",
            name,
            params={**common, "output": str(tmp_path / out)},
            remaps={"recorder/ready": f"{name}/ready", "__node": name},
        )
        for name, out in (("victim", "a"), ("witness", "b"))
    )
    graph.start("policy_node", "policy", "policy", remaps={"quad/cmd_raw": "quad/cmd"})
    sim = graph.start(
        "quad_sim",
        "sim",
        "sim",
        params={
            "n_episodes": 96,
            "horizon": 80,
            "wait_for_subscribers": 3,
            "wait_for_ready": ["victim/ready", "witness/ready"],
        },
    )
    deadline = time.monotonic() + 60
    while "handshake answered" not in sim.log():
        assert time.monotonic() < deadline and sim.proc.poll() is None, sim.log()
        time.sleep(0.05)
    while (
        not list((tmp_path / "a").glob("*.mcap"))
        or next((tmp_path / "a").glob("*.mcap")).stat().st_size < 1_000_000
    ):
        assert time.monotonic() < deadline + 60 and sim.proc.poll() is None, "run ended before the kill point"
        time.sleep(0.02)  # kill mid-run (of ~15k messages), once ~7500 are on disk, whatever the load
    t_kill = time.time_ns()
    os.killpg(victim.pid, signal.SIGKILL)
    victim.proc.wait(timeout=10)
    assert sim.wait(120) == 0 and witness.wait(30) == 0
    assert not (tmp_path / "a" / "metadata.yaml").exists()
    res = recover_bag(tmp_path / "a", tmp_path / "a_recovered")
    # "Written before the kill": what the witness had received 0.25 s before it. The victim
    # had written those too (its callback lag under load was seen at ~50 ms), so anything
    # missing from them was lost on disk, not still queued in DDS.
    times = [t for _, t, _ in read_messages(tmp_path / "b")]
    written = sum(1 for t in times if t <= t_kill - 250_000_000)
    assert written > 3000, written  # the kill happened mid-run, with thousands of messages recorded
    assert res["recovered"] >= 0.99 * written, (res, written)
    # Nothing from after the kill: the victim stamps each message when it receives it.
    assert max(t for _, t, _ in read_messages(tmp_path / "a_recovered")) <= t_kill


def test_replayed_raw_commands_through_a_suppressor_reproduce_the_applied_commands(tmp_path, graph, probe):
    spec = GraphRunSpec(
        scenario="agile_pitch", seed=2, n_episodes=4, horizon=80, suppressor=SUPPRESSOR, condition="filtered"
    )
    result = run_graph(spec, tmp_path / "rec", timeout=120)
    assert result.ok
    recorded = result.record()
    sup = graph.start("suppressor_node", "suppressor", "suppressor", params=SUPPRESSOR)
    got = probe.collect(RotorCommand, "/quad/cmd")
    from planar_quad_msgs.msg import SuppressorStatus

    status = probe.collect(SuppressorStatus, "/quad/suppressor/status")
    assert probe.spin_until(lambda: probe.node.count_publishers("/quad/cmd") >= 1, 20)
    replay = subprocess.Popen(
        [
            ros2_executable(),
            "run",
            "analyzer_node",
            "replay",
            str(result.bag),
            "--topics",
            "/quad/episode",
            "/quad/cmd_raw",
            "--pace-by",
            "/quad/cmd",
        ],
        env=graph.env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        assert probe.spin_until(lambda: replay.poll() is not None, 120), "replay did not finish"
        probe.spin_for(0.3)
    finally:
        if replay.poll() is None:
            os.killpg(replay.pid, signal.SIGKILL)
    out = replay.stdout.read()
    assert replay.returncode == 0, out
    answers = [s for s in status if not s.watchdog_active]  # the suppressor's answer to each raw command
    replayed = {(s.episode, s.step): np.asarray(s.u_app) for s in answers}
    assert len(replayed) == len(answers) == 4 * 80, (len(answers), sup.log()[-1500:], out[-300:])
    assert [(m.episode, m.step) for m in got[: len(answers)]] == [(s.episode, s.step) for s in answers]
    assert not recorded.duplicates, recorded.duplicates
    for key, u in recorded.commands["/quad/cmd"].items():
        assert np.array_equal(replayed[key], u), key


def _recorder_of_commands(graph, probe, tmp_path, **params):
    """A recorder of /quad/cmd expecting one publisher, its latched ready flags as they come, and
    a command writer like the graph's (1000 samples kept for re-sending)."""
    from std_msgs.msg import Bool

    from planar_quad_common.qos import LATCHED_QOS, STREAM_WRITER_QOS

    rec = graph.start(
        "analyzer_node",
        "recorder",
        "recorder",
        params={
            "output": str(tmp_path / "bag"),
            "topics": ["/quad/cmd"],
            "expected_publishers": ["/quad/cmd=1"],
            **params,
        },
    )
    ready = probe.collect(Bool, "/recorder/ready", LATCHED_QOS)
    return rec, ready, probe.publisher(RotorCommand, "/quad/cmd", STREAM_WRITER_QOS)


def test_sigint_of_the_recorder_finishes_a_valid_bag_with_everything_received(graph, probe, tmp_path):
    from rclpy.duration import Duration

    # The writer matched both ways. Every 250 commands, until the recorder's reader has them all
    # (acknowledged: in its queue of 1000), so a recorder starved of CPU falls behind, never
    # loses any. A 100-sample writer flooding it lost 597 of 3000 once (the suite in two workers).
    rec, ready, pub = _recorder_of_commands(graph, probe, tmp_path)
    assert probe.spin_until(lambda: any(m.data for m in ready), 30), rec.log()
    assert probe.wait_matched(pub), rec.log()
    for k in range(3000):
        msg = RotorCommand(episode=0, step=k)
        msg.u = [float(k), -float(k)]
        pub.publish(msg)
        if k % 250 == 249:
            assert pub.wait_for_all_acked(Duration(seconds=30)), (k, rec.log())
    os.killpg(rec.pid, signal.SIGINT)
    assert rec.proc.wait(timeout=30) == 0, rec.log()
    meta = read_metadata(tmp_path / "bag")
    assert meta["message_count"] == 3000
    msgs = [m for _, _, m in read_messages(tmp_path / "bag")]
    assert sorted(int(m.step) for m in msgs) == list(range(3000))
    assert all(m.u[0] == m.step for m in msgs)


def test_the_recorder_is_ready_only_once_every_awaited_topic_delivered_a_message(graph, probe, tmp_path):
    """expected_messages: a publisher matched on the recorder's side is not enough (its writer may
    not have matched the recorder yet: a worker's first run lost its first 10 commands that way);
    ready reads true once a message on the topic arrived."""
    rec, ready, pub = _recorder_of_commands(
        graph, probe, tmp_path, expected_messages=["/quad/cmd"], stop_on_run_end=False
    )
    assert probe.wait_matched(pub), rec.log()
    assert probe.spin_until(lambda: bool(ready), 30), rec.log()  # its latched false
    # matched both ways and checked every 10 ms: a second here is 100 checks that must say no
    probe.spin_until(lambda: any(m.data for m in ready), 1.0)
    assert not any(m.data for m in ready), rec.log()
    pub.publish(RotorCommand(episode=protocol.HANDSHAKE_EPISODE, step=0))
    assert probe.spin_until(lambda: any(m.data for m in ready), 30), rec.log()
    os.killpg(rec.pid, signal.SIGINT)
    assert rec.proc.wait(timeout=30) == 0, rec.log()


def test_a_bag_for_humble_has_its_metadata_version_and_reads_back_the_same(tmp_path):
    """metadata_version:=5, Humble's: the QoS one string of numeric policies (Humble's yaml-cpp
    stopped at the version-9 list with "bad conversion"); rosbags and the analysis read it."""
    from analyzer_node.graph_bags.records import load_run

    spec = GraphRunSpec(
        "nominal_hover", seed=1, n_episodes=2, horizon=10, recorder_params={"metadata_version": 5}
    )
    result = run_graph(spec, tmp_path, timeout=120)
    assert result.ok, result.exit_codes
    meta = read_metadata(result.bag)
    qos = meta["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"]
    assert meta["version"] == 5 and isinstance(qos, str) and "reliability: 1" in qos, (meta["version"], qos)
    run = load_run(result.bag)
    assert [run.episodes[e]["status"] for e in (0, 1)] == ["completed", "completed"]


def test_the_bag_carries_the_publishers_offered_qos_for_ros2_bag_play(tmp_path):
    from analyzer_node.foreign.read import AnyBag

    spec = GraphRunSpec(
        "nominal_hover", seed=1, n_episodes=2, horizon=20, suppressor=SUPPRESSOR, condition="filtered"
    )
    result = run_graph(spec, tmp_path, timeout=120)
    assert result.ok, result.exit_codes
    meta = read_metadata(result.bag)
    qos = {
        t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
        for t in meta["topics_with_message_count"]
    }
    assert meta["version"] == 9 and all(isinstance(q, list) and q for q in qos.values()), qos
    state = qos["/quad/state"][0]
    # what discovery tells of a remote writer (as `ros2 bag record` records it): history and depth
    # are not announced, so they read unknown and 0
    assert (state["reliability"], state["durability"], state["liveliness"]) == (
        "reliable",
        "volatile",
        "automatic",
    )
    assert qos["/quad/episode"][0]["durability"] == "transient_local"  # a late player still gets it
    assert state["deadline"] == {"sec": 2147483647, "nsec": 4294967295}
    # the same profiles read back by the any-bag reader, from the metadata's list form
    assert AnyBag(result.bag).offered_qos["/quad/state"][0]["reliability"] == "reliable"
