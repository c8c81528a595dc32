"""Recorder, analyze and replay: the defects found by trying to break them (docs/RELIABILITY.md)."""

import json
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from conftest import run_refused
from synthetic import write_run

from analyzer_node.bag import CONFIG_KEY


def _cli(module: str, *args, **kw):
    return subprocess.run(
        [sys.executable, "-m", module, *map(str, args)], capture_output=True, text=True, timeout=120, **kw
    )


def _bag(path, episodes=3, horizon=5, config: str | None = None):
    rng = np.random.default_rng(1)
    write_run(
        path,
        rng.normal(size=(episodes, horizon + 1, 6)),
        rng.normal(size=(episodes, horizon, 2)),
        rng.normal(size=(episodes, horizon, 2)),
    )
    if config is not None:
        meta_file = path / "metadata.yaml"
        meta = yaml.safe_load(meta_file.read_text())
        meta["rosbag2_bagfile_information"]["custom_data"] = {CONFIG_KEY: config}
        meta_file.write_text(yaml.safe_dump(meta))
    return path


@pytest.mark.graph
@pytest.mark.parametrize(
    ("param", "expected"),
    [
        ("metadata_json:='[1]'", "metadata_json='[1]' refused: expected a JSON object, got an array"),
        ("output:={file}/bag", "/bag': Not a directory: "),  # issue 32 item 21: it said "File exists"
        ("output:=/proc/planar_quad_bag", "cannot create bag '/proc/planar_quad_bag'"),
    ],
)
def test_the_recorder_refuses_what_it_cannot_write_by_name(graph, tmp_path, param, expected):
    """metadata_json '[1]' was accepted although the check says "a JSON object"; an output under a
    file or an unwritable path ended in a FileExistsError/FileNotFoundError traceback."""
    (tmp_path / "file").write_text("x")
    args = ["-p", param.format(file=tmp_path / "file")]
    if not param.startswith("output"):
        args += ["-p", f"output:={tmp_path / 'bag'}"]
    out = run_refused(graph, "analyzer_node", "recorder", *args)
    assert out.returncode == 2 and expected in out.stderr and "Traceback" not in out.stderr, out.stderr


def test_one_bag_with_a_bad_configuration_does_not_sink_the_analysis(tmp_path):
    """analyze good_bag that_bag raised AttributeError and wrote no report for either."""
    _bag(tmp_path / "good")
    _bag(tmp_path / "that", config="[1]")
    out = _cli(
        "analyzer_node.analyze_cli",
        tmp_path / "good",
        tmp_path / "that",
        "--out",
        tmp_path / "r",
        "--bootstrap",
        "20",
        "--no-figures",
    )
    assert "Traceback" not in out.stderr, out.stderr
    rep = json.loads((tmp_path / "r" / "report.json").read_text())
    errors = {b["bag"]: b["error"] for b in rep["bags"]}
    assert "is not a JSON object" in errors[str(tmp_path / "that")] and not errors[str(tmp_path / "good")]
    assert sum(g["n_episodes"] for g in rep["groups"]) == 6  # both bags' episodes are analysed


def test_a_bag_without_episodes_is_an_error_not_a_report_of_nothing(tmp_path):
    """analyze of a replay bag (commands only) said "0 episodes" with exit code 0."""
    _bag(tmp_path / "b")
    from synthetic import MSG_DIR

    from analyzer_node.bag import BagWriter, load_msgdefs, scan_raw

    cmd_only = BagWriter(
        tmp_path / "replayed",
        {"/quad/cmd": "planar_quad_msgs/msg/RotorCommand"},
        load_msgdefs([MSG_DIR], "planar_quad_msgs"),
    )
    for rec in scan_raw(tmp_path / "b"):
        if rec.topic == "/quad/cmd":
            cmd_only.write("/quad/cmd", rec.log_time, rec.data)
    cmd_only.close()
    out = _cli("analyzer_node.analyze_cli", tmp_path / "replayed", "--out", tmp_path / "r", "--no-figures")
    assert out.returncode == 1 and "no complete episode in 1 bag(s)" in out.stderr, out.stderr


