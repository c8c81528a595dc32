"""run_suite's arguments as a hostile user gives them (docs/RELIABILITY.md, round 3, item 11):
a clear error and exit 2, never a traceback; Ctrl-C ends it with one line and exit 130."""

import os
import signal
import subprocess
import sys
import time

import pytest

from planar_quad_eval.suite import main


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--out", "{file}"], "is a file, not a folder"),
        (["--out", "{file}/sub"], "cannot be made or written: Not a directory"),
        (["--out", "/proc/planar_quad_nope"], "cannot be made or written"),
        (["--seed", "-1"], "argument --seed: '-1': expected an integer in [0, 4294967295]"),
        (["--seed", str(2**70)], f"argument --seed: '{2**70}': expected an integer in [0, 4294967295]"),
    ],
)
def test_bad_arguments_are_refused_by_name(tmp_path, capsys, args, message):
    afile = tmp_path / "afile"
    afile.write_text("")
    argv = [a.format(file=afile) for a in args]
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "out")]
    try:
        code = main(["--only", "ci1", *argv])
    except SystemExit as exc:  # argparse
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and message in err and "Traceback" not in err, err


def test_an_unreachable_ray_cluster_is_an_error_at_once(tmp_path, capsys):
    """Tried: --address 127.0.0.1:1 retried for minutes without a word."""
    t0 = time.monotonic()
    code = main(
        ["--only", "ci3", "--quick", "--backend", "ray", "--address", "127.0.0.1:1", "--out", str(tmp_path)]
    )
    err = capsys.readouterr().err
    assert code == 2 and "no Ray cluster answers at '127.0.0.1:1' (Connection refused)" in err, err
    assert time.monotonic() - t0 < 60  # a refusal, not ray.init's retries (bounded generously)


def test_ctrl_c_ends_the_suite_with_one_line_and_exit_130(tmp_path):
    out = tmp_path / "suite"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
            "from planar_quad_eval.suite import main; sys.exit(main(sys.argv[1:]))",
            "--only",
            "ci1",
            "ci2",
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 120
        while (
            not (out.exists() and any(out.iterdir())) and time.monotonic() < deadline and proc.poll() is None
        ):
            time.sleep(0.05)  # until the suite has begun writing (its first figure or table)
        assert proc.poll() is None, "the suite ended before it could be interrupted"
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
    assert proc.returncode == 130 and "run_suite: interrupted; no report written" in err, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
