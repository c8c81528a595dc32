"""Runtime changes never make the output jump (docs/RELIABILITY.md, round 3, items 2-4 and 8):
a new chain or a re-enabled one starts from the last output sent, a jerk-limited rate limiter
brakes in time, chains are bounded and parsed once, and a property test reconfigures the core
at random steps."""

import re
from pathlib import Path

import numpy as np
import pytest

from suppressor_node import chain as chain_module
from suppressor_node.chain import MAX_CHAIN_CHARS, MAX_STAGES, parse_chain
from suppressor_node.core import Suppressor, SuppressorConfig
from suppressor_node.filters import RateLimit, StageError, brake_cap

DT = 0.02


def _core(chain: str = "", dim: int = 1, **kw) -> Suppressor:
    s = Suppressor(SuppressorConfig(dim=dim, chain=chain, **kw))
    s.reset(0)
    return s


def _out(s: Suppressor, x: float) -> float:
    return float(s.step(np.array([x])).u_app[0])


def _swap(s: Suppressor, chain: str) -> None:
    """What the node does for a message type without episode counters (Twist)."""
    s.reconfigure(chain=chain)
    s.apply_chain_now()


def test_a_faster_rate_limit_set_mid_ramp_goes_on_from_the_last_output_within_its_limit():
    """Tried: a ramp at 1/s through rate_limit, then the chain changed to 2/s: the next output
    stepped 0.30 -> 1.0 (the new limiter let its first input pass)."""
    s = _core("[{type: rate_limit, max_increase: 1.0, max_decrease: 1.0}]")
    ys = [_out(s, 0.0)] + [_out(s, 1.0) for _ in range(15)]
    assert ys[-1] == pytest.approx(0.30)
    _swap(s, "[{type: rate_limit, max_increase: 2.0, max_decrease: 2.0}]")
    assert _out(s, 1.0) == pytest.approx(0.30 + 2.0 * DT)


def test_a_new_smoother_beta_mid_step_goes_on_from_the_filter_state():
    """Tried: beta 0.05 -> 0.06 in the chain mid-step: the output restarted at the raw input (1.0)."""
    s = _core("[{type: smoother, beta: 0.05}]")
    _out(s, 0.0)
    y = [_out(s, 1.0) for _ in range(15)][-1]
    assert y == pytest.approx(1 - 0.95**15)
    _swap(s, "[{type: smoother, beta: 0.06}]")
    assert _out(s, 1.0) == pytest.approx(0.94 * y + 0.06) == pytest.approx(0.5645, abs=1e-4)


def test_enabled_again_goes_on_from_what_was_sent_while_disabled():
    """Tried: beta 0.2, input 1.0, disabled while the input went to 0, enabled again: 0.8, 0.64,
    0.51 went out (the smoother's stale state)."""
    s = _core(beta=0.2)
    s.step(np.array([1.0]))
    s.reconfigure(enabled=False)
    assert _out(s, 0.0) == 0.0
    s.reconfigure(enabled=True)
    assert [_out(s, 0.0) for _ in range(3)] == [0.0, 0.0, 0.0]


def test_enabled_again_in_injection_mode_restarts_the_filtered_noise_from_zero():
    """While disabled no noise went out: the noise filter goes on from 0, not from its state."""
    from suppressor_node.core import NoiseConfig

    s = _core(beta=0.2, mode="injection", noise=NoiseConfig("white", 0.3), seed=5)
    for _ in range(20):
        s.step(np.array([0.0]))
    s.reconfigure(enabled=False)
    assert all(s.step(np.array([0.5])).u_app[0] == 0.5 for _ in range(3))  # the bypass
    s.reconfigure(enabled=True)
    res = s.step(np.array([0.5]))
    assert res.u_app[0] - 0.5 == pytest.approx(0.2 * res.eta[0], abs=1e-15)


