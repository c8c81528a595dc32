"""gym_eval, a user's path in one command: a policy for a Gymnasium env through the graph under
every deployment condition and noise setting, the report with each of them; bad command lines
refused before any graph run."""

from __future__ import annotations

import json

import numpy as np
import pytest
from gym_policies import sb3_policy

from planar_quad_eval.protocols.gym.cli import main
from planar_quad_eval.protocols.gym.plan import NOISES

pytestmark = pytest.mark.graph


def test_quick_gym_eval_reports_every_condition(tmp_path):
    files = sb3_policy("Pendulum-v1", tmp_path / "policy")
    out = tmp_path / "eval"
    assert (
        main(["--env", "Pendulum-v1", "--policy-file", str(files["sb3"]), "--out", str(out), "--quick"]) == 0
    )
    rep = json.loads((out / "report.json").read_text())
    conditions = ["none", "smoother_0.5", "butterworth", "rate_limit"]
    assert set(rep["table"]) == set(NOISES)
    for noise in NOISES:
        assert list(rep["table"][noise]) == conditions
        for cond in conditions[1:]:
            assert "delta_smoothness_pct" in rep["table"][noise][cond]
    assert rep["graph_runs"] == len(NOISES) * len(conditions) and rep["all_equal_to_reference"]
    assert rep["episodes"] == rep["graph_runs"] * 2
    assert set(rep["linear"]["conditions"]) == set(conditions)
    md = (out / "report.md").read_text()
    assert "## noise: sensor" in md and "| rate_limit |" in md and (out / "gym_pareto.png").is_file()


def test_bad_command_lines_are_refused_before_any_run(tmp_path, capsys):
    files = sb3_policy("Pendulum-v1", tmp_path / "policy")
    assert main(["--env", "Hoppr-v5", "--policy-file", str(files["sb3"]), "--out", str(tmp_path / "a")]) == 2
    assert "not a registered Gymnasium env; close: Hopper-v5" in capsys.readouterr().err
    assert main(["--env", "Hopper-v5", "--policy-file", str(files["sb3"]), "--out", str(tmp_path / "b")]) == 2
    assert "takes observations of 3 values; the env of Hopper-v5 observes 11" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() or not any((tmp_path / "a").iterdir())


def test_a_filter_aware_policy_runs_behind_its_smoother_with_its_command_observed(tmp_path):
    """``ppo_filtered`` on Pendulum-v1 (one short update): gym_eval --observe-command runs every
    condition equal to the reference, the published observation ending with the applied command."""
    from analyzer_node.gym_bags import read_gym_bag
    from policy_training.train import main as train

    pol = tmp_path / "filtered"
    argv = [
        "--env",
        "Pendulum-v1",
        "--method",
        "ppo_filtered",
        "--timesteps",
        "2048",
        "--out",
        str(pol),
        "--quiet",
    ]
    assert train(argv) == 0
    out = tmp_path / "eval"
    argv = ["--env", "Pendulum-v1", "--policy-file", str(pol / "policy.zip"), "--observe-command", "--quick"]
    assert main([*argv, "--out", str(out)]) == 0
    rep = json.loads((out / "report.json").read_text())
    assert rep["all_equal_to_reference"] and rep["graph_runs"] == 12
    assert rep["linear"]["point"] is None and "observes its applied command" in rep["linear"]["note"]
    row = next(r for r in rep["runs"] if r["condition"] == "smoother_0.5" and r["noise"] == "action")
    episodes, _ = read_gym_bag(row["bag"])
    e = episodes[0]
    assert e.observations.shape[1] == 4  # cos, sin, omega, then the applied command
    assert np.array_equal(e.observations[1:, 3], np.clip(e.u_app[:, 0], -2.0, 2.0))  # o_{t+1} carries u_t
    assert np.all(e.observations[0, 3] == 0.0)
