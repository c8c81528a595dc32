"""The filter chain's stages keep their laws, linear stages equal their state-space forms, and
the default chain is the paper's smoother bit for bit."""

import numpy as np
import pytest

from suppressor_node.chain import parse_chain
from suppressor_node.core import (
    BetaSmoother,
    FleetSuppressor,
    NoiseConfig,
    NoiseSource,
    Suppressor,
    SuppressorConfig,
)
from suppressor_node.filters import StageError, StateSpace

DT = 0.02


def _run_ss(ss: StateSpace, x: np.ndarray, z0: np.ndarray) -> np.ndarray:
    z, out = z0.copy(), []
    for xt in x:
        out.append(ss.c @ z + ss.d @ xt)
        z = ss.a @ z + ss.b @ xt
    return np.array(out)


def test_the_default_chain_is_the_papers_smoother_bit_for_bit():
    rng = np.random.default_rng(0)
    u = rng.normal(size=(60, 2))
    cfg = SuppressorConfig(beta=0.3, mode="command", noise=NoiseConfig("white", 0.1), seed=4)
    s, ref = Suppressor(cfg), BetaSmoother(0.3)
    src = NoiseSource(cfg.noise, 2, 4)
    src.reset(0)
    for k, uk in enumerate(u):
        assert np.array_equal(s(uk, 0, k), ref(uk + src.sample(k)))
    explicit = Suppressor(SuppressorConfig(beta=0.3, chain="[{type: smoother, beta: 0.3}]"))
    plain = Suppressor(SuppressorConfig(beta=0.3))
    assert all(np.array_equal(explicit(x, 0, k), plain(x, 0, k)) for k, x in enumerate(u))


def test_a_time_constant_maps_to_beta_by_the_exact_discretisation():
    chain = parse_chain("[{type: smoother, tau: 0.1}]", 1, DT)
    assert chain.stages[0].beta == pytest.approx(1 - np.exp(-DT / 0.1))


@pytest.mark.parametrize("kind", ["butterworth", "critical"])
def test_the_lowpass_has_unity_dc_gain_its_cutoff_at_minus_3_db_and_starts_at_rest(kind):
    from scipy import signal

    lp = parse_chain(f"[{{type: lowpass, cutoff_hz: 5.0, kind: {kind}}}]", 2, DT).stages[0]
    w, h = signal.freqz(lp.b, lp.a, worN=[0.0, 5.0], fs=1 / DT)
    assert abs(h[0]) == pytest.approx(1.0) and 20 * np.log10(abs(h[1])) == pytest.approx(-3.0103, abs=1e-3)
    const = np.array([0.4, -1.0])
    assert all(np.allclose(lp(const), const) for _ in range(5))


def test_linear_stages_equal_their_state_space_forms_alone_and_in_series():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(50, 2))
    text = "[{type: smoother, beta: 0.4}, {type: lowpass, cutoff_hz: 3.0}, {type: smoother, tau: 0.05}]"
    chain = parse_chain(text, 2, DT)
    ss = chain.state_space()
    # from rest at zero: the state-space run and the stages (held at zero) agree step by step
    chain.hold(np.zeros(2))
    y = np.array([chain(xt) for xt in x])
    assert np.allclose(_run_ss(ss, x, np.zeros(ss.a.shape[0])), y, atol=1e-12)
    assert ss.a.shape == (2 * (1 + 2 + 1), 2 * (1 + 2 + 1)) and chain.linear


def test_rate_limits_and_jerk_are_never_exceeded_and_hits_are_counted():
    chain = parse_chain(
        "[{type: rate_limit, max_increase: [1.0, 2.0], max_decrease: 3.0, max_jerk: 40.0}]", 2, DT
    )
    rng = np.random.default_rng(2)
    x = np.cumsum(rng.normal(scale=0.5, size=(200, 2)), axis=0)
    y = np.array([chain(xt) for xt in x])
    du = np.diff(y, axis=0)
    assert np.all(du <= np.array([1.0, 2.0]) * DT + 1e-12) and np.all(du >= -3.0 * DT - 1e-12)
    assert np.all(np.abs(np.diff(du, axis=0)) <= 40.0 * DT * DT + 1e-12)
    assert np.array_equal(y[0], x[0]) and chain.hits()["stage 0 (rate_limit)"] > 0


def test_deadband_and_clamp_laws():
    chain = parse_chain(
        "[{type: deadband, width: 0.1}, {type: clamp, min: [-1, -0.5], max: [1, 0.5]}]", 2, DT
    )
    for v, want in (([0.05, -0.09], [0, 0]), ([0.2, -0.3], [0.2, -0.3]), ([3.0, -2.0], [1.0, -0.5])):
        assert np.array_equal(chain(np.array(v)), want)
    assert chain.hits() == {"stage 0 (deadband)": 2, "stage 1 (clamp)": 2}
    assert not chain.linear and chain.state_space().a.shape == (0, 0)  # the limits are left out


