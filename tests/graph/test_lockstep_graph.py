"""Simulator + LQR policy as separate `ros2 run` processes reproduce the reference runner."""

import numpy as np
import pytest

from analyzer_node.bag import read_config
from planar_quad_eval.graph.run import compare_with_reference, run_graph
from planar_quad_eval.graph.spec import GraphRunSpec
from quad_sim.controllers import lqr_policy
from quad_sim.reference import run_reference
from quad_sim.scenarios import get_scenario

pytestmark = pytest.mark.graph


@pytest.mark.parametrize("scenario", ["nominal_hover", "payload_mismatch"])
def test_lockstep_graph_equals_reference_runner(tmp_path, scenario):
    spec = GraphRunSpec(scenario=scenario, seed=3, n_episodes=10, horizon=80)
    result = run_graph(spec, tmp_path, timeout=120)
    assert result.ok, (result.exit_codes, result.logs)
    rec = result.record()
    episodes = list(range(10))
    assert rec.missing_steps(episodes, 80) == {"state": [], "/quad/cmd": []}
    assert not rec.duplicates
    assert rec.terminal == {(e, 80) for e in episodes}
    assert [rec.episodes[e]["status"] for e in episodes] == ["completed"] * 10

    s = get_scenario(scenario)
    reference = run_reference(s, 3, 10, 80, lqr_policy(s))
    check = compare_with_reference(rec, reference)
    assert check["missing"] == [] and check["max_abs_state_diff"] <= 1e-12
    for ref in reference:
        assert np.max(np.abs(rec.episode_commands("/quad/cmd", ref.episode) - ref.u_pi)) <= 1e-12
    assert read_config(result.bag)["spec"]["scenario"] == scenario


@pytest.mark.parametrize(
    "suppressor",
    [
        {"beta": 0.85, "mode": "command", "noise_kind": "white", "noise_std": 0.1, "seed": 3},
        {
            "beta": 0.3,
            "mode": "injection",
            "noise_kind": "ou",
            "noise_std": 0.2,
            "noise_correlation": 0.5,
            "seed": 3,
        },
    ],
    ids=["command-white", "injection-ou"],
)
def test_graph_with_suppressor_equals_reference_with_the_same_suppressor(tmp_path, suppressor):
    from suppressor_node.core import Suppressor, config_from_params

    spec = GraphRunSpec(
        scenario="agile_pitch", seed=3, n_episodes=10, horizon=80, suppressor=suppressor, condition="filtered"
    )
    result = run_graph(spec, tmp_path, timeout=120)
    assert result.ok, (result.exit_codes, result.logs)
    rec = result.record()
    assert rec.missing_steps(list(range(10)), 80) == {
        "state": [],
        "/quad/cmd_raw": [],
        "/quad/cmd": [],
        "/quad/suppressor/status": [],
    }
    assert not rec.duplicates

    s = get_scenario("agile_pitch")
    reference = run_reference(
        s, 3, 10, 80, lqr_policy(s), input_path=Suppressor(config_from_params(suppressor))
    )
    check = compare_with_reference(rec, reference)
    assert check["missing"] == [] and check["max_abs_state_diff"] <= 1e-12
    for ref in reference:
        assert np.max(np.abs(rec.episode_commands("/quad/cmd_raw", ref.episode) - ref.u_pi)) <= 1e-12
        assert np.max(np.abs(rec.episode_commands("/quad/cmd", ref.episode) - ref.u_app)) <= 1e-12
    assert np.max(np.abs(reference[0].u_app - reference[0].u_pi)) > 1e-3  # the suppressor really acted
