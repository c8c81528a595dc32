"""Trained policy: it stabilises the scenarios, its Jacobian is right, bad files are refused."""

import numpy as np
import pytest
import torch

from policy_node.linearise import closed_loop, command_mode_closed_loop, policy_jacobian
from policy_node.policies import load_policy, shipped_policy_path
from policy_node.torch_policy import PolicyFileError, TorchPolicy
from quad_sim.controllers import lqr_policy
from quad_sim.reference import run_reference
from quad_sim.scenarios import SCENARIOS, get_scenario


@pytest.fixture(scope="module")
def ppo():
    return TorchPolicy(shipped_policy_path())


def test_shipped_policy_stabilises_nominal_hover_from_the_seeded_initial_states(ppo):
    s = get_scenario("nominal_hover")
    for seed in (0, 1, 2):
        runs = run_reference(s, seed, 48, 80, ppo)
        assert all(r.status == "completed" for r in runs)
        states = np.stack([r.states for r in runs])
        initial = np.linalg.norm(states[:, 0], axis=1)
        final = np.linalg.norm(states[:, -1], axis=1)
        assert np.abs(states).max() < 5.0  # bounded (measured 3.6 for seed 0)
        assert final.mean() < 0.25 * initial.mean() and final.max() < 0.4  # measured 0.108 / 0.217 for seed 0


@pytest.mark.parametrize("key", list(SCENARIOS))
def test_closed_loop_is_schur_stable_in_every_scenario(ppo, key):
    s = SCENARIOS[key]
    for policy in (ppo, lqr_policy(s)):
        assert closed_loop(s, policy).rho < 1.0


def test_autograd_jacobian_matches_finite_differences(ppo):
    rng = np.random.default_rng(0)
    for x in [np.zeros(6), *rng.normal(size=(4, 6)) * 0.4]:
        j = ppo.jacobian(x)
        eps = 1e-6
        fd = np.stack([(ppo(x + eps * e) - ppo(x - eps * e)) / (2 * eps) for e in np.eye(6)], axis=1)
        assert np.allclose(j, fd, atol=1e-7), np.abs(j - fd).max()


def test_lqr_closed_loop_and_the_command_mode_augmented_loop():
    s = get_scenario("payload_mismatch")
    pol = lqr_policy(s)
    loop = closed_loop(s, pol)
    assert np.allclose(loop.a_cl, loop.a - loop.b @ pol.gain)
    assert np.array_equal(policy_jacobian(pol, np.ones(6)), -pol.gain)
    aug1 = command_mode_closed_loop(loop, 1.0)
    ev = np.sort_complex(np.linalg.eigvals(aug1))
    expect = np.sort_complex(np.concatenate([np.linalg.eigvals(loop.a_cl), [0.0, 0.0]]))
    assert np.allclose(ev, expect, atol=1e-9)
    assert max(abs(np.linalg.eigvals(command_mode_closed_loop(loop, 0.85)))) < 1.0


def test_inference_is_deterministic_float64_and_batched(ppo):
    x = np.array([0.1, -0.2, 0.05, 0.0, 0.3, -0.1])
    assert np.array_equal(ppo(x), ppo(x.copy()))
    assert ppo(x).dtype == np.float64
    assert np.allclose(ppo.batch(np.stack([x, x]))[1], ppo(x), rtol=0, atol=1e-15)


class _Wrong(torch.nn.Module):
    def __init__(self, n_in, n_out):
        super().__init__()
        self.lin = torch.nn.Linear(n_in, n_out)

    def forward(self, x):
        return self.lin(x)


def test_bad_policy_files_are_refused_with_what_was_expected(tmp_path):
    with pytest.raises(PolicyFileError, match=r"does not exist; expected a TorchScript actor"):
        TorchPolicy(tmp_path / "missing.pt")
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a zip archive")
    with pytest.raises(PolicyFileError, match="is not a TorchScript module"):
        TorchPolicy(junk)
    wrong_in = tmp_path / "in4.pt"
    torch.jit.script(_Wrong(4, 2)).save(str(wrong_in))
    with pytest.raises(PolicyFileError, match=r"does not accept a batch of 6-dim states"):
        TorchPolicy(wrong_in)
    wrong_out = tmp_path / "out3.pt"
    torch.jit.script(_Wrong(6, 3)).save(str(wrong_out))
    with pytest.raises(PolicyFileError, match=r"maps a \(1, 6\) state batch to \(1, 3\); expected \(1, 2\)"):
        TorchPolicy(wrong_out)
    with pytest.raises(ValueError, match="policy kind 'sac' unknown"):
        load_policy("sac", get_scenario("NH"))


def test_training_is_seeded_and_reproducible(tmp_path):
    pytest.importorskip("stable_baselines3", reason="development extra ros2_ws/requirements-train.txt")
    from policy_training.train import train

    a = train(tmp_path / "a", timesteps=4096, seed=1, quiet=True)
    train(tmp_path / "b", timesteps=4096, seed=1, quiet=True)
    wa = torch.jit.load(str(tmp_path / "a" / "policy.pt")).state_dict()
    wb = torch.jit.load(str(tmp_path / "b" / "policy.pt")).state_dict()
    assert wa.keys() == wb.keys() and all(torch.equal(wa[k], wb[k]) for k in wa)
    assert (tmp_path / "a" / "learning_curve.png").stat().st_size > 0 and a["timesteps"] == 4096
    TorchPolicy(tmp_path / "a" / "policy.pt")  # the export loads as a valid policy
