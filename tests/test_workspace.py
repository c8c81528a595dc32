"""Workspace tooling: the ros2 stand-in, the example scripts, lint."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest
from conftest import end_session, session_process

from analyzer_node.graph_bags.records import load_run
from planar_quad_eval.graph.launcher import ros2_executable

ROOT = Path(__file__).resolve().parents[1]
WS = ROOT / "ros2_ws"


def _ros2(*args, env=None):
    return subprocess.run([ros2_executable(), *args], capture_output=True, text=True, timeout=60, env=env)


@pytest.mark.skipif(shutil.which("ros2") != str(WS / "bin" / "ros2"), reason="a real ros2 CLI is installed")
def test_ros2_run_stand_in_lookup_and_errors():
    assert _ros2("run", "no_such_pkg", "x").stderr.strip() == "Package 'no_such_pkg' not found"
    missing = _ros2("run", "quad_sim", "no_such_exe")
    assert missing.returncode == 1 and "No executable found" in missing.stderr
    other = _ros2("bag", "info")
    assert other.returncode == 2 and "supports 'ros2 run' only" in other.stderr
    ok = _ros2("run", "quad_sim", "reference", "--episodes", "1", "--horizon", "3")
    assert ok.returncode == 0 and '"completed": 1' in ok.stdout
    # the executable found is the first prefix in AMENT_PREFIX_PATH that has the package
    env = dict(os.environ, AMENT_PREFIX_PATH="/nonexistent:" + os.environ["AMENT_PREFIX_PATH"])
    assert _ros2("run", "quad_sim", "reference", "--episodes", "1", "--horizon", "2", env=env).returncode == 0


@pytest.mark.graph
def test_lockstep_demo_script_with_yaml_parameters(tmp_path):
    """Without ROS_DOMAIN_ID the demo leases a safe domain, as every run does (it used to pick
    one of 100-199, inside the range whose ports fall in the ephemeral range, with no lease):
    while it runs, that domain's lease is held, so domain_lease cannot take it."""
    import fcntl

    from planar_quad_eval.graph.launcher import SAFE_DOMAINS, shell_lease_candidates

    bag = tmp_path / "demo_bag"
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.pop("ROS_DOMAIN_ID", None)
    demo = session_process([str(WS / "examples" / "lockstep_demo.sh"), str(bag), "2"], env)
    try:
        first = demo.stdout.readline()
        assert first.startswith("lockstep demo in ROS_DOMAIN_ID="), first + demo.stderr.read()[-2000:]
        domain = int(first.split("=")[1])
        assert domain in SAFE_DOMAINS
        locks = Path(shell_lease_candidates().split()[0])
        with open(locks / f"{domain}.lock", "w") as fh, pytest.raises(OSError):
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)  # held by the demo
        rest, err = demo.communicate(timeout=120)
    finally:
        end_session(demo)
    assert demo.returncode == 0, err[-3000:]
    assert f"(domain {domain})" in rest
    run = load_run(bag)
    assert [run.episodes[e]["status"] for e in (0, 1)] == ["completed", "completed"]
    missing = run.missing_steps([0, 1], 80)
    assert missing["state"] == [] and missing["/quad/cmd"] == []
    assert not run.duplicates


@pytest.mark.graph
def test_suppressor_drop_in_example_between_two_twist_topics(graph, probe):
    import signal

    import numpy as np
    from geometry_msgs.msg import Twist

    env = dict(graph.env(), IN="/teleop/cmd_vel", OUT="/base/cmd_vel", TYPE="twist", BETA="0.5")
    # the watchdog off (an extra argument after --ros-args): a probe stalled 0.5 s by a busy
    # machine would otherwise get safe commands, which also reset the filter's state
    proc = subprocess.Popen(
        [str(WS / "examples" / "suppressor_drop_in.sh"), "-p", "watchdog_timeout:=0.0"],
        env=env,
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        out = probe.collect(Twist, "/base/cmd_vel")
        pub = probe.publisher(Twist, "/teleop/cmd_vel")
        assert probe.wait_matched(pub, outputs=(out,))
        first = Twist()
        first.angular.z = 2.0
        assert probe.prime(pub, first, out), "no answer from the drop-in suppressor"
        for i in range(2):  # answers to late primes may still come first: count the others
            pub.publish(Twist())
            assert probe.spin_until(lambda i=i: sum(m.angular.z != 2.0 for m in out) > i, 5)
        zs = [m.angular.z for m in out]
        primed = len(zs) - 2
        assert zs[:primed] == [2.0] * primed  # a held input stays where it started
        assert np.allclose(zs[primed:], [1.0, 0.5])
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=10)


def _distro(env: dict) -> subprocess.CompletedProcess:
    """What ros2_ws/distro.sh decides in a shell with ``env``."""
    script = f'source "{WS / "distro.sh"}" && echo "$PQ_MODE $PQ_DISTRO $PQ_VENV $PQ_INSTALL"'
    return subprocess.run(["bash", "-c", script], env=env, capture_output=True, text=True, timeout=30)


