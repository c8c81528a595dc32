"""Offline analysis on synthetic bags with known statistics; damaged bags; the fast decoder."""

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from synthetic import typestore, write_run

from analyzer_node import metrics
from analyzer_node.bag import recover_bag
from analyzer_node.graph_bags.analysis import analyze
from analyzer_node.graph_bags.episodes import iter_episodes
from analyzer_node.graph_bags.records import load_run
from analyzer_node.statistics import bootstrap_ci
from planar_quad_common.cdr import decode_command, decode_state
from planar_quad_msgs.msg import PlanarQuadState, RotorCommand

E, T = 6, 20


def _arrays(seed, scale):
    rng = np.random.default_rng(seed)
    states = rng.normal(size=(E, T + 1, 6))
    u_pi = rng.normal(size=(E, T, 2)) * 0.3
    u_app = u_pi + scale * rng.normal(size=(E, T, 2))
    return states, u_app, u_pi


def test_metrics_from_a_synthetic_bag_are_exactly_the_formulas(tmp_path):
    states, u_app, u_pi = _arrays(0, 0.1)
    write_run(tmp_path / "w", states, u_app, u_pi)
    eps = list(iter_episodes(tmp_path / "w"))
    assert [e.episode for e in eps] == list(range(E))
    for e in eps:
        m = e.metrics()
        assert m["trace_sigma_x"] == metrics.trace_state_covariance(states[e.episode][None])[0]
        assert m["peak_state_norm"] == metrics.peak_state_norm(states[e.episode][None])[0]
        assert m["action_var"] == metrics.action_variance(u_app[e.episode][None])[0]
        assert m["perturbation_var"] == metrics.action_variance((u_app - u_pi)[e.episode][None])[0]
    # and the formulas themselves on a case computed by hand
    x = np.zeros((1, 3, 1))
    x[0, 1:, 0] = [1.0, 3.0]
    assert metrics.trace_state_covariance(x)[0] == 1.0  # mean 2, deviations +-1, 1/T = 1/2


def test_paired_reductions_and_bootstrap(tmp_path):
    states, u_app, u_pi = _arrays(1, 0.2)
    states_f = states * 0.5  # covariance shrinks by 4, peak norm by 2
    u_app_f = u_pi + (u_app - u_pi) * 0.5
    write_run(tmp_path / "white", states, u_app, u_pi, condition="white", beta=1.0)
    write_run(tmp_path / "filt", states_f, u_app_f, u_pi, condition="filtered", beta=0.5)
    rep = analyze([tmp_path / "white", tmp_path / "filt"], n_boot=500, seed=3)
    assert len(rep.groups) == 2 and all(g.n_episodes == E for g in rep.groups)
    (red,) = rep.reductions
    assert red.paired_episodes == E
    assert red.metrics["trace_sigma_x"].pooled_pct == pytest.approx(75.0, abs=1e-10)
    assert red.metrics["trace_sigma_x"].per_episode_pct == pytest.approx(75.0, abs=1e-10)
    assert red.metrics["peak_state_norm"].pooled_pct == pytest.approx(50.0, abs=1e-10)
    assert red.metrics["perturbation_var"].pooled_pct == pytest.approx(75.0, abs=1e-10)
    w = np.array([metrics.action_variance(u_app[e][None])[0] for e in range(E)])
    f = np.array([metrics.action_variance(u_app_f[e][None])[0] for e in range(E)])
    assert red.metrics["action_var"].pooled_pct == pytest.approx(
        100 * (w.mean() - f.mean()) / w.mean(), rel=1e-12
    )
    g = next(g for g in rep.groups if g.condition == "white")
    lo, hi = g.metrics["trace_sigma_x"].ci95
    assert lo <= g.metrics["trace_sigma_x"].mean <= hi
    assert bootstrap_ci(np.ones(10)) == (1.0, 1.0)


def test_a_bootstrap_too_large_for_one_draw_is_drawn_by_blocks_with_the_same_result():
    """A bag of 10^4 episodes at 2000 resamples: 160 MB of indices at once before, blocks now."""
    v = np.random.default_rng(1).normal(size=5003)
    idx = np.random.default_rng(3).integers(0, v.size, size=(900, v.size))
    a = (1 - 0.95) / 2
    lo, hi = np.quantile(v[idx].mean(axis=1), [a, 1 - a])
    assert bootstrap_ci(v, n_boot=900, seed=3) == (float(lo), float(hi))


