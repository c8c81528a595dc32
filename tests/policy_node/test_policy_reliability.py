"""The policy's defects found by trying to break it (docs/RELIABILITY.md), one test each."""

import numpy as np
import pytest
import torch

from planar_quad_msgs.msg import PlanarQuadState, RotorCommand
from policy_node.torch_policy import PolicyFileError, TorchPolicy


class _RaisesOnNegativeX(torch.nn.Module):
    """A policy that works at hover (the load check) and raises at run time for x < 0."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if bool((x[:, 0] < 0).any()):
            raise RuntimeError("negative x is outside this policy's training range")
        return x[:, :2] * 0.0


class _Needs4(torch.nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.lin = torch.nn.Linear(4, 2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.lin(x)


def test_a_directory_and_a_wrong_input_are_named_with_the_reason(tmp_path):
    with pytest.raises(PolicyFileError, match="is a directory; expected a TorchScript actor file"):
        TorchPolicy(tmp_path)
    path = tmp_path / "in4.pt"
    torch.jit.script(_Needs4()).save(str(path))
    # torch's own reason (the last line of its message), not TorchScript's generic first line
    with pytest.raises(
        PolicyFileError, match=r"6-dim states .*: .*(mat1 and mat2|shapes cannot be multiplied)"
    ):
        TorchPolicy(path)


@pytest.mark.graph
def test_a_policy_that_raises_at_run_time_is_logged_and_the_next_state_answered(graph, probe, tmp_path):
    """A TorchScript policy raising in the callback used to end the node with a traceback."""
    path = tmp_path / "raises.pt"
    torch.jit.script(_RaisesOnNegativeX()).save(str(path))
    node = graph.start(
        "policy_node", "policy", "policy", params={"policy": "torchscript", "policy_file": str(path)}
    )
    out = probe.collect(RotorCommand, "/quad/cmd_raw")
    pub = probe.publisher(PlanarQuadState, "/quad/state")
    assert probe.wait_matched(pub, outputs=(out,)), node.log()
    for k, x in enumerate((-1.0, -2.0, 0.5)):
        msg = PlanarQuadState(episode=0, step=k)
        msg.state = np.array([x, 0, 0, 0, 0, 0], dtype=float)
        pub.publish(msg)
    assert probe.spin_until(lambda: len(out) >= 1, 10), node.log()
    probe.spin_for(0.3)
    assert [m.step for m in out] == [2]  # the raising states got no answer, the next one did
    assert node.proc.poll() is None, node.log()  # still running
    log = node.log()
    assert "the policy raised for episode 0 step 0 (1 so far), no command sent" in log
    assert "negative x is outside this policy's training range" in log and "Traceback" not in log
