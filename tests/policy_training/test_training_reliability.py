"""Issue 32 items 6, 7, 14 and 20: a policy folder is complete or absent, the training commands
stop every child on Ctrl-C / SIGTERM with one line, and their outputs are checked before the work."""

import json
import os
import signal
import sys
import time
from pathlib import Path

import pytest
from conftest import end_session, pids_naming, session_process

from policy_node.folders import incomplete, staged
from policy_training import train as train_cli
from policy_training import train_methods

PY = [sys.executable, "-m"]


def test_staged_folders_are_swapped_in_whole_or_removed(tmp_path):
    out = tmp_path / "p"
    out.mkdir()
    (out / "eval.json").write_text("old")  # a previous policy's evaluation
    with staged(out) as tmp:
        (tmp / "policy.pt").write_text("new")
    assert sorted(f.name for f in out.iterdir()) == ["policy.pt"]  # replaced whole, not merged
    with pytest.raises(KeyboardInterrupt), staged(out) as tmp:
        (tmp / "half").write_text("x")
        raise KeyboardInterrupt
    assert sorted(f.name for f in out.iterdir()) == ["policy.pt"] and sorted(os.listdir(tmp_path)) == ["p"]


def test_skip_existing_redoes_an_incomplete_folder_and_a_retrain_replaces_it_whole(tmp_path, capsys):
    """A folder with policy.pt but no config.json counted as done; a retrain kept the old eval."""
    import shutil

    from policy_node.folders import trained_root as policy_root

    out = tmp_path / "policies"
    args = ["--out", str(out), "--methods", "ppo", "--seeds", "0", "--timesteps", "600", "--jobs", "1"]
    folder = out / "ppo_s0"
    shutil.copytree(policy_root() / "ppo_s0", folder)  # a trained policy, complete
    assert incomplete(folder) is None
    (folder / "config.json").unlink()
    (folder / "stale.png").write_text("a previous policy's figure")
    assert incomplete(folder) == f"{folder} has no config.json"
    capsys.readouterr()
    assert train_methods.main([*args, "--skip-existing"]) == 0
    assert '"policy": "ppo_s0"' in capsys.readouterr().out
    assert incomplete(folder) is None and not (folder / "stale.png").exists()
    assert json.loads((folder / "config.json").read_text())["timesteps"] == 600  # the new one
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no staging folder left
    assert train_methods.main([*args, "--skip-existing"]) == 0
    assert capsys.readouterr().out == ""  # complete: kept, nothing trained


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_to_train_methods_stops_every_training_it_started(tmp_path, sig, code):
    """SIGINT left the parent and its training running; SIGTERM orphaned the training child."""
    out = tmp_path / "policies"
    cmd = [*PY, "policy_training.train_methods", "--out", str(out), "--methods", "ppo", "--seeds", "0", "1"]
    proc = session_process([*cmd, "--timesteps", "10000000"], dict(os.environ))
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(pids_naming(str(out / ".ppo_s"))) < 2:
            time.sleep(0.2)  # both trainings started (their staging folders on their command lines)
        children = pids_naming(str(out / ".ppo_s"))
        assert len(children) == 2, (children, proc.poll())
        os.kill(proc.pid, sig)  # the parent only, not its group
        _, err = proc.communicate(timeout=60)
    finally:
        end_session(proc)
    assert proc.returncode == code, err
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert lines[-1].startswith(
        f"train_methods: interrupted ({sig.name}); every training it started was stopped"
    )
    assert "Traceback" not in err
    assert all(not Path(f"/proc/{pid}").exists() for pid in children)
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # staging folders removed


def test_ctrl_c_of_train_removes_its_staging_and_says_so_in_one_line(tmp_path):
    out = tmp_path / "one"
    proc = session_process(
        [*PY, "policy_training.train", "--out", str(out), "--timesteps", "10000000", "--quiet"],
        dict(os.environ),
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not list(tmp_path.glob(".one.partial-*/monitor/*.csv")):
            time.sleep(0.2)  # training has begun
        os.kill(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        end_session(proc)
    assert proc.returncode == 130 and err.strip().splitlines()[-1] == (
        f"train: interrupted (SIGINT); nothing written to {out}"
    ), err
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--seed", "-1"], "--seed -1: expected an integer in [0, 4294967295]"),
        (["--seed", str(2**40)], f"--seed {2**40}: expected an integer in [0, 4294967295]"),
        (["--out", "FILE"], "is a file, not a folder"),
        (["--out", "FILE/sub"], "FILE' is a file, not a folder"),
        (["--out", "/proc/planar_quad_train"], "cannot be made or written"),
        (["--out", "FULL"], "exists and is not empty (--replace replaces it whole)"),
    ],
)
def test_train_refuses_bad_seeds_and_outputs_before_training(tmp_path, capsys, argv, expected):
    (tmp_path / "FILE").write_text("x")
    (tmp_path / "FULL").mkdir()
    (tmp_path / "FULL" / "policy.pt").write_text("x")
    argv = [a.replace("FILE", str(tmp_path / "FILE")).replace("FULL", str(tmp_path / "FULL")) for a in argv]
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "new")]
    with pytest.raises(SystemExit) as exc:
        train_cli.main([*argv, "--timesteps", "1"])
    assert exc.value.code == 2 and expected in capsys.readouterr().err


def test_evaluate_and_train_methods_refuse_before_the_work(tmp_path, capsys):
    from policy_training import evaluate

    (tmp_path / "FILE").write_text("x")
    for argv, expected in (
        (["--episodes", "0", "--out", str(tmp_path / "e")], "--episodes 0: expected at least 1"),
        (["--out", "/proc/planar_quad_eval_out"], "cannot be made or written"),
    ):
        with pytest.raises(SystemExit) as exc:
            evaluate.main(argv)
        assert exc.value.code == 2 and expected in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        train_methods.main(["--out", str(tmp_path / "FILE" / "x")])
    assert exc.value.code == 2 and "cannot be made or written" in capsys.readouterr().err


def test_train_methods_defaults_to_the_folder_the_head_to_head_runs(capsys):
    """Issue 32 item 20: the default --out was a folder of the install tree that nothing reads."""
    from policy_node.folders import trained_root as policy_root

    assert train_methods.trained_root() == policy_root()
    with pytest.raises(SystemExit):
        train_methods.main(["--help"])
    text = "".join(capsys.readouterr().out.split())  # (argparse wraps at spaces and hyphens)
    assert "".join(f"default: the one the head-to-head runs, {policy_root()}".split()) in text
    whole = "several at a time (each training single-threaded and seeded, so a rerun gives the same weights)."
    assert "".join(whole.split()) in text