def test_fast_decoder_matches_rosbags_for_any_frame_id_length():
    store = typestore(*("PlanarQuadState", "RotorCommand"))
    rng = np.random.default_rng(0)
    for frame in ("", "a", "ab", "abc", "nominal_hover", "payload_mismatch", "x" * 37):
        s = PlanarQuadState(episode=int(rng.integers(0, 2**32)), step=7, terminal=bool(rng.integers(2)))
        s.header.frame_id, s.header.stamp.sec = frame, -3
        s.state = rng.normal(size=6)
        raw = serialize_message(s)
        ref = store.deserialize_cdr(raw, "planar_quad_msgs/msg/PlanarQuadState")
        e, k, term, x = decode_state(raw)
        assert (e, k, term) == (ref.episode, ref.step, ref.terminal) and np.array_equal(x, ref.state)
        c = RotorCommand(episode=3, step=9)
        c.header.frame_id = frame
        c.u = rng.normal(size=2)
        e, k, u = decode_command(serialize_message(c))
        assert (e, k) == (3, 9) and np.array_equal(u, c.u)


def _analyze_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "analyzer_node.analyze_cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_missing_metadata_is_read_from_the_raw_stream(tmp_path):
    states, u_app, u_pi = _arrays(2, 0.1)
    write_run(tmp_path / "b", states, u_app, u_pi)
    (tmp_path / "b" / "metadata.yaml").unlink()
    out = _analyze_cli(tmp_path / "b", "--out", tmp_path / "r", "--bootstrap", "50")
    assert out.returncode == 0 and "Traceback" not in out.stderr
    rep = json.loads((tmp_path / "r" / "report.json").read_text())
    assert rep["bags"][0]["recovered"] and rep["groups"][0]["n_episodes"] == E
    with pytest.raises(ValueError, match="metadata.yaml is missing"):
        load_run(tmp_path / "b")


def test_truncated_bag_gives_what_was_flushed_and_a_clear_error(tmp_path):
    states, u_app, u_pi = _arrays(3, 0.1)
    w = write_run(tmp_path / "b", states, u_app, u_pi, chunk_messages=50, close=False)  # as if killed
    w.flush()
    mcap = next((tmp_path / "b").glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: int(len(data) * 0.7)])  # and cut inside a chunk
    out = _analyze_cli(tmp_path / "b", "--out", tmp_path / "r", "--bootstrap", "50")
    assert "Traceback" not in out.stderr, out.stderr
    rep = json.loads((tmp_path / "r" / "report.json").read_text())
    bag = rep["bags"][0]
    assert bag["recovered"] and "stream ends early" in bag["error"]
    assert 2 <= rep["groups"][0]["n_episodes"] < E  # the complete episodes before the cut
    assert "warning" in out.stderr and "stream ends early" in out.stderr
    res = recover_bag(tmp_path / "b", tmp_path / "fixed")
    assert not res["complete"] and res["recovered"] > 0.6 * (E * (3 * T + 1) + 2 * E)
    run = load_run(tmp_path / "fixed")  # a valid bag again, readable by rosbags
    assert len(run.states) == res["topics"]["/quad/state"]
    with pytest.raises(ValueError, match="already exists"):
        recover_bag(tmp_path / "b", tmp_path / "fixed")


def test_garbage_and_missing_bags_are_reported_not_raised(tmp_path):
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "x.mcap").write_bytes(b"\x89MCAP0\r\n" + b"garbage" * 10)
    out = _analyze_cli(tmp_path / "junk", tmp_path / "absent", "--out", tmp_path / "r", "--bootstrap", "50")
    assert out.returncode == 1 and "Traceback" not in out.stderr
    assert "does not exist" in out.stderr and "junk" in out.stderr
    states, u_app, u_pi = _arrays(4, 0.1)
    write_run(tmp_path / "good", states, u_app, u_pi)
    shutil.copytree(tmp_path / "good", tmp_path / "good2")
    out = _analyze_cli(tmp_path / "junk", tmp_path / "good", "--out", tmp_path / "r2", "--bootstrap", "50")
    rep = json.loads((tmp_path / "r2" / "report.json").read_text())
    assert rep["groups"][0]["n_episodes"] == E  # the good bag is analysed despite the bad one


def test_two_level_bootstrap_resamples_training_seeds_then_rollouts():
    from analyzer_node.statistics import two_level_bootstrap

    rng = np.random.default_rng(2)
    groups = [(rng.normal(m, 1.0, 400),) for m in (0.0, 1.0, 2.0)]
    est, lo, hi = two_level_bootstrap(groups, lambda a: a.mean(-1), n_boot=2000, seed=1)
    assert est == pytest.approx(np.mean([g[0].mean() for g in groups]))
    # the seeds' spread dominates: the CI is far wider than the rollouts' own (1.96 / sqrt(1200))
    assert hi - lo > 1.0 and lo < est < hi
    one = two_level_bootstrap(groups[:1], lambda a: a.mean(-1), n_boot=2000, seed=1)
    assert one[2] - one[1] == pytest.approx(2 * 1.96 / np.sqrt(400), rel=0.15)
    # paired: a constant ratio has no spread at all
    w = rng.uniform(1, 2, 300)
    red = two_level_bootstrap([(w, 0.25 * w)], lambda a, b: 100 * (1 - b.mean(-1) / a.mean(-1)), 200)
    assert red == pytest.approx((75.0, 75.0, 75.0))
