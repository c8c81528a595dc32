"""Simulator + LQR policy as separate `ros2 run` processes reproduce the reference runner."""

import numpy as np
import pytest

from analyzer_node.bag_io import read_config
from analyzer_node.graph_run import GraphRunSpec, compare_with_reference, run_graph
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
