"""Policy files users have (issue 24, item 3): one network saved by stable-baselines3, exported to
TorchScript and to ONNX, gives the same commands through the one loader; bad files and specs are
refused naming the file and what was expected; an ONNX policy never imports torch."""

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import export_three

from policy_node.policies import io_from_params, load_policy, policy_from_params
from policy_node.policy_files import FilePolicy, PolicyFileError, PolicyIO, detect_format
from quad_sim.scenarios import get_scenario

SC = get_scenario("nominal_hover")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    return export_three(tmp_path_factory.mktemp("policies"))


def test_one_network_in_three_formats_gives_the_same_commands(files):
    xs = np.random.default_rng(0).normal(scale=[1, 1, 0.3, 1, 1, 2], size=(200, 6))
    out = {fmt: load_policy(fmt, SC, path).batch(xs) for fmt, path in files.items()}
    assert out["torchscript"].shape == (200, 2) and np.abs(out["torchscript"]).max() > 1e-3
    # float32 weights run in float64 (TorchScript, ONNX) or in float32 (SB3's own policy)
    assert np.abs(out["onnx"] - out["torchscript"]).max() < 1e-12
    assert np.abs(out["sb3"] - out["torchscript"]).max() < 1e-6
    single = load_policy("onnx", SC, files["onnx"])
    assert np.array_equal(single(xs[0]), out["onnx"][0])


def test_the_format_is_read_from_the_bytes_and_a_file_of_another_format_is_refused(files, tmp_path):
    assert {fmt: detect_format(p) for fmt, p in files.items()} == {f: f for f in files}
    with pytest.raises(
        PolicyFileError,
        match=r"policy\.onnx' is an ONNX model .*expected a TorchScript actor .*set policy:=onnx",
    ):
        load_policy("torchscript", SC, files["onnx"])
    with pytest.raises(PolicyFileError, match=r"is a stable-baselines3 save .*expected an ONNX model"):
        load_policy("onnx", SC, files["sb3"])
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"\x08\x07garbage")
    with pytest.raises(PolicyFileError, match=r"junk\.onnx' cannot be loaded as an ONNX model"):
        load_policy("onnx", SC, junk)
    text = tmp_path / "policy.txt"
    text.write_text("not a policy")
    with pytest.raises(PolicyFileError, match=r"is none of a TorchScript actor"):
        load_policy("sb3", SC, text)
    for fmt in ("onnx", "sb3"):
        with pytest.raises(PolicyFileError, match="is a directory"):
            load_policy(fmt, SC, tmp_path)
        with pytest.raises(PolicyFileError, match="does not exist"):
            load_policy(fmt, SC, tmp_path / "missing")
        with pytest.raises(ValueError, match=f"policy {fmt} needs a policy_file"):
            load_policy(fmt, SC, None)


def _onnx(path, n_in: int, n_out: int, nan: bool = False):
    import torch

    net = torch.nn.Linear(n_in, n_out).double()
    if nan:
        with torch.no_grad():
            net.bias.fill_(float("nan"))
    torch.onnx.export(
        net,
        (torch.zeros(1, n_in, dtype=torch.float64),),
        str(path),
        dynamo=False,
        input_names=["obs"],
        dynamic_axes={"obs": {0: "n"}},
    )
    return path


def test_wrong_sizes_and_non_finite_outputs_are_refused_naming_the_file(tmp_path):
    with pytest.raises(
        PolicyFileError, match=r"five\.onnx' takes observations of 5 values; the spec gives 6"
    ):
        load_policy("onnx", SC, _onnx(tmp_path / "five.onnx", 5, 2))
    with pytest.raises(
        PolicyFileError, match=r"maps a \(1, 6\) observation batch to \(1, 3\); expected \(1, 2\)"
    ):
        load_policy("onnx", SC, _onnx(tmp_path / "three.onnx", 6, 3))
    with pytest.raises(PolicyFileError, match=r"nan\.onnx' gives a non-finite command"):
        load_policy("onnx", SC, _onnx(tmp_path / "nan.onnx", 6, 2, nan=True))
    # the spec decides the input size: four fields fit a 4-input network
    four = load_policy(
        "onnx", SC, _onnx(tmp_path / "four.onnx", 4, 2), io=PolicyIO(obs_fields=("theta", "omega", "x", "z"))
    )
    assert four(np.arange(6.0)).shape == (2,)


def test_the_spec_selects_orders_scales_and_clips():
    io = PolicyIO(
        obs_fields=("omega", "x"),
        obs_offset=(1.0, 2.0),
        obs_scale=(2.0, 0.5),
        act_scale=(10.0, -1.0),
        act_offset=(0.5, 0.0),
        act_low=(-1.0, -1.0),
        act_high=(1.0, 0.25),
    )
    xs = np.array([[4.0, 0, 0, 0, 0, 3.0]])
    assert np.array_equal(io.observe(xs), [[(3.0 - 1.0) * 2.0, (4.0 - 2.0) * 0.5]])
    assert np.array_equal(io.command(np.array([[0.01, -2.0]])), [[0.6, 0.25]])
    assert PolicyIO().identity and not io.identity
    for bad, match in (
        ({"obs_fields": ("x", "x")}, "expected distinct names"),
        ({"obs_fields": ("yaw",)}, "expected distinct names"),
        ({"obs_scale": (1.0,) * 5}, "obs_scale=.*expected 6 finite numbers"),
        ({"obs_scale": (1.0, 1, 1, 1, 1, 0.0)}, "expected no zero"),
        ({"act_low": (-1.0, -1.0)}, "expected both or neither"),
        ({"act_low": (1.0, 1.0), "act_high": (0.0, 0.0)}, "low <= high"),
        ({"act_offset": (float("nan"), 0.0)}, "act_offset=.*finite"),
    ):
        with pytest.raises(ValueError, match=match):
            PolicyIO(**bad)
    assert io_from_params({"obs_fields": ["x", "z"], "act_low": None}) == PolicyIO(obs_fields=("x", "z"))


def test_the_node_parameters_map_to_the_policy_the_reference_runner_builds(files):
    params = {
        "policy": "onnx",
        "policy_file": str(files["onnx"]),
        "act_low": [-0.5, -0.5],
        "act_high": [0.5, 0.5],
    }
    pol = policy_from_params(params, SC)
    u = pol.batch(np.random.default_rng(1).normal(scale=3.0, size=(50, 6)))
    assert u.min() >= -0.5 and u.max() <= 0.5 and pol.describe()["format"] == "onnx"


def test_an_onnx_policy_process_never_imports_torch(files):
    code = (
        "import sys, json; from policy_node.policies import policy_from_params; "
        "from quad_sim.scenarios import get_scenario; "
        f"params = {{'policy': 'onnx', 'policy_file': {str(files['onnx'])!r}}}; "
        "p = policy_from_params(params, get_scenario('nominal_hover')); "
        "import policy_node.node; "  # the node module too
        "print(json.dumps({'torch': 'torch' in sys.modules, 'u': p([0.1] * 6).tolist()}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    got = json.loads(out.stdout.splitlines()[-1])
    assert got["torch"] is False and len(got["u"]) == 2


def test_a_jacobian_without_autograd_matches_torchscripts(files):
    x = np.array([0.1, -0.2, 0.05, 0.3, -0.1, 0.2])
    ts = load_policy("torchscript", SC, files["torchscript"]).jacobian(x)
    fd = FilePolicy(files["onnx"], "onnx").jacobian(x)
    assert np.abs(fd - ts).max() < 1e-7
