"""Issue 32 items 2-3: a stable-baselines3 .zip never runs code at load unless the user trusts it,
and a zip bomb is refused by its declared sizes before anything is inflated."""

import base64
import json
import pickle
import zipfile

import numpy as np
import pytest
from conftest import export_three, run_refused

from policy_node.policies import load_policy
from policy_node.policy_files import PolicyFileError
from policy_node.sb3_file import MAX_INFLATED, read_sb3
from quad_sim.scenarios import get_scenario

SC = get_scenario("nominal_hover")


@pytest.fixture(scope="module")
def sb3(tmp_path_factory):
    return export_three(tmp_path_factory.mktemp("policies"))["sb3"]


class _Touch:
    """A payload that creates a file when unpickled (what a crafted save can do)."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def _rewrite(src, dst, key, payload=None, extra=None):
    """A copy of an SB3 zip whose ``data[key]`` unpickles ``payload``; ``extra``: more members."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            raw = zin.read(info.filename)
            if info.filename == "data" and payload is not None:
                data = json.loads(raw)
                data[key] = {":type:": "x", ":serialized:": base64.b64encode(pickle.dumps(payload)).decode()}
                raw = json.dumps(data).encode()
            zout.writestr(info, raw)
        for name, writer in (extra or {}).items():
            info = zipfile.ZipInfo(name)
            info.compress_type = zipfile.ZIP_DEFLATED
            with zout.open(info, "w", force_zip64=True) as fh:
                writer(fh)
    return dst


@pytest.mark.parametrize("key", ["policy_class", "observation_space", "policy_kwargs"])
def test_a_zip_whose_data_runs_code_is_refused_and_nothing_runs(sb3, tmp_path, key):
    marker = tmp_path / "touched"
    bad = _rewrite(sb3, tmp_path / "bad.zip", key, _Touch(marker))
    with pytest.raises(PolicyFileError, match=rf"its '{key}' names (io|builtins)\.open, which is not among"):
        load_policy("sb3", SC, bad)
    assert not marker.exists()
    # the hint names the parameter that would run it, and only the trusted path does
    with pytest.raises(PolicyFileError, match="policy_file_trusted:=true"):
        load_policy("sb3", SC, bad)
    with pytest.raises(PolicyFileError):  # SB3's loader runs the payload, then fails on what it made
        load_policy("sb3", SC, bad, trusted=True)
    assert marker.exists()


def test_the_safe_read_rebuilds_the_same_policy_as_sb3s_own_loader(sb3):
    xs = np.random.default_rng(1).normal(size=(50, 6))
    safe = load_policy("sb3", SC, sb3).batch(xs)
    trusted = load_policy("sb3", SC, sb3, trusted=True).batch(xs)
    assert np.array_equal(safe, trusted)
    data, state = read_sb3(sb3)
    assert set(data) == {"policy_class", "observation_space", "action_space", "policy_kwargs"}
    assert data["policy_class"].__name__ == "ActorCriticPolicy" and "action_net.weight" in state


def test_a_zip_bomb_is_refused_by_its_declared_size_before_inflating(sb3, tmp_path, monkeypatch):
    def zeros(fh, n=MAX_INFLATED + 2**20):
        chunk = bytes(2**20)
        for _ in range(n // len(chunk)):
            fh.write(chunk)

    bomb = _rewrite(sb3, tmp_path / "bomb.zip", "", extra={"padding.bin": zeros})
    assert bomb.stat().st_size < 2 * 2**20  # a megabyte that inflates past the bound
    opened = []
    real_open = zipfile.ZipFile.open
    monkeypatch.setattr(
        zipfile.ZipFile,
        "open",
        lambda self, name, *a, **k: opened.append(str(name)) or real_open(self, name, *a, **k),
    )
    for fmt, trusted in (("sb3", False), ("sb3", True), ("torchscript", False)):
        with pytest.raises(
            PolicyFileError, match=r"would inflate to 257\.\d MB .* at most 256 MB is inflated"
        ):
            load_policy(fmt, SC, bomb, trusted=trusted)
    assert opened == []  # refused from the zip's directory alone: no member was inflated


def test_the_node_refuses_an_untrusted_payload_at_start_up_naming_the_parameter(graph, sb3, tmp_path):
    marker = tmp_path / "touched"
    bad = _rewrite(sb3, tmp_path / "bad.zip", "policy_class", _Touch(marker))
    out = run_refused(graph, "policy_node", "policy", "-p", "policy:=sb3", "-p", f"policy_file:={bad}")
    assert out.returncode == 2, out
    assert (
        "not among the classes a policy is rebuilt from" in out.stderr and "policy_file_trusted" in out.stderr
    )
    assert "Traceback" not in out.stderr and not marker.exists()