def test_a_safe_command_then_a_new_chain_starts_from_the_safe_command_at_rest():
    s = _core("[{type: rate_limit, max_increase: 1.0, max_decrease: 1.0, max_jerk: 10.0}]")
    for _ in range(40):
        _out(s, 1.0 if _ else 0.0)
    s.sent_instead(np.array([0.0]))  # the watchdog sent 0.0
    _swap(s, "[{type: rate_limit, max_increase: 2.0, max_decrease: 2.0, max_jerk: 10.0}]")
    assert _out(s, 1.0) == pytest.approx(10.0 * DT * DT)  # from 0.0 at rest: one jerk step


def _rate_limited(x: np.ndarray, up: float, down: float, jerk: float) -> np.ndarray:
    rl = RateLimit("r", 1, DT, up, down, jerk)
    return np.array([float(rl(np.array([v]))[0]) for v in x])


def test_max_jerk_never_overshoots_a_step_it_approaches():
    """Tried: rate 2/s, jerk 5/s^2, step 0 -> 1: peak 1.36 (+36 %), oscillating for about 5 s."""
    y = _rate_limited(np.r_[0.0, np.ones(400)], 2.0, 2.0, 5.0)
    assert y.max() <= 1.0 and y[-1] == 1.0
    settle = int(np.argmax(y == 1.0))
    assert np.all(y[settle:] == 1.0)  # no oscillation once there
    du = np.diff(y)
    assert np.all(np.abs(du) <= 2.0 * DT + 1e-15) and np.all(np.abs(np.diff(du)) <= 5.0 * DT * DT + 1e-15)
    # braking only when it must: it reaches 1.0 within two steps of the jerk-limited optimum
    # (accelerate then brake symmetrically: 2 sqrt(1 / (5 dt^2)) steps)
    assert settle <= 2 * np.sqrt(1.0 / (5.0 * DT * DT)) + 2


def test_max_jerk_never_passes_ramps_and_steps_in_either_direction():
    rng = np.random.default_rng(7)
    for _ in range(60):  # 60 random ramps of up to 5000 steps each (200 took 45 s of the suite)
        up, down, jerk = 10 ** rng.uniform(-1, 1, 3)
        x0, target = rng.normal(), rng.normal() * 3
        n = int(rng.integers(1, 120))
        x = np.r_[np.linspace(x0, target, n), np.full(int(30 / np.sqrt(jerk * DT * DT)) + 200, target)]
        y = _rate_limited(x, up, down, jerk)
        ahead = y - x if target > x0 else x - y
        assert ahead.max() <= 0.0, (up, down, jerk, x0, target, ahead.max())  # never past the input
        du = np.diff(y)
        assert np.all(du <= up * DT + 1e-12) and np.all(du >= -down * DT - 1e-12)
        assert np.all(np.abs(np.diff(du)) <= jerk * DT * DT * (1 + 1e-9))


def test_the_braking_cap_is_the_largest_step_that_can_still_stop_in_time():
    def travel(v: float, j: float) -> float:
        total = 0.0
        while v > 0:
            total, v = total + v, v - j
        return total

    rng = np.random.default_rng(3)
    for _ in range(2000):
        j, d = 10 ** rng.uniform(-5, 0), 10 ** rng.uniform(-6, 1)
        v = float(brake_cap(np.array([d]), np.array([j]))[0])
        assert travel(v, j) <= d * (1 + 1e-9)
        assert travel(v * (1 + 1e-6), j) > d * (1 - 1e-9)


def test_the_docs_example_chain_is_accepted():
    """docs/suppressor.md's own example (0 per axis for a rate limit) was refused at start-up."""
    import yaml

    doc = (Path(__file__).resolve().parents[2] / "docs" / "suppressor.md").read_text()
    blocks = [yaml.safe_load(b) for b in re.findall(r"```yaml\n(.*?)```", doc, re.S)]
    params = next(b["suppressor"]["ros__parameters"] for b in blocks if "filter_chain" in str(b))
    assert params["message_type"] == "twist_stamped"
    chain = parse_chain(params["filter_chain"], 6, params["step_period"])
    limit = next(s for s in chain.stages if isinstance(s, RateLimit))
    assert limit.up[1] == 0.0  # that axis cannot increase
    y = [chain(np.full(6, v)) for v in (0.0, 1.0, 1.0, 1.0)]
    assert y[-1][1] == 0.0 and y[-1][0] > 0.0


