"""Planar-quadrotor model: equilibrium, free fall, symmetry, RK4 order, Jacobians."""

import numpy as np
import pytest

from quad_sim.model import (
    QuadParams,
    discretize_zoh,
    dynamics,
    dynamics_thrust,
    jacobians_continuous,
    jacobians_rk4,
    rk4_step,
    rk4_step_thrust,
    rotor_thrusts,
)
from quad_sim.scenarios import SCENARIOS

PLANTS = [s.plant for s in SCENARIOS.values()]


@pytest.mark.parametrize("p", PLANTS, ids=list(SCENARIOS))
def test_hover_is_an_exact_equilibrium(p):
    x = np.zeros(6)
    assert np.array_equal(dynamics(x, np.zeros(2), p), np.zeros(6))
    for _ in range(1000):
        x = rk4_step(x, np.zeros(2), p, 0.02)
    assert np.array_equal(x, np.zeros(6))
    # hover holds at any position, not only the origin
    x0 = np.array([3.0, -2.0, 0.0, 0.0, 0.0, 0.0])
    assert np.array_equal(rk4_step(x0, np.zeros(2), p, 0.02), x0)


def test_free_fall_under_zero_thrust_is_exact():
    p = QuadParams()
    x = np.array([0.3, 10.0, 0.4, 1.5, 2.0, 0.0])
    dt, n = 0.02, 100
    assert np.array_equal(dynamics_thrust(x, np.zeros(2), p)[3:], [0.0, -p.gravity, 0.0])
    for _ in range(n):
        x = rk4_step_thrust(x, np.zeros(2), p, dt)
    t = n * dt
    # ballistic flight: RK4 is exact for a quadratic trajectory
    assert x[0] == pytest.approx(0.3 + 1.5 * t, abs=1e-12)
    assert x[1] == pytest.approx(10.0 + 2.0 * t - 0.5 * p.gravity * t * t, abs=1e-12)
    assert x[2] == pytest.approx(0.4, abs=1e-15)
    assert x[4] == pytest.approx(2.0 - p.gravity * t, abs=1e-12)


def test_thrust_mapping_and_limits():
    p = QuadParams(mass=1.0, gravity=10.0, max_thrust=8.0)
    assert p.hover_thrust == 5.0 and p.thrust_gain == 3.0 and p.min_thrust == 2.0
    assert np.allclose(rotor_thrusts(np.array([-1.0, 1.0]), p), [2.0, 8.0])
    assert np.allclose(rotor_thrusts(np.array([-7.0, 3.0]), p), [2.0, 8.0])  # saturation


@pytest.mark.parametrize(
    "bad",
    [
        dict(mass=0.0),
        dict(inertia=-1.0),
        dict(max_thrust=4.0),
        dict(max_thrust=11.0),
        dict(gravity=float("nan")),
    ],
)
def test_invalid_params_are_refused_with_the_value(bad):
    with pytest.raises(ValueError) as err:
        QuadParams(**bad)
    assert list(bad)[0] in str(err.value)


def test_left_right_mirror_symmetry():
    p = SCENARIOS["agile_pitch"].plant
    mirror = np.diag([-1.0, 1.0, -1.0, -1.0, 1.0, -1.0])
    rng = np.random.default_rng(3)
    x = rng.normal(size=6) * 0.3
    xm = mirror @ x
    for _ in range(200):
        u = rng.uniform(-1, 1, size=2)
        x = rk4_step(x, u, p, 0.02)
        xm = rk4_step(xm, u[::-1], p, 0.02)
        assert np.allclose(mirror @ x, xm, rtol=0, atol=1e-12)


def test_rk4_converges_at_fourth_order():
    p = SCENARIOS["nominal_hover"].plant
    x0 = np.array([0.1, 0.2, 0.6, -0.5, 0.3, 2.0])
    u = np.array([0.4, -0.3])

    def integrate(dt, t_end=0.5):
        x = x0
        for _ in range(round(t_end / dt)):
            x = rk4_step(x, u, p, dt)
        return x

    exact = integrate(0.5 / 4096)
    errs = [np.linalg.norm(integrate(0.5 / n) - exact) for n in (16, 32, 64)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 3.8) and np.all(orders < 4.3), orders


def test_vectorised_fleet_matches_single_vehicle_bitwise():
    p = SCENARIOS["heavy_payload"].plant
    rng = np.random.default_rng(0)
    xs, us = rng.normal(size=(5, 6)), rng.uniform(-1, 1, size=(5, 2))
    batch = rk4_step(xs, us, p, 0.02)
    for i in range(5):
        assert np.array_equal(batch[i], rk4_step(xs[i], us[i], p, 0.02))


def test_single_vehicle_fast_path_is_bitwise_rk4_step():
    from quad_sim.model import rk4_step_single

    rng = np.random.default_rng(1)
    for sc in SCENARIOS.values():
        for _ in range(2000):
            x = rng.normal(size=6) * rng.choice([1e-3, 1.0, 30.0])
            u = rng.uniform(-1.5, 1.5, size=2)  # saturation included
            assert np.array_equal(rk4_step_single(x, u, sc.plant, sc.dt), rk4_step(x, u, sc.plant, sc.dt))


def _fd(fun, z, eps=1e-6):
    cols = []
    for i in range(z.size):
        dz = np.zeros_like(z)
        dz[i] = eps
        cols.append((fun(z + dz) - fun(z - dz)) / (2 * eps))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("p", PLANTS, ids=list(SCENARIOS))
def test_continuous_jacobians_match_finite_differences(p):
    rng = np.random.default_rng(1)
    for _ in range(5):
        x, u = rng.normal(size=6) * 0.5, rng.uniform(-0.9, 0.9, size=2)
        a, b = jacobians_continuous(x, u, p)
        assert np.allclose(a, _fd(lambda z, u=u: dynamics(z, u, p), x), atol=1e-6)
        assert np.allclose(b, _fd(lambda v, x=x: dynamics(x, v, p), u), atol=1e-6)


@pytest.mark.parametrize("p", PLANTS, ids=list(SCENARIOS))
def test_rk4_jacobians_match_finite_differences(p):
    rng = np.random.default_rng(2)
    dt = 0.02
    for _ in range(5):
        x, u = rng.normal(size=6) * 0.5, rng.uniform(-0.9, 0.9, size=2)
        a, b = jacobians_rk4(x, u, p, dt)
        assert np.allclose(a, _fd(lambda z, u=u: rk4_step(z, u, p, dt), x), atol=1e-8)
        assert np.allclose(b, _fd(lambda v, x=x: rk4_step(x, v, p, dt), u), atol=1e-8)


def test_saturated_input_has_zero_input_jacobian():
    p = QuadParams()
    _, b = jacobians_continuous(np.zeros(6), np.array([1.5, 0.0]), p)
    assert np.all(b[:, 0] == 0) and np.any(b[:, 1] != 0)


def test_zoh_and_rk4_discretisations_agree_at_hover():
    p = SCENARIOS["nominal_hover"].plant
    a, b = jacobians_continuous(np.zeros(6), np.zeros(2), p)
    ad_zoh, bd_zoh = discretize_zoh(a, b, 0.02)
    ad, bd = jacobians_rk4(np.zeros(6), np.zeros(2), p, 0.02)
    # at hover the linearisation is nilpotent (A^4 = 0), so RK4's 4th-order Taylor series of expm is exact
    assert np.allclose(ad, ad_zoh, atol=1e-14) and np.allclose(bd, bd_zoh, atol=1e-12)
