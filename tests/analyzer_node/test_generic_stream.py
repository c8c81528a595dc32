"""The generic analysis streamed: the episode assembler against whole-stream alignment made here
(every rule, chunk boundaries anywhere, commands written late), its memory bounded by an episode,
and the fit from episodes' R factors against ``lstsq`` on the stacked transitions."""

import control
import numpy as np
import pytest
from test_any_bag import SPEC, A, plant, write_mcap

import analyzer_node.foreign.analysis as generic
from analyzer_node.foreign.analysis import GenericSpec, analyze_bag
from analyzer_node.foreign.episodes import Episodes
from analyzer_node.loop.identify import Transitions, TransitionSet, fit_transitions, transitions
from analyzer_node.loop.structure import dlyap, kreiss_constant, kreiss_refined


def whole_stream(ts, xs, tc, uc, rule, starts=()):
    """The alignment and episode rules on whole arrays (the module docstring's, written out)."""
    idx = np.searchsorted(tc, ts[1:], side="right") - 1
    first = int(np.argmax(idx >= 0))
    x, u, t = xs[first:], uc[idx[first:]], ts[first:]
    kind, _, arg = rule.partition(":")
    n = len(t)
    if kind == "gap":
        cuts = [0, *(np.nonzero(np.diff(t) > float(arg) * 1e9)[0] + 1).tolist(), n]
    elif kind == "window":
        cuts = sorted({*range(0, n, int(arg) + 1), n})
    else:
        cuts = sorted({0, *np.searchsorted(t, np.asarray(starts, dtype=np.int64)).tolist(), n})
    return [(x[a:b], u[a : b - 1]) for a, b in zip(cuts[:-1], cuts[1:], strict=True) if b - a >= 3]


def streams(seed=0, episodes=7):
    """States at 50 Hz with pauses, commands half a period after each state from the third on
    (so the first states have no command), episode starts just before each episode."""
    rng = np.random.default_rng(seed)
    ts, tc, starts, t = [], [], [], 10**9
    for _ in range(episodes):
        starts.append(t - 1000)
        for _ in range(int(rng.integers(2, 40))):
            ts.append(t)
            if len(ts) > 2:
                tc.append(t + 10_000_000)
            t += 20_000_000
        t += 3 * 10**9
    ts, tc = np.array(ts), np.array(tc)
    return ts, rng.normal(size=(len(ts), 3)), tc, rng.normal(size=(len(tc), 2)), starts


