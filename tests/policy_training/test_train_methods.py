"""Every training method trains, exports and documents a policy the policy node runs; the
shipped head-to-head policies are there and reproduce (the full trainings: -m slow)."""

import json

import numpy as np
import pytest
import torch

from planar_quad_eval.protocols.h2h.plan import H2HPlan
from policy_node.folders import TrainedPolicy, trained_root
from policy_node.policies import policy_from_params
from policy_training.method_table import DEFAULT_TIMESTEPS, METHODS, method_hyperparams
from policy_training.train import train
from quad_sim.controllers import policy_batch
from quad_sim.scenarios import get_scenario


@pytest.mark.parametrize("method", list(METHODS))
def test_each_method_trains_exports_and_runs_in_the_policy_node_loader(tmp_path, method):
    cfg = train(tmp_path, timesteps=600, seed=4, quiet=True, method=method)
    assert cfg["timesteps"] == 600 and (tmp_path / "policy.pt").is_file()
    assert json.loads((tmp_path / "config.json").read_text()) == cfg
    hp = cfg["hyperparameters"]
    assert hp["net_arch"] == [64, 64] and hp["activation"] == "tanh"
    params = {
        "policy": "torchscript",
        "policy_file": str(tmp_path / "policy.pt"),
        **cfg.get("policy_params", {}),
    }
    pol = policy_from_params(params, get_scenario("NH"))
    u = policy_batch(pol, np.zeros((3, 6)), 0)
    assert u.shape == (3, 2) and np.all(np.isfinite(u))
    if hp["algorithm"] == "SAC":  # the deterministic action is tanh-squashed
        assert np.all(np.abs(u) < 1)
    assert (tmp_path / "learning_curve.csv").is_file()


def test_budgets_and_settings_are_the_documented_ones():
    assert DEFAULT_TIMESTEPS == {"PPO": 600_000, "SAC": 60_000}
    caps = method_hyperparams("ppo_caps")["smoothing"]
    assert (caps["lambda_t"], caps["lambda_s"]) == (0.01, 0.05) and len(caps["sigma"]) == 6
    assert method_hyperparams("ppo_gradcaps")["smoothing"] == {"kind": "gradcaps", "weight": 0.01}
    gsde = method_hyperparams("ppo_gsde")
    assert (gsde["use_sde"], gsde["sde_sample_freq"], gsde["log_std_init"], gsde["ortho_init"]) == (
        True, 4, -2.0, False
    )  # fmt: skip
    assert method_hyperparams("sac_pink")["pink_seq_len"] == method_hyperparams("sac")["train_horizon"]
    with pytest.raises(ValueError, match="training method 'td3' unknown"):
        method_hyperparams("td3")


def test_the_shipped_head_to_head_policies_are_all_there_with_their_files():
    plan = H2HPlan()
    assert plan.missing_policies() == []
    for m in plan.methods:
        for ts in plan.train_seeds:
            folder = TrainedPolicy(m, ts, trained_root()).folder
            cfg = json.loads((folder / "config.json").read_text())
            assert (
                cfg["seed"] == ts
                and cfg["timesteps"] == DEFAULT_TIMESTEPS[cfg["hyperparameters"]["algorithm"]]
            )
            assert cfg.get("method", "ppo") == m
            for f in ("policy.pt", "learning_curve.csv", "learning_curve.png", "eval.json", "eval.png"):
                assert (folder / f).is_file(), (folder, f)
            assert (
                TrainedPolicy(m, ts, trained_root())
                .node_params()["policy_file"]
                .endswith(f"{m}_s{ts}/policy.pt")
            )
            ev = json.loads((folder / "eval.json").read_text())
            # a ppo_filtered policy is evaluated behind the smoother it was trained with
            behind = {"mode": "command", "beta": 0.3} if m == "ppo_filtered" else None
            assert ev.get("behind_suppressor") == behind, folder
            assert all(row["completed"] == 48 for row in ev["scenarios"].values()), folder


def test_ppo_seed_0_is_the_shipped_nominal_policy_weight_for_weight():
    a = torch.jit.load(str(TrainedPolicy("ppo", 0, trained_root()).folder / "policy.pt")).state_dict()
    b = torch.jit.load(
        str(TrainedPolicy("ppo", 0, trained_root()).folder.parent / "nominal_hover_ppo" / "policy.pt")
    ).state_dict()
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


@pytest.mark.slow
@pytest.mark.parametrize("method", list(METHODS))
def test_a_retraining_gives_the_shipped_weights(tmp_path, method):
    """Seed 0 of every method retrained with its full budget (1.5-5 min each)."""
    train(tmp_path, timesteps=None, seed=0, quiet=True, method=method)
    a = torch.jit.load(str(tmp_path / "policy.pt")).state_dict()
    b = torch.jit.load(str(TrainedPolicy(method, 0, trained_root()).folder / "policy.pt")).state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a), method
