"""Suppressor core: the paper's recursion exactly, both modes, seeded noise streams."""

import numpy as np
import pytest

from planar_quad_common.seeding import STREAM_NOISE, episode_rng
from suppressor_node.core import (
    BetaSmoother,
    FleetNoise,
    NoiseConfig,
    NoiseSource,
    Suppressor,
    SuppressorConfig,
    stationary_variance_ratio,
)


@pytest.mark.parametrize("beta", [0.05, 0.3, 0.85, 1.0])
def test_impulse_response_is_beta_times_one_minus_beta_to_the_k(beta):
    f = BetaSmoother(beta)
    f(np.zeros(3))  # u_app_0 = u_raw_0 = 0
    out = np.array([f(np.array([1.0, 0.0, -2.0]) if k == 0 else np.zeros(3)) for k in range(40)])
    expected = beta * (1 - beta) ** np.arange(40)
    assert np.allclose(out[:, 0], expected, rtol=1e-13, atol=0)
    assert np.allclose(out[:, 2], -2 * expected, rtol=1e-13, atol=0)
    assert np.all(out[:, 1] == 0)


@pytest.mark.parametrize("beta", [0.2, 0.85])
def test_step_response_and_first_sample_initialisation(beta):
    f = BetaSmoother(beta)
    assert f(np.array([5.0]))[0] == 5.0  # u_app_0 = u_raw_0, no start-up transient
    f.reset()
    f(np.array([0.0]))
    out = np.array([f(np.array([1.0]))[0] for _ in range(30)])
    assert np.allclose(out, 1 - (1 - beta) ** np.arange(1, 31), rtol=1e-13, atol=1e-15)


def test_beta_one_is_an_exact_passthrough_in_both_modes():
    rng = np.random.default_rng(0)
    u = rng.normal(size=(200, 2))
    for mode in ("command", "injection"):
        s = Suppressor(SuppressorConfig(beta=1.0, mode=mode, noise=NoiseConfig("white", 0.1), seed=4))
        s.reset(0)
        for k in range(200):
            r = s.step(u[k])
            assert np.array_equal(r.u_app, r.u_raw) and np.array_equal(r.u_raw, u[k] + r.eta)


def test_injection_mode_without_noise_returns_the_policy_command_exactly():
    rng = np.random.default_rng(1)
    for noise in (NoiseConfig("none", 0.0), NoiseConfig("white", 0.0), NoiseConfig("ou", 0.0, 0.5)):
        s = Suppressor(SuppressorConfig(beta=0.3, mode="injection", noise=noise))
        s.reset(0)
        for _ in range(100):
            u = rng.normal(size=2)
            assert np.array_equal(s.step(u).u_app, u)


def test_command_mode_is_the_papers_recursion_on_u_pi_plus_eta():
    s = Suppressor(SuppressorConfig(beta=0.85, mode="command", noise=NoiseConfig("white", 0.2), seed=9))
    s.reset(3)
    u = np.random.default_rng(2).normal(size=(50, 2))
    prev = None
    for k in range(50):
        r = s.step(u[k])
        expect = r.u_raw if prev is None else (1 - 0.85) * prev + 0.85 * r.u_raw
        assert np.array_equal(r.u_app, expect)
        prev = r.u_app


@pytest.mark.parametrize("beta", [0.15, 0.5, 0.85])
def test_stationary_variance_ratio_for_white_input(beta):
    rng = np.random.default_rng(11)
    w = rng.standard_normal((200_000, 2))
    f = BetaSmoother(beta)
    y = np.array([f(x) for x in w])[1000:]
    ratio = y.var(axis=0).mean() / w.var(axis=0).mean()
    # the filtered series is correlated: its variance estimate has relative std about
    # sqrt(2 (1 + a^2) / ((1 - a^2) n)) with a = 1 - beta; allow 4 of those
    a, n = 1 - beta, 2 * len(y)
    tol = 4 * np.sqrt(2 * (1 + a * a) / ((1 - a * a) * n))
    assert ratio == pytest.approx(stationary_variance_ratio(beta), rel=tol)
    assert stationary_variance_ratio(0.85) == pytest.approx(0.85 / 1.15)


def test_reset_at_episode_boundaries():
    s = Suppressor(SuppressorConfig(beta=0.2, mode="command"))
    s.reset(0)
    for _ in range(10):
        s.step(np.ones(2))
    s.reset(1)
    assert np.array_equal(s.step(np.array([-3.0, 4.0])).u_app, [-3.0, 4.0])  # no memory of episode 0
    # the reference-runner interface resets by itself when the episode changes
    s(np.ones(2), 1, 1)
    assert np.array_equal(s(np.array([7.0, 7.0]), 2, 0), [7.0, 7.0])


def test_paired_conditions_share_the_noise_realisation():
    cfgs = [
        SuppressorConfig(beta=b, mode=m, noise=NoiseConfig("white", 0.1), seed=5)
        for b in (1.0, 0.3)
        for m in ("command", "injection")
    ]
    etas = []
    for c in cfgs:
        s = Suppressor(c)
        s.reset(7)
        etas.append(np.array([s.step(np.zeros(2)).eta for _ in range(80)]))
    for e in etas[1:]:
        assert np.array_equal(e, etas[0])
    other = Suppressor(cfgs[0])
    other.reset(8)
    assert not np.array_equal(other.step(np.zeros(2)).eta, etas[0][0])  # another episode, another stream
    # the underlying standard normals are also shared across noise kinds and levels
    a, b = NoiseSource(NoiseConfig("white", 0.1), 2, 5), NoiseSource(NoiseConfig("white", 0.2), 2, 5)
    a.reset(7)
    b.reset(7)
    assert np.allclose(2 * a.sample(), b.sample(), rtol=1e-15)


