"""Issue 32, must show: random observation/action specs, random finite and non-finite states, a
network that is finite at the zero state but NaN elsewhere (sqrt of a negative value), in
TorchScript and ONNX, and the command-memory path: the policy node (its own callback,
in-process) never sends a non-finite command, answers every state whose command is finite with
exactly the reference's command, and counts the others."""

import numpy as np
import pytest
import torch
from in_process import Captured, in_process

from planar_quad_common import cdr
from planar_quad_eval.graph.launcher import domain_lease
from policy_node.node import PolicyNode
from policy_node.policies import policy_from_params
from policy_node.policy_files import STATE_FIELDS
from quad_sim.controllers import policy_batch
from quad_sim.scenarios import get_scenario

CASES = 16
STATES = 120


class _SqrtNet(torch.nn.Module):
    """Finite at small inputs, NaN where the first input is below -1."""

    def __init__(self, k: int, seed: int) -> None:
        super().__init__()
        torch.manual_seed(seed)
        self.lin = torch.nn.Linear(k, 2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.lin(x) * torch.sqrt(1.0 + x[:, :1])


def _case(rng: np.random.Generator, tmp_path, case: int) -> dict:
    if case % 4 == 3:  # the command-memory path (a ppo_filtered deployment)
        path = tmp_path / "memory.pt"
        torch.jit.script(_SqrtNet(8, case)).save(str(path))
        return {
            "policy": "torchscript",
            "policy_file": str(path),
            "obs_command_beta": float(rng.uniform(0.1, 1)),
        }
    k = int(rng.integers(1, 7))
    fields = [str(f) for f in rng.permutation(STATE_FIELDS)[:k]]
    net = _SqrtNet(k, case).double()
    params: dict = {"policy": str(rng.choice(["torchscript", "onnx"])), "obs_fields": fields}
    if rng.random() < 0.5:
        params["obs_offset"] = [float(v) for v in rng.uniform(-0.2, 0.2, k)]
        params["obs_scale"] = [float(v) for v in rng.uniform(0.5, 2.0, k)]
    if rng.random() < 0.5:
        params["act_scale"] = [float(v) for v in rng.uniform(0.5, 2, 2)]
        params["act_offset"] = [float(v) for v in rng.normal(size=2)]
    if rng.random() < 0.5:
        params["act_low"], params["act_high"] = [-1.0, -2.0], [1.0, 2.0]
    if params["policy"] == "torchscript":
        path = tmp_path / "policy.pt"
        torch.jit.script(net.float()).save(str(path))
    else:
        path = tmp_path / "policy.onnx"
        torch.onnx.export(
            net,
            (torch.zeros(1, k, dtype=torch.float64),),
            str(path),
            dynamo=False,
            input_names=["obs"],
            output_names=["u"],
            dynamic_axes={"obs": {0: "n"}, "u": {0: "n"}},
        )
    params["policy_file"] = str(path)
    return params


def _states(rng: np.random.Generator) -> np.ndarray:
    xs = rng.normal(scale=1.5, size=(STATES, 6))
    bad = rng.random(STATES) < 0.1
    xs[bad, rng.integers(0, 6, bad.sum())] = rng.choice([np.nan, np.inf, -np.inf], bad.sum())
    return xs


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize("case", range(CASES))
def test_no_non_finite_command_ever_leaves_and_every_finite_one_is_the_references(case, tmp_path):
    rng = np.random.default_rng(2000 + case)
    params, xs = _case(rng, tmp_path, case), _states(rng)
    reference = policy_from_params(params, get_scenario("nominal_hover"))
    expected = {}
    for step, x in enumerate(xs):
        try:
            u = policy_batch(reference, x[None], step)[0]
        except ValueError:  # the memory policy refuses a NaN answer (and keeps its memory)
            continue
        if np.all(np.isfinite(u)):
            expected[step] = u
    assert 0 < len(expected) < STATES  # the case has both kinds
    hdr = cdr.header(0, 0, "")
    with domain_lease() as domain, in_process(PolicyNode, params, domain, tmp_path) as node:
        node.pub = Captured("quad/cmd_raw")
        for step, x in enumerate(xs):
            node._on_state(cdr.encode_state(hdr, 0, step, False, x.tolist()))
        sent = [cdr.decode_command(raw) for raw in node.pub.sent]
        errors = node.policy_errors
    assert all(np.all(np.isfinite(u)) for _, _, u in sent)
    assert {step: u.tolist() for _, step, u in sent} == {s: u.tolist() for s, u in expected.items()}
    assert errors == STATES - len(expected)