def _replay(graph, *args, **kw):
    from planar_quad_eval.graph.launcher import ros2_executable

    return subprocess.Popen(
        [ros2_executable(), "run", "analyzer_node", "replay", *map(str, args)],
        env=graph.env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        **kw,
    )


@pytest.mark.graph
def test_replay_of_a_damaged_bag_says_so_and_fails(graph, tmp_path):
    """A garbage .mcap printed "replay: 0 messages" with exit code 0; a truncated bag replayed
    half of itself with exit code 0 and no warning."""
    bag = _bag(tmp_path / "b", episodes=20, horizon=40)
    shutil.copytree(bag, tmp_path / "garbage")
    for f in (tmp_path / "garbage").glob("*.mcap"):
        f.write_bytes(b"\x89MCAP0\r\n" + b"garbage" * 10)
    shutil.copytree(bag, tmp_path / "cut")
    for f in (tmp_path / "cut").glob("*.mcap"):
        f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    for name in ("garbage", "cut"):
        p = _replay(graph, tmp_path / name, "--fast", "--wait-for-subscribers", "0", "--topics", "/quad/cmd")
        _, err = p.communicate(timeout=120)
        assert p.returncode == 1 and f"{tmp_path / name} is damaged" in err, (name, err)


@pytest.mark.graph
def test_replay_interrupted_by_ctrl_c_says_how_far_it_got(graph, probe, tmp_path):
    """Ctrl-C ended replay with an ExternalShutdownException traceback."""
    from planar_quad_msgs.msg import RotorCommand

    bag = _bag(tmp_path / "b", episodes=5, horizon=20)
    got = probe.collect(RotorCommand, "/quad/cmd")
    p = _replay(graph, bag, "--rate", "1e-9", "--topics", "/quad/cmd")  # 1 s per recorded ns
    # the first message is out: replay is running, a second per message (the bag is stamped in ns)
    assert probe.spin_until(lambda: len(got) >= 1, 60), p.stderr
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=30)
    assert p.returncode == 130 and "replay: interrupted after 1 messages" in err and "Traceback" not in err, (
        err
    )


def test_ctrl_c_between_a_publish_and_its_count_waits_for_the_count():
    """Loaded, Ctrl-C landed after a message went out and before it was counted: "interrupted
    after 0 messages" while the subscriber had 1."""
    import os

    from analyzer_node.nodes.replay import DeferredInterrupts

    interrupts, sent = DeferredInterrupts(), 0
    try:
        with pytest.raises(KeyboardInterrupt):
            with interrupts.deferred():
                os.kill(os.getpid(), signal.SIGINT)  # delivered here, mid-"publish"
                time.sleep(0.05)
                sent += 1
        assert sent == 1
        with pytest.raises(KeyboardInterrupt):  # outside a publish it interrupts at once
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)
    finally:
        interrupts.restore()


def test_two_bags_of_the_same_labels_and_seed_keep_every_episode(tmp_path):
    """Two bags with the same labels and seed overwrote each other's episodes (58 reported, not 116)."""
    _bag(tmp_path / "a", episodes=4)
    shutil.copytree(tmp_path / "a", tmp_path / "b")
    from analyzer_node.graph_bags.analysis import analyze

    rep = analyze([tmp_path / "a", tmp_path / "b"], n_boot=20)
    (group,) = rep.groups
    assert group.n_episodes == 8 and group.bags == [str(tmp_path / "a"), str(tmp_path / "b")]
    assert "episodes [0, 1, 2, 3] of the same labels and seed are also in another bag" in rep.bags[1].error


@pytest.mark.parametrize("generic", [False, True])
def test_analyze_refuses_an_unwritable_output_before_the_analysis(tmp_path, capsys, monkeypatch, generic):
    """Issue 32 item 14: the output folder was made after the whole analysis (a traceback then)."""
    from analyzer_node import analyze_cli as report

    _bag(tmp_path / "good")
    monkeypatch.setattr(report, "build_report", lambda *a, **k: pytest.fail("the analysis started"))
    extra = ["--state", "/quad/state:x", "--command", "/quad/cmd:u"] if generic else []
    with pytest.raises(SystemExit) as exc:
        report.main([str(tmp_path / "good"), "--out", "/proc/planar_quad_analysis", *extra])
    assert exc.value.code == 2 and "cannot be made or written" in capsys.readouterr().err