def test_chains_are_bounded_in_stages_and_size_and_quote_only_an_excerpt():
    many = "[" + ", ".join(["{type: clamp, min: -1, max: 1}"] * (MAX_STAGES + 1)) + "]"
    with pytest.raises(StageError, match=f"of {MAX_STAGES + 1} stages refused: at most {MAX_STAGES}"):
        parse_chain(many, 2, DT)
    parse_chain("[" + ", ".join(["{type: clamp, min: -1, max: 1}"] * MAX_STAGES) + "]", 2, DT)
    long = "[{type: clamp, min: -1, max: 1}" + " " * MAX_CHAIN_CHARS + "]"
    with pytest.raises(StageError, match=f"characters refused: at most {MAX_CHAIN_CHARS}") as big:
        parse_chain(long, 2, DT)
    assert len(str(big.value)) < 300
    # the alias bomb of 374 bytes that produced a 35.8 MB refusal
    bomb = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n" for p, c in zip("abcdefgh", "bcdefghi", strict=True)
    )
    with pytest.raises(StageError, match="YAML aliases") as alias:
        parse_chain(bomb, 2, DT)
    assert len(str(alias.value)) < 300
    nested = "[" * 50 + "]" * 50
    with pytest.raises(StageError) as deep:
        parse_chain(nested, 2, DT)
    assert len(str(deep.value)) < 300


def test_a_chain_text_is_parsed_once_however_often_the_configuration_changes():
    """Every config replace re-parsed the chain: a later enabled:=true blocked 3.4 s."""
    text = "[{type: lowpass, cutoff_hz: 4.0}, {type: rate_limit, max_increase: 2, max_decrease: 2}]"
    chain_module._parsed_text.cache_clear()
    s = _core(text)
    for k in range(20):
        s.reconfigure(enabled=bool(k % 2), chain=text)
        s.apply_chain_now()
        _out(s, 0.1 * k)
    s.reset(1)
    info = chain_module._parsed_text.cache_info()
    assert info.misses == 1 and info.hits > 20


# --- the property test -------------------------------------------------------------------


def _random_stage(rng: np.random.Generator, last: bool) -> dict:
    if last:
        st = {
            "type": "rate_limit",
            "max_increase": float(rng.uniform(0.5, 5)),
            "max_decrease": float(rng.uniform(0.5, 5)),
        }
        if rng.random() < 0.5:
            st["max_jerk"] = float(10 ** rng.uniform(0.5, 2.5))
        return st
    kind = rng.choice(["smoother", "lowpass", "deadband", "clamp", "rate_limit"])
    if kind == "smoother":
        return {"type": "smoother", "beta": float(rng.uniform(0.05, 1.0))}
    if kind == "lowpass":
        return {
            "type": "lowpass",
            "cutoff_hz": float(rng.uniform(0.5, 20)),
            "kind": str(rng.choice(["butterworth", "critical"])),
        }
    if kind == "deadband":
        return {"type": "deadband", "width": float(rng.uniform(0, 0.2))}
    if kind == "clamp":
        return {"type": "clamp", "min": float(rng.uniform(-3, -0.5)), "max": float(rng.uniform(0.5, 3))}
    return _random_stage(rng, last=True)


