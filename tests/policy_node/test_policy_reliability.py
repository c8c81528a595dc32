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
    assert "the policy failed for episode 0 step 0 (1 so far), no command sent" in log
    assert "negative x is outside this policy's training range" in log and "Traceback" not in log


class _NaNEverywhere(torch.nn.Module):
    def __init__(self, k: int) -> None:
        super().__init__()
        self.k = k

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x[:, :2] * float("nan")


@pytest.mark.parametrize(
    "extra",
    [{}, {"obs_command_beta": 0.5}, {"obs_scale": [1.0] * 6}],
    ids=["alone", "command_memory", "observation_spec"],
)
def test_one_load_check_on_every_path_a_nan_policy_is_refused(tmp_path, extra):
    """Issue 32 item 8: accepted alone and with obs_command_beta, refused with a spec."""
    from policy_node.policies import policy_from_params
    from quad_sim.scenarios import get_scenario

    path = tmp_path / "nan.pt"
    torch.jit.script(_NaNEverywhere(6)).save(str(path))
    params = {"policy": "torchscript", "policy_file": str(path), **extra}
    with pytest.raises(
        ValueError, match=r"nan\.pt' gives a non-finite command \[nan, nan\] for the zero state"
    ):
        policy_from_params(params, get_scenario("nominal_hover"))


def test_a_ppo_filtered_actor_without_its_beta_gets_the_hint(tmp_path):
    """Issue 32 item 13: a shape error from torch instead of what to set."""
    path = tmp_path / "filtered.pt"
    torch.jit.script(torch.nn.Linear(8, 2)).save(str(path))
    with pytest.raises(PolicyFileError, match="it takes 8 inputs, .*ppo_filtered actor.*obs_command_beta"):
        TorchPolicy(path)


@pytest.mark.parametrize(
    ("params", "expected"),
    [
        ({"policy": "lqr", "policy_file": "x.pt"}, "policy=lqr and policy_file refused together"),
        ({"policy": "lqr", "obs_scale": [1.0] * 6}, "policy=lqr and obs_scale refused together"),
        ({"policy": "lqr", "obs_fields": ["x", "z"]}, "policy=lqr and obs_fields refused together"),
        ({"policy": "torchscript", "obs_fields": []}, r"obs_fields=\[\] refused: expected at least one"),
    ],
)
def test_settings_that_would_be_ignored_are_refused(params, expected):
    """Issue 32 item 13: lqr ignored a policy_file and a spec; obs_fields=[] ran with every field."""
    from policy_node.policies import policy_from_params
    from quad_sim.scenarios import get_scenario

    with pytest.raises(ValueError, match=expected):
        policy_from_params(params, get_scenario("nominal_hover"))


def test_fleet_mode_refuses_a_fixed_batch_onnx_model_naming_the_dimension(tmp_path):
    """Issue 32 item 12: accepted, then no fleet larger than 1 was answered."""
    from policy_node.policies import policy_from_params
    from policy_node.policy_files import FilePolicy
    from quad_sim.scenarios import get_scenario

    net = torch.nn.Linear(6, 2).double()
    for batch in (1, 4):
        path = tmp_path / f"fixed{batch}.onnx"
        torch.onnx.export(net, (torch.zeros(batch, 6, dtype=torch.float64),), str(path), dynamo=False)
        params = {"policy": "onnx", "policy_file": str(path), "fleet": True}
        if batch == 1:
            with pytest.raises(ValueError, match="has a fixed batch dimension of 1; fleet mode answers"):
                policy_from_params(params, get_scenario("nominal_hover"))
            assert isinstance(policy_from_params({**params, "fleet": False}, get_scenario("NH")), FilePolicy)
        else:
            with pytest.raises(
                PolicyFileError, match=r"has a fixed batch dimension of 4 .*expected a free one"
            ):
                policy_from_params(params, get_scenario("nominal_hover"))