def test_the_distro_is_one_setting_with_its_own_venv_and_build_and_a_real_install_wins(tmp_path):
    base = {"PATH": os.environ["PATH"], "HOME": os.environ.get("HOME", "/root")}
    default = _distro(base).stdout.split()
    assert default == ["wheels", "jazzy", str(WS / ".venv-jazzy"), str(WS / "install-jazzy")]
    kilted = _distro({**base, "PLANAR_QUAD_ROS_DISTRO": "kilted"}).stdout.split()
    assert kilted == ["wheels", "kilted", str(WS / ".venv-kilted"), str(WS / "install-kilted")]
    bad = _distro({**base, "PLANAR_QUAD_ROS_DISTRO": "rolling"})
    assert bad.returncode == 2 and "PLANAR_QUAD_ROS_DISTRO=rolling refused: expected jazzy" in bad.stderr
    for path in ("jazzy/", "../distros/jazzy", "./jazzy"):  # issue 32 item 21: paths passed the check
        bad = _distro({**base, "PLANAR_QUAD_ROS_DISTRO": path})
        assert bad.returncode == 2 and f"PLANAR_QUAD_ROS_DISTRO={path} refused" in bad.stderr, path
    # a sourced real install (ROS_DISTRO and a real ros2 on PATH) wins; the stand-in is no install
    fake = tmp_path / "bin"
    fake.mkdir()
    (fake / "ros2").write_text("#!/bin/sh\nexit 0\n")
    (fake / "ros2").chmod(0o755)
    real = {
        **base,
        "ROS_DISTRO": "humble",
        "PLANAR_QUAD_ROS_DISTRO": "kilted",
        "PATH": f"{fake}:{base['PATH']}",
    }
    out = _distro(real)
    assert out.stdout.split()[:2] == ["system", "humble"] and "ROS 2 humble install wins" in out.stderr
    stand_in = {**base, "ROS_DISTRO": "humble", "PATH": f"{WS / 'bin'}:{base['PATH']}"}
    assert _distro(stand_in).stdout.split()[:2] == ["wheels", "jazzy"]


@pytest.mark.graph
def test_the_jazzy_stack_walk_through_smooths_and_analyses_a_twist_stamped_stack(tmp_path):
    """ros2_ws/examples/jazzy_stack_walkthrough.sh: producer -> suppressor -> base, recorded,
    then analyze --state/--command/--raw-command: the suppressor's reduction and the base's
    first-order lag (0.8 per 50 ms tick) measured from the bag."""
    import json

    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.pop("ROS_DOMAIN_ID", None)  # the script leases one
    proc = session_process(
        [str(WS / "examples" / "jazzy_stack_walkthrough.sh"), str(tmp_path / "wt"), "200"], env
    )
    try:
        out, err = proc.communicate(timeout=240)
    finally:
        end_session(proc)
    assert proc.returncode == 0, (out[-2000:], err[-3000:])
    bag = json.loads((tmp_path / "wt" / "report" / "report.json").read_text())["bags"][0]
    assert "error" not in bag and bag["episodes"] >= 2, bag
    assert bag["fields"]["command"]["fields"] == ["twist.linear.x", "twist.angular.z"]
    assert bag["reduction_pct"]["du_rms"] > 30  # beta 0.3 on white jitter
    amp = bag["amplifier"]
    assert amp["r2"] > 0.95 and all(0.7 < amp["a"][i][i] < 0.95 for i in (0, 1)), amp


@pytest.mark.parametrize("script", ["setup.sh", "run_suite.sh"])
def test_help_answers_without_running_the_set_up(tmp_path, script):
    """Issue 32 item 21: ``setup.sh --help`` and ``run_suite.sh --help`` ran the whole set-up first."""
    venv = tmp_path / "venv"  # a set-up would make it
    env = {**os.environ, "PLANAR_QUAD_VENV": str(venv)}
    out = subprocess.run([str(WS / script), "--help"], env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and not venv.exists(), out.stderr
    assert ("PLANAR_QUAD_ROS_DISTRO" in out.stdout) if script == "setup.sh" else ("--quick" in out.stdout)
    assert "[setup]" not in out.stdout + out.stderr


@pytest.mark.graph
def test_gym_demo_script_runs_a_gymnasium_plant_with_the_suppressor(tmp_path):
    """ros2_ws/examples/gym_demo.sh: gym_sim, the policy, the suppressor and the recorder as four
    ``ros2 run`` processes, then the bag's metrics, one line per episode."""
    from gym_policies import sb3_policy

    files = sb3_policy("Pendulum-v1", tmp_path / "policy")
    bag = tmp_path / "gym_bag"
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.pop("ROS_DOMAIN_ID", None)
    args = [str(WS / "examples" / "gym_demo.sh"), str(files["sb3"]), "Pendulum-v1", str(bag), "2", "0.5"]
    demo = session_process(args, env)
    try:
        out, err = demo.communicate(timeout=180)
    finally:
        end_session(demo)
    assert demo.returncode == 0, err[-3000:]
    assert "episode 0: truncated, return" in out and "episode 1: truncated" in out and "steps 200" in out