def test_a_fleet_batch_filters_each_slot_as_one_vehicle():
    text = "[{type: lowpass, cutoff_hz: 4.0}, {type: rate_limit, max_increase: 5, max_decrease: 5}]"
    cfg = SuppressorConfig(beta=1.0, mode="command", noise=NoiseConfig("white", 0.2), chain=text)
    fleet = FleetSuppressor(cfg)
    slots = [(0, 3), (1, 7)]
    fleet.reset(slots)
    rng = np.random.default_rng(3)
    u = rng.normal(size=(30, 2, 2))
    out = np.array([fleet(u[k], k) for k in range(30)])
    for i, (seed, ep) in enumerate(slots):
        one = Suppressor(
            SuppressorConfig(beta=1.0, mode="command", noise=NoiseConfig("white", 0.2), seed=seed, chain=text)
        )
        assert np.array_equal(out[:, i], [one(u[k, i], ep, k) for k in range(30)])


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[{type: median}]", "stage 0: type 'median' unknown; expected one of smoother, lowpass"),
        (
            "[{type: smoother, beta: 0.5}, {type: smoother, beta: 1.5}]",
            "stage 1 (smoother): beta=1.5 is outside (0, 1]",
        ),
        ("[{type: smoother}]", "stage 0 (smoother): give exactly one of beta or tau"),
        (
            "[{type: lowpass, cutoff_hz: 30}]",
            "stage 0 (lowpass): cutoff_hz=30: expected a frequency in (0, 25)",
        ),
        (
            "[{type: rate_limit, max_increase: [1, 2, 3], max_decrease: 1}]",
            "max_increase=[1, 2, 3]: expected a number >= 0 or a list of 2",
        ),
        ("[{type: clamp, min: 1, max: -1}]", "stage 0 (clamp): min=1 exceeds max=-1"),
        ("[{type: deadband, widht: 0.1}]", "stage 0 (deadband): unknown key(s) widht; expected width"),
        ("{type: clamp}", "expected a list of stages"),
        ("[{type: smoother, beta: [", "filter_chain is not YAML"),
    ],
)
def test_a_bad_chain_is_refused_naming_the_stage_and_the_value(text, message):
    with pytest.raises(StageError) as exc:
        parse_chain(text, 2, DT)
    assert message in str(exc.value)
    with pytest.raises(ValueError, match="stage|filter_chain"):
        SuppressorConfig(chain=text)


def test_the_smoother_as_a_chain_gives_the_papers_augmented_loops_in_both_modes():
    from analyzer_node.loop.structure import (
        chain_injection_system,
        command_mode_noise_input,
        filtered_noise_system,
    )
    from policy_node.linearise import chain_command_closed_loop, closed_loop, command_mode_closed_loop
    from quad_sim.controllers import lqr_policy
    from quad_sim.scenarios import get_scenario

    sc = get_scenario("nominal_hover")
    loop = closed_loop(sc, lqr_policy(sc))
    f = parse_chain("[{type: smoother, beta: 0.3}]", 2, DT).state_space()
    a1, g1 = chain_injection_system(loop.a_cl, loop.b, f)
    a2, g2 = filtered_noise_system(loop.a_cl, loop.b, 0.3)
    assert np.allclose(a1, a2) and np.allclose(g1, g2)
    a3, g3 = chain_command_closed_loop(loop, f)
    assert np.allclose(a3, command_mode_closed_loop(loop, 0.3)) and np.allclose(
        g3, command_mode_noise_input(loop.b, 0.3)
    )


def test_the_chains_lyapunov_prediction_lies_inside_the_monte_carlo_ci_in_injection_mode():
    """The suppressor's own chain and noise (injection mode, u_pi = 0) driving the linearised
    nominal-hover loop: the ensemble covariance at T = 400 against dlyap of the augmented loop."""
    from analyzer_node.loop.structure import chain_injection_system, lyapunov_covariance
    from policy_node.linearise import closed_loop
    from quad_sim.controllers import lqr_policy
    from quad_sim.scenarios import get_scenario

    sc = get_scenario("nominal_hover")
    loop = closed_loop(sc, lqr_policy(sc))
    text = "[{type: lowpass, cutoff_hz: 4.0, kind: critical}, {type: smoother, tau: 0.05}]"
    cfg = SuppressorConfig(beta=1.0, mode="injection", noise=NoiseConfig("white", 0.1), chain=text)
    fleet, rollouts, horizon = FleetSuppressor(cfg), 1500, 400
    fleet.reset([(7, e) for e in range(rollouts)])
    x = np.zeros((rollouts, 6))
    for k in range(horizon):
        u = fleet(np.zeros((rollouts, 2)), k)
        x = x @ loop.a_cl.T + u @ loop.b.T
    ss = fleet.smoother.state_space()
    a_aug, g_aug = chain_injection_system(loop.a_cl, loop.b, ss)
    pred = float(np.trace(lyapunov_covariance(a_aug, g_aug, 0.01 * np.eye(2))[:6, :6]))
    rng = np.random.default_rng(0)
    boots = [np.trace(np.cov(x[rng.integers(0, rollouts, rollouts)].T)) for _ in range(400)]
    lo, hi = np.quantile(boots, [0.025, 0.975])
    assert lo <= pred <= hi, (lo, pred, hi)


@pytest.mark.parametrize(
    ("chain", "expected"),
    [  # issue 32 item 10: each was coerced (max: yes -> 1.0, beta: true -> 1.0, '0.5' -> 0.5)
        (
            "[{type: clamp, min: -1, max: yes}]",
            r"stage 0 \(clamp\): max=True: expected a number .* the boolean true",
        ),
        (
            "[{type: smoother, beta: true}]",
            r"stage 0 \(smoother\): beta=True: expected a number .* the boolean true",
        ),
        (
            "[{type: smoother, beta: '0.5'}]",
            r"stage 0 \(smoother\): beta='0.5': expected a number .* a string",
        ),
        ("[{type: rate_limit, max_increase: [1, '2'], max_decrease: 1}]", "max_increase=.*a list"),
    ],
)
def test_strings_and_booleans_where_numbers_belong_are_refused(chain, expected):
    from suppressor_node.chain import parse_chain
    from suppressor_node.filters import StageError

    with pytest.raises(StageError, match=expected):
        parse_chain(chain, 2, 0.02)
