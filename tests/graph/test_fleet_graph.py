"""Fleet mode through the real graph: every rollout of every batch equals the fleet reference."""

import numpy as np
import pytest

from analyzer_node.graph_bags.episodes import iter_episodes
from planar_quad_eval.graph.run import run_graph
from planar_quad_eval.graph.spec import GraphRunSpec
from policy_node.policies import load_policy
from quad_sim.reference import rollout_fleet
from quad_sim.scenarios import get_scenario
from quad_sim.sim_core import fleet_slots
from suppressor_node.core import FleetSuppressor, config_from_params

pytestmark = pytest.mark.graph


@pytest.mark.parametrize(
    "policy, suppressor, fleet_size",
    [
        ("torchscript", {"mode": "injection", "beta": 0.85, "noise_kind": "white", "noise_std": 0.1}, 12),
        (
            "lqr",
            {"mode": "command", "beta": 0.5, "noise_kind": "ou", "noise_std": 0.2, "noise_correlation": 0.7},
            5,
        ),
        ("lqr", None, 12),
    ],
    ids=["ppo-injection-one-batch", "lqr-command-three-batches", "lqr-no-suppressor"],
)
def test_fleet_graph_equals_fleet_reference(tmp_path, policy, suppressor, fleet_size):
    spec = GraphRunSpec(
        scenario="agile_pitch",
        seeds=[2, 5],
        n_episodes=6,
        horizon=50,
        fleet_size=fleet_size,
        policy_params={"policy": policy},
        suppressor=suppressor,
        condition="filtered",
    )
    result = run_graph(spec, tmp_path, timeout=120)
    assert result.ok, (result.exit_codes, result.logs)
    got = {(ep.run["seed"], ep.episode): ep for ep in iter_episodes(result.bag)}
    assert sorted(got) == sorted(spec.rollouts())
    s = get_scenario("agile_pitch")
    pol = load_policy(policy, s)
    for batch in fleet_slots(spec.seeds, range(spec.n_episodes), fleet_size):
        path = FleetSuppressor(config_from_params(suppressor)) if suppressor else None
        for ref in rollout_fleet(s, batch, 50, pol, path):
            ep = got[(ref.seed, ref.episode)]
            assert ep.status == "completed"
            assert np.max(np.abs(ep.states - ref.states)) <= 1e-12
            assert np.max(np.abs(ep.u_app - ref.u_app)) <= 1e-12
            if suppressor:
                assert np.max(np.abs(ep.u_pi - ref.u_pi)) <= 1e-12
            assert ep.run["beta"] == (suppressor or {}).get("beta", 1.0)