def feed(rule, ts, xs, tc, uc, starts, chunk, lag):
    """The assembler fed ``chunk`` samples of each stream at a time, the commands ``lag`` chunks
    behind the states (written late), each episode start just before the chunk holding the first
    state at or after it; the most samples it held."""
    eps = Episodes(rule, raw=False)
    home = np.searchsorted(ts, starts) // chunk  # the chunk each start is written with
    out, most = [], 0
    for i in range(max(len(ts), len(tc)) // chunk + lag + 2):
        if rule.startswith("topic"):
            mine = [s for s, h in zip(starts, home, strict=True) if h == i]
            eps.add("episode", np.array(mine, dtype=np.int64))
        s = slice(i * chunk, (i + 1) * chunk)
        if ts[s].size:
            eps.add("state", ts[s], xs[s])
        c = slice((i - lag) * chunk, (i - lag + 1) * chunk) if i >= lag else slice(0, 0)
        if tc[c].size:
            eps.add("command", tc[c], uc[c])
        out += [(x, u) for x, u, _ in eps.ready()]
        most = max(most, len(eps.state.t), len(eps.cmds["command"].t))
    out += [(x, u) for x, u, _ in eps.ready(final=True)]
    return out, most


@pytest.mark.parametrize("rule", ["gap:1.0", "window:5", "topic:/ep"])
@pytest.mark.parametrize(("chunk", "lag"), [(1, 0), (3, 2), (7, 1), (1000, 0)])
def test_the_assembler_gives_the_episodes_of_whole_stream_alignment(rule, chunk, lag):
    ts, xs, tc, uc, starts = streams()
    want = whole_stream(ts, xs, tc, uc, rule, starts)
    got, _ = feed(rule, ts, xs, tc, uc, starts, chunk, lag)
    assert len(got) == len(want) > 3
    for (xg, ug), (xw, uw) in zip(got, want, strict=True):
        assert np.array_equal(xg, xw) and np.array_equal(ug, uw)


def test_the_assembler_holds_about_one_episode_whatever_the_length():
    ts, xs, tc, uc, starts = streams(seed=1, episodes=60)
    longest = max(len(x) for x, _ in whole_stream(ts, xs, tc, uc, "gap:1.0"))
    _, most = feed("gap:1.0", ts, xs, tc, uc, starts, chunk=5, lag=1)
    assert most <= longest + 2 * 5 + 1  # an episode, a chunk of the next, the lag's chunk


def test_a_bag_read_in_small_chunks_gives_the_same_report(tmp_path, monkeypatch):
    bag = tmp_path / "b.mcap"
    write_mcap(bag, plant(seed=5)[:8])
    whole = analyze_bag(bag, SPEC, n_boot=20)
    monkeypatch.setattr(generic, "CHUNK", 7)
    assert analyze_bag(bag, SPEC, n_boot=20) == whole
    spec = GenericSpec(SPEC.state, SPEC.command, episodes="window:9")
    small = analyze_bag(bag, spec, n_boot=5)
    monkeypatch.setattr(generic, "CHUNK", 10**6)
    assert small == analyze_bag(bag, spec, n_boot=5) and small["episodes"] > 8


@pytest.mark.parametrize("block", [512, 2])
def test_the_fit_from_r_factors_is_least_squares_on_the_stacked_transitions(block, monkeypatch):
    monkeypatch.setattr(TransitionSet, "BLOCK", block)  # 2: combined over 5 blocks
    eps = plant(seed=2)[:9]
    x, u, y = transitions(eps)
    parts = TransitionSet([Transitions.of(xe, ue) for xe, ue in eps])
    assert len(parts.blocks) == (1 if block == 512 else 5)
    for affine in (True, False):
        z = np.hstack([x, u] + ([np.ones((len(x), 1))] if affine else []))
        theta, *_ = np.linalg.lstsq(z, y, rcond=None)
        resid = y - z @ theta
        f = fit_transitions(parts, affine)
        np.testing.assert_allclose(f.a, theta[:2].T, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(f.b, theta[2:4].T, rtol=1e-10, atol=1e-12)
        if affine:
            np.testing.assert_allclose(f.c, theta[4], rtol=1e-8, atol=1e-12)
        np.testing.assert_allclose(f.residual_cov, np.cov(resid.T, ddof=z.shape[1]), rtol=1e-9)
        ss_tot = ((y - y.mean(axis=0)) ** 2).sum()
        assert f.r2 == pytest.approx(1 - (resid**2).sum() / ss_tot, rel=1e-12)
        assert f.transitions == len(x)
    # a bootstrap resample's weights: the same fit as stacking the picked episodes
    pick = np.random.default_rng(0).integers(0, len(eps), len(eps))
    w = fit_transitions(parts, True, np.bincount(pick, minlength=len(eps)))
    stacked = fit_transitions(TransitionSet([Transitions.of(*eps[i]) for i in pick]), True)
    np.testing.assert_allclose(w.a, stacked.a, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(w.residual_cov, stacked.residual_cov, rtol=1e-10)
    assert np.max(np.abs(w.a - A)) < 0.05


def test_kreiss_refined_from_a_nearby_maximiser_equals_the_full_search():
    rng = np.random.default_rng(4)
    base = np.array([[0.9, 0.6, 0.0], [0.0, 0.85, 0.4], [0.0, 0.0, 0.8]])
    z = kreiss_constant(base).z
    for _ in range(6):  # a bootstrap resample's size of change
        a = base + 0.003 * rng.standard_normal(base.shape)
        assert max(abs(np.linalg.eigvals(a))) < 1
        full = kreiss_constant(a)
        assert kreiss_refined(a, [z]).constant == pytest.approx(full.constant, rel=1e-9)


def test_dlyap_is_python_controls_bit_for_bit():
    rng = np.random.default_rng(0)
    for n in (1, 3, 6):
        a = 0.3 * rng.standard_normal((n, n))
        g = rng.standard_normal((n, n))
        q = g @ g.T
        assert np.array_equal(dlyap(a, q), control.dlyap(a, q))


def test_an_mcap_file_rosbags_cannot_read_is_decoded_by_the_mcap_library(tmp_path):
    """Another profile than ros2 (rosbags refuses the file): the same report through mcap."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    ros2 = tmp_path / "ros2.mcap"
    write_mcap(ros2, plant(seed=6)[:5])
    other = tmp_path / "other.mcap"
    with ros2.open("rb") as src, other.open("wb") as dst:
        w = Writer(dst)
        w.start(profile="x-robotics", library="test")
        reader = make_reader(src)
        ids: dict[int, int] = {}
        summary = reader.get_summary()
        for sch in summary.schemas.values():
            ids[sch.id] = w.register_schema(sch.name, sch.encoding, sch.data)
        chans = {
            c.id: w.register_channel(c.topic, c.message_encoding, ids[c.schema_id])
            for c in summary.channels.values()
        }
        for _sch, ch, msg in reader.iter_messages(log_time_order=False):
            w.add_message(chans[ch.id], msg.log_time, msg.data, msg.publish_time)
        w.finish()
    from rosbags.rosbag2.errors import ReaderError
    from rosbags.rosbag2.storage_mcap import McapReader

    with pytest.raises(ReaderError, match="Profile is not ros2"):
        McapReader(other).open()
    assert analyze_bag(other, SPEC, n_boot=10) == {**analyze_bag(ros2, SPEC, n_boot=10), "bag": str(other)}