def test_noise_for_a_skipped_step_keeps_alignment_with_the_step_index():
    a, b = NoiseSource(NoiseConfig("white", 1.0), 2, 0), NoiseSource(NoiseConfig("white", 1.0), 2, 0)
    a.reset(0)
    b.reset(0)
    seq = [a.sample() for _ in range(5)]
    assert np.array_equal(b.sample(0), seq[0]) and np.array_equal(b.sample(3), seq[3])
    with pytest.raises(ValueError, match="already drawn"):
        b.sample(2)


def test_ou_noise_has_the_documented_variance_and_correlation():
    src = NoiseSource(NoiseConfig("ou", 0.2, 0.9), 1, 3)
    xs = []
    for e in range(400):
        src.reset(e)
        xs.append([src.sample()[0] for _ in range(100)])
    x = np.array(xs)
    assert x.std() == pytest.approx(0.2, rel=0.03)
    lag1 = np.mean(x[:, 1:] * x[:, :-1]) / x.var()
    assert lag1 == pytest.approx(0.9, abs=0.02)


@pytest.mark.parametrize(
    "bad, match",
    [
        (dict(beta=0.0), r"beta=0.0 is outside \(0, 1\]"),
        (dict(beta=1.2), r"beta=1.2 is outside \(0, 1\]"),
        (dict(mode="both"), "mode 'both' unknown"),
    ],
)
def test_bad_configuration_is_refused_naming_the_value(bad, match):
    with pytest.raises(ValueError, match=match):
        SuppressorConfig(**bad)


@pytest.mark.parametrize(
    "bad, match",
    [
        (dict(kind="pink"), "noise kind 'pink' unknown"),
        (dict(kind="white", std=-0.1), r"noise std=-0.1 must be a finite number >= 0"),
        (dict(kind="ou", std=0.1, correlation=1.0), r"correlation=1.0 must lie in \[0, 1\)"),
    ],
)
def test_bad_noise_is_refused_naming_the_value(bad, match):
    with pytest.raises(ValueError, match=match):
        NoiseConfig(**bad)


def test_wrong_length_command_is_refused_by_the_core():
    s = Suppressor(SuppressorConfig())
    s.reset(0)
    with pytest.raises(ValueError, match=r"shape \(3,\), expected \(2,\)"):
        s.step(np.zeros(3))


def test_runtime_beta_change_applies_next_step_and_mode_change_next_episode():
    s = Suppressor(SuppressorConfig(beta=0.5, mode="command"))
    s.reset(0)
    s.step(np.zeros(2))
    s.reconfigure(beta=1.0, mode="injection")
    assert np.array_equal(s.step(np.ones(2)).u_app, np.ones(2))  # beta 1 now
    assert s.config.mode == "command"
    s.reset(1)
    assert s.config.mode == "injection"


def one_at_a_time(cfg, dim, seed, episode, steps):
    """A slot's eta written out: its stream's normals drawn one step at a time, every step
    (skipped ones too), white or AR(1) from the first draw on, nothing drawn without noise."""
    rng = episode_rng(seed, episode, STREAM_NOISE)
    out, prev = {}, np.zeros(dim)
    for k in range(max(steps) + 1):
        if cfg.kind == "none" or cfg.std == 0.0:
            out[k] = np.zeros(dim)
            continue
        w = rng.standard_normal(dim)
        if cfg.kind == "white" or k == 0:
            prev = cfg.std * w
        else:
            prev = cfg.correlation * prev + np.sqrt(1.0 - cfg.correlation**2) * cfg.std * w
        out[k] = prev
    return out


@pytest.mark.parametrize(
    ("kind", "std", "rho"), [("white", 0.1, 0.0), ("ou", 0.2, 0.7), ("none", 0.1, 0.0), ("white", 0.0, 0.0)]
)
def test_a_fleets_noise_is_each_slots_own_stream_drawn_one_step_at_a_time_bit_for_bit(kind, std, rho):
    """Drawn by blocks for every slot at once (the fleet path; one vehicle's NoiseSource is a
    fleet of one), equal to each slot's stream drawn step by step, across block boundaries and
    with skipped steps."""
    cfg = NoiseConfig(kind, std, rho)
    slots = [(0, 3), (2, 0), (0, 4), (7, 11)]
    steps = [0, 1, 2, 5, *range(6, 40), 47, 48, 80]  # skips, and past several blocks of 16
    fleet = FleetNoise(cfg, 2, slots)
    single = []
    for seed, episode in slots:
        src = NoiseSource(cfg, 2, seed)
        src.reset(episode)
        single.append(src)
    want = [one_at_a_time(cfg, 2, seed, episode, steps) for seed, episode in slots]
    for step in steps:
        expected = np.stack([w[step] for w in want])
        assert np.array_equal(fleet.sample(step), expected)
        assert np.array_equal(np.stack([s.sample(step) for s in single]), expected)
    with pytest.raises(ValueError, match="already drawn"):
        fleet.sample(3)
