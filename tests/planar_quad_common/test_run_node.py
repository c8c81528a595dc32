"""run_node's start-up refusals: ROS argument errors and unknown parameters, never a traceback."""

import pytest
from conftest import run_refused
from test_sched import CUSTOM_SLICES

pytestmark = pytest.mark.graph


@pytest.mark.parametrize(
    ("kind", "expected"),
    [
        ("not_yaml", "Couldn't parse params file"),
        ("missing", "does not exist"),
        ("directory", "is a directory, not a YAML file"),
        ("empty_value", "Couldn't parse parameter override rule: '-p beta:='"),
        ("empty_remap", "Couldn't parse remap rule: '-r quad/cmd:='"),
    ],
)
def test_rcl_argument_errors_exit_2_with_the_reason(graph, tmp_path, kind, expected):
    """They gave an RCLError traceback and exit code 1: rclpy.init sat outside the error handling."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [b\n")
    args = {
        "not_yaml": ["--params-file", str(bad)],
        "missing": ["--params-file", str(tmp_path / "nonexistent.yaml")],
        "directory": ["--params-file", str(tmp_path)],
        "empty_value": ["-p", "beta:="],
        "empty_remap": ["-r", "quad/cmd:="],
    }[kind]
    out = run_refused(graph, "suppressor_node", "suppressor", *args)
    assert out.returncode == 2 and "suppressor: error: invalid ROS arguments" in out.stderr, out.stderr
    assert expected in out.stderr and "Traceback" not in out.stderr and "/project/src" not in out.stderr


@pytest.mark.parametrize(("package", "exe"), [("suppressor_node", "suppressor"), ("quad_sim", "sim")])
def test_an_unknown_parameter_is_refused_naming_the_nearest(graph, package, exe):
    """-p betta:=0.5 used to be ignored without a word."""
    out = run_refused(graph, package, exe, "-p", "betta:=0.5")
    assert out.returncode == 2 and "unknown parameter(s) betta (did you mean beta?)" in out.stderr, out.stderr


@pytest.mark.skipif(not CUSTOM_SLICES, reason="custom fair-scheduler slices need Linux 6.12+")
@pytest.mark.parametrize(("package", "exe"), [("policy_node", "policy"), ("suppressor_node", "suppressor")])
def test_sched_slice_is_given_to_every_thread_of_the_node(graph, package, exe):
    """sched_slice:=0.0002: every thread of the node's process (``ros2 run`` execs it), the
    middleware's started before the node included, runs with a 0.2 ms slice, said in the log."""
    import time
    from pathlib import Path

    from planar_quad_common.sched import fair_slice

    node = graph.start(package, exe, exe, params={"sched_slice": 0.0002})
    deadline = time.monotonic() + 60  # (start-up takes 1-3 s here)
    while "fair-scheduler slice" not in node.log() and time.monotonic() < deadline:
        assert node.proc.poll() is None, node.log()
        time.sleep(0.05)
    assert "fair-scheduler slice 0.2 ms on the process's" in node.log(), node.log()
    slices = {int(t.name): fair_slice(int(t.name)) for t in Path(f"/proc/{node.pid}/task").iterdir()}
    assert len(slices) > 3 and set(slices.values()) == {0.0002}, slices


def test_a_sched_slice_out_of_range_is_refused_by_value(graph):
    out = run_refused(graph, "quad_sim", "sim", "-p", "sched_slice:=0.5")
    assert out.returncode == 2 and "sched_slice" in out.stderr, out.stderr
    assert "0 or [0.0001, 0.1]" in out.stderr and "Traceback" not in out.stderr, out.stderr


def test_one_type_rule_integers_are_the_floats_they_mean_at_start_up_and_at_runtime(graph, probe):
    """Issue 32 item 19: ``sched_slice:=0`` (the documented default) and ``obs_scale:=[1, ...]``
    were refused as integers while ``safe_command=[1, 2]`` was taken: one rule now, everywhere."""
    policy = graph.start(
        "policy_node",
        "policy",
        "policy",
        params={"policy": "torchscript", "sched_slice": 0, "obs_scale": [1, 1, 1, 1, 1, 1]},
    )
    sup = graph.start("suppressor_node", "suppressor", "suppressor", params={"sched_slice": 0, "beta": 1})
    for node, line in ((policy, "policy=torchscript:policy.pt"), (sup, "beta=1.0")):
        assert probe.spin_until(lambda n=node, t=line: t in n.log(), 30), node.log()
    ok = probe.set_params("suppressor", {"beta": 1, "safe_command": [1, 2]})
    assert all(r.successful for r in ok), [r.reason for r in ok]
    refused = probe.set_params("suppressor", {"max_step_skip": 80.0})[0]
    assert not refused.successful
    assert "max_step_skip=80.0 refused: expected an integer (write 80, not 80.0)" in refused.reason
