"""run_node's start-up refusals: ROS argument errors and unknown parameters, never a traceback."""

import pytest
from conftest import run_refused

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