def _random_chain(rng: np.random.Generator) -> tuple[str, dict | None]:
    """A chain and its last stage when that is a rate limit (whose bounds the output keeps)."""
    n = int(rng.integers(0, 4))
    stages = [_random_stage(rng, last=False) for _ in range(n)]
    tail = _random_stage(rng, last=True) if rng.random() < 0.7 else None
    if tail is not None:
        stages.append(tail)
    return (chain_module.chain_text(stages) if stages else ""), tail  # "": the default smoother


class _Checked:
    """Every rate-limit stage's own law, checked at every call across holds."""

    def __init__(self, monkeypatch) -> None:
        self.calls = 0
        original = RateLimit.__call__

        def call(stage: RateLimit, x):
            before, du_before = (None, None) if stage.prev is None else (stage.prev.copy(), stage.du.copy())
            y = original(stage, x)
            if before is not None:
                du = y - before
                assert np.all(du <= stage.up + 1e-12) and np.all(du >= -stage.down - 1e-12), (du, stage.up)
                if stage.jerk is not None:
                    assert np.all(np.abs(du - du_before) <= stage.jerk * (1 + 1e-9) + 1e-15), (du, du_before)
            self.calls += 1
            return y

        monkeypatch.setattr(RateLimit, "__call__", call)


@pytest.mark.parametrize("seed", range(40))
def test_random_runtime_reconfiguration_never_makes_the_output_jump(seed, monkeypatch):
    """Random chains, enables, betas and safe-command stops at random steps: the output is
    finite, each rate-limit stage keeps its law at every step, and the output sent never
    jumps beyond what the active chain's last rate limit allows (enabled false, the one
    bypass, sends u_pi; a safe command is the watchdog's, and the chain then starts from it)."""
    rng = np.random.default_rng(seed)
    checked = _Checked(monkeypatch)
    mode = "command" if seed % 4 else "injection"
    chain, tail = _random_chain(rng)
    s = Suppressor(SuppressorConfig(dim=2, mode=mode, chain=chain, noise=_noise(mode), seed=seed))
    s.reset(0)
    x = np.zeros(2)
    prev_out, prev_du, enabled, rest, changes = None, None, True, False, 0
    for _k in range(400):
        event = rng.random()
        changes += event < 0.06
        if event < 0.03:
            chain, tail = _random_chain(rng)
            _swap(s, chain)
        elif event < 0.05:
            enabled = not enabled
            s.reconfigure(enabled=enabled)
        elif event < 0.06 and not chain:
            s.reconfigure(beta=float(rng.uniform(0.05, 1.0)))
        x = x + rng.normal(scale=0.05, size=2) + (rng.random() < 0.05) * rng.normal(scale=2.0, size=2)
        if rng.random() < 0.02 and mode == "command":  # the watchdog sends a safe command instead
            safe = rng.normal(size=2)
            s.sent_instead(safe)
            prev_out, prev_du, rest = safe, None, True
            continue
        res = s.step(x)
        assert np.all(np.isfinite(res.u_app))
        out = res.u_app if mode == "command" else res.u_app - res.u_pi
        if not enabled:
            assert np.array_equal(res.u_app, res.u_pi)  # the bypass
        elif tail is not None and prev_out is not None:
            du = out - prev_out
            up, down = tail["max_increase"] * DT, tail["max_decrease"] * DT
            assert np.all(du <= up + 1e-9) and np.all(du >= -down - 1e-9), (_k, du, up, down)
            jerk = tail.get("max_jerk")
            if jerk is not None:
                ref = np.zeros(2) if rest or prev_du is None else np.clip(prev_du, -down, up)
                assert np.all(np.abs(du - ref) <= jerk * DT * DT * (1 + 1e-6) + 1e-9), (_k, du, ref)
        prev_du = None if prev_out is None else out - prev_out
        prev_out, rest = out, False
    assert changes > 0 and (checked.calls > 0 or tail is None)  # it did reconfigure, and limit


def _noise(mode: str):
    from suppressor_node.core import NoiseConfig

    return NoiseConfig("white", 0.3) if mode == "injection" else NoiseConfig()
