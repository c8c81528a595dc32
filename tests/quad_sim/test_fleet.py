"""Fleet cores: every slot of a fleet is exactly the single-vehicle rollout it names."""

import numpy as np
import pytest

from quad_sim.controllers import lqr_policy, policy_batch
from quad_sim.reference import rollout, rollout_fleet
from quad_sim.scenarios import get_scenario
from quad_sim.sim_core import EpisodeSimulator, FleetSimulator, fleet_slots
from suppressor_node.core import FleetSuppressor, NoiseConfig, Suppressor, SuppressorConfig


def test_fleet_slots_are_seed_major_batches():
    assert fleet_slots([0, 2], range(3), 4) == [[(0, 0), (0, 1), (0, 2), (2, 0)], [(2, 1), (2, 2)]]
    with pytest.raises(ValueError, match="fleet_size must be >= 1"):
        fleet_slots([0], range(3), 0)


@pytest.mark.parametrize("scenario", ["nominal_hover", "agile_pitch"])
def test_fleet_simulator_equals_one_vehicle_per_slot(scenario):
    s = get_scenario(scenario)
    slots = [(0, 0), (0, 5), (3, 1), (7, 2)]
    fleet = FleetSimulator(s, horizon=30)
    xs = fleet.reset(slots)
    singles = [EpisodeSimulator(s, seed, 30) for seed, _ in slots]
    for sim, (_, e), x in zip(singles, slots, xs, strict=True):
        assert np.array_equal(sim.reset(e), x)
    rng = np.random.default_rng(1)
    while not fleet.done:
        u = rng.uniform(-0.3, 0.3, size=(len(slots), 2))
        xs = fleet.apply(u)
        for i, sim in enumerate(singles):
            assert np.array_equal(sim.apply(u[i]), xs[i])  # bit for bit
    assert fleet.active.all() and [fleet.steps_completed(i) for i in range(4)] == [30] * 4


def test_fleet_ends_a_slot_on_a_bad_command_or_a_bound_and_keeps_the_others():
    s = get_scenario("nominal_hover")
    fleet = FleetSimulator(s, horizon=10, state_limit=0.9)
    fleet.reset([(0, 0), (0, 1), (0, 2)])
    u = np.zeros((3, 2))
    u[1] = [np.nan, 0.0]
    frozen = fleet.states[1].copy()
    fleet.apply(u)
    assert list(fleet.active) == [True, False, True]
    assert "not finite" in fleet.reasons[1] and fleet.steps_completed(1) == 0
    assert np.array_equal(fleet.states[1], frozen)
    with pytest.raises(ValueError, match=r"expected \(3, 2\)"):
        fleet.apply(np.zeros((2, 2)))
    while not fleet.done:  # full differential thrust spins slot 0 out of the bound
        fleet.apply(np.array([[1.0, -1.0], [0.0, 0.0], [0.0, 0.0]]))
    assert not fleet.active[0] and "left the bound" in fleet.reasons[0]
    assert fleet.active[2] and fleet.steps_completed(2) == 10


def test_policy_batch_matches_single_calls():
    p = lqr_policy(get_scenario("heavy_payload"))
    xs = np.random.default_rng(0).normal(size=(5, 6))
    np.testing.assert_allclose(policy_batch(p, xs), np.stack([p(x) for x in xs]), rtol=0, atol=1e-14)


@pytest.mark.parametrize("mode", ["command", "injection"])
@pytest.mark.parametrize(
    "noise", [NoiseConfig("white", 0.1), NoiseConfig("ou", 0.2, 0.6)], ids=["white", "ou"]
)
def test_fleet_suppressor_slot_equals_single_suppressor(mode, noise):
    cfg = SuppressorConfig(beta=0.4, mode=mode, noise=noise)
    slots = [(0, 0), (1, 0), (1, 7)]
    fleet = FleetSuppressor(cfg)
    fleet.reset(slots)
    singles = []
    for seed, e in slots:
        one = Suppressor(SuppressorConfig(beta=0.4, mode=mode, noise=noise, seed=seed))
        one.reset(e)
        singles.append(one)
    rng = np.random.default_rng(2)
    for k in range(25):
        u = rng.normal(size=(3, 2))
        res = fleet.step(u, k)
        for i, one in enumerate(singles):
            r1 = one.step(u[i], k)
            assert np.array_equal(r1.eta, res.eta[i]) and np.array_equal(r1.u_app, res.u_app[i])
    with pytest.raises(ValueError, match=r"expected \(3, 2\)"):
        fleet.step(np.zeros((2, 2)))


def test_fleet_reference_equals_single_rollouts():
    s = get_scenario("payload_mismatch")
    p = lqr_policy(s)
    slots = [(4, 0), (4, 1), (5, 3)]
    fleet = rollout_fleet(s, slots, 40, p)
    for r in fleet:
        one = rollout(s, r.seed, r.episode, 40, p)
        assert r.status == one.status == "completed"
        np.testing.assert_allclose(r.states, one.states, rtol=0, atol=1e-12)
        np.testing.assert_allclose(r.u_app, one.u_app, rtol=0, atol=1e-12)
