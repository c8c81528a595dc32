"""Policy node as a process: the trained policy through the graph, bad files refused at start-up."""

import subprocess

import numpy as np
import pytest

from planar_quad_eval.graph.launcher import ros2_executable
from planar_quad_eval.graph.run import compare_with_reference, run_graph
from planar_quad_eval.graph.spec import GraphRunSpec
from policy_node.policies import shipped_policy_path
from policy_node.torch_policy import TorchPolicy
from quad_sim.reference import run_reference
from quad_sim.scenarios import get_scenario

pytestmark = pytest.mark.graph


def test_graph_with_the_trained_policy_equals_the_reference_runner(tmp_path):
    spec = GraphRunSpec(
        scenario="payload_mismatch",
        seed=1,
        n_episodes=10,
        horizon=80,
        policy_params={"policy": "torchscript"},
    )
    result = run_graph(spec, tmp_path, timeout=120)
    assert result.ok, (result.exit_codes, result.logs)
    rec = result.record()
    reference = run_reference(get_scenario("payload_mismatch"), 1, 10, 80, TorchPolicy(shipped_policy_path()))
    check = compare_with_reference(rec, reference)
    assert check["missing"] == [] and not check["duplicates"]
    assert check["max_abs_state_diff"] <= 1e-12
    for ref in reference:
        assert np.max(np.abs(rec.episode_commands("/quad/cmd", ref.episode) - ref.u_pi)) <= 1e-12


@pytest.mark.parametrize(
    "setup, expected",
    [
        (lambda d: str(d / "missing.pt"), "missing.pt' does not exist; expected a TorchScript actor"),
        (
            lambda d: (d / "junk.pt").write_bytes(b"junk") and str(d / "junk.pt"),
            "junk.pt' is none of a TorchScript actor (.pt, torch.jit.save), an ONNX model",
        ),
    ],
)
def test_bad_policy_file_exits_2_with_a_clear_message(graph, tmp_path, setup, expected):
    path = setup(tmp_path)
    out = subprocess.run(
        [
            ros2_executable(),
            "run",
            "policy_node",
            "policy",
            "--ros-args",
            "-p",
            "policy:=torchscript",
            "-p",
            f"policy_file:={path}",
        ],
        env=graph.env(),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2, out
    assert expected in out.stderr and "Traceback" not in out.stderr


def test_undecodable_state_bytes_are_refused_and_the_next_state_answered(graph, probe):
    """The node takes states serialized: bytes that are no PlanarQuadState are logged by
    name, never answered, and do not stop it answering the states that follow."""
    from planar_quad_msgs.msg import PlanarQuadState, RotorCommand
    from quad_sim.controllers import lqr_policy

    node = graph.start("policy_node", "policy", "policy")
    out = probe.collect(RotorCommand, "/quad/cmd_raw")
    pub = probe.publisher(PlanarQuadState, "/quad/state")
    assert probe.wait_matched(pub, outputs=(out,)), node.log()
    pub.publish(b"\x00\x07\x00\x00" + bytes(76))  # XCDR2: not what the graph sends
    pub.publish(b"\x00\x01\x00\x00\x00\x00")  # truncated
    x = np.array([0.1, -0.2, 0.05, 0.0, 0.3, -0.1])
    pub.publish(PlanarQuadState(episode=3, step=4, state=x))
    assert probe.spin_until(lambda: len(out) >= 1, 10), node.log()
    probe.spin_for(0.3)
    assert [(m.episode, m.step) for m in out] == [(3, 4)]
    assert np.array_equal(out[0].u, lqr_policy(get_scenario("nominal_hover"))(x))
    log = node.log()
    assert "refused state message (1 so far): unsupported CDR encapsulation 0007" in log
    assert "Traceback" not in log
