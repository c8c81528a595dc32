"""A filter chain through the graph: the recorded bags keep every stage's law, and equal the
in-process reference of the same chain (the recursion), one vehicle and fleet."""

import json

import numpy as np
import pytest

from analyzer_node.graph_bags.episodes import iter_episodes
from planar_quad_eval.graph.run import run_graph
from planar_quad_eval.graph.spec import GraphRunSpec
from policy_node.policies import load_policy
from quad_sim.reference import rollout_fleet, run_reference
from quad_sim.scenarios import get_scenario
from quad_sim.sim_core import fleet_slots
from suppressor_node.core import FleetSuppressor, Suppressor, config_from_params

pytestmark = pytest.mark.graph

DT = 0.02
UP, DOWN, JERK, WIDTH, LO, HI = 3.0, 5.0, 400.0, 0.05, -0.6, 0.45
#: Each chain ends in the stages whose laws the recorded output must show: rate limit then
#: clamp (one vehicle), clamp then deadband (fleet; the deadband keeps the clamp's bounds as
#: 0 lies inside them).
CHAINS = {
    "rate-clamp": [
        {"type": "lowpass", "cutoff_hz": 6.0},
        {"type": "deadband", "width": 0.02},
        {"type": "rate_limit", "max_increase": UP, "max_decrease": DOWN, "max_jerk": JERK},
        {"type": "clamp", "min": LO, "max": HI},
    ],
    "clamp-deadband": [
        {"type": "smoother", "tau": 0.05},
        {"type": "clamp", "min": LO, "max": HI},
        {"type": "deadband", "width": WIDTH},
    ],
}


def _check_laws(name: str, u: np.ndarray) -> int:
    """u_app of one rollout, (T, 2): the last stages' laws hold at every step; returns how
    often the limit under test bound."""
    assert np.all(u >= LO - 1e-12) and np.all(u <= HI + 1e-12)  # clamp
    if name == "rate-clamp":
        du = np.diff(u, axis=0)  # the clamp after the rate limit only moves toward its bounds
        assert np.all(du <= UP * DT + 1e-12) and np.all(du >= -DOWN * DT - 1e-12)
        return int(np.sum(np.isclose(np.abs(du), UP * DT)))
    assert not np.any((np.abs(u) > 0) & (np.abs(u) < WIDTH))  # deadband: nothing inside but 0
    return int(np.sum(u == 0.0))


@pytest.mark.parametrize(
    ("name", "fleet_size"), [("rate-clamp", 0), ("clamp-deadband", 12)], ids=["one-vehicle", "fleet"]
)
def test_recorded_commands_keep_every_stages_law_and_equal_the_reference(tmp_path, name, fleet_size):
    sup = {
        "mode": "command",
        "beta": 1.0,
        "noise_kind": "white",
        "noise_std": 0.3,
        "seed": 4,
        "filter_chain": json.dumps(CHAINS[name]),
        "watchdog_timeout": 0.0,
    }
    spec = GraphRunSpec(
        scenario="nominal_hover",
        seeds=[1, 2] if fleet_size else None,
        seed=1,
        n_episodes=6,
        horizon=60,
        fleet_size=fleet_size,
        policy_params={"policy": "lqr"},
        suppressor=sup,
        condition="filtered",
    )
    res = run_graph(spec, tmp_path, timeout=120)
    assert res.ok, (res.exit_codes, res.problems)
    got = {(ep.run["seed"], ep.episode): ep for ep in iter_episodes(res.bag)}
    assert sorted(got) == sorted(spec.rollouts())
    sc = get_scenario("nominal_hover")
    pol = load_policy("lqr", sc)
    if fleet_size:
        refs = [
            r
            for batch in fleet_slots(spec.seeds, range(6), fleet_size)
            for r in rollout_fleet(sc, batch, 60, pol, FleetSuppressor(config_from_params(sup)))
        ]
    else:
        refs = run_reference(sc, 1, 6, 60, pol, Suppressor(config_from_params(sup)))
    hits = 0
    for ref in refs:
        ep = got[(ref.seed, ref.episode)]
        assert (
            np.max(np.abs(ep.u_app - ref.u_app)) <= 1e-12 and np.max(np.abs(ep.states - ref.states)) <= 1e-12
        )
        hits += _check_laws(name, ep.u_app)
    assert hits > 0  # the limit acted: its law was tested where it binds
