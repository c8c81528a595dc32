"""Fleet recordings: fast CDR decoding and the analysis read exactly what was written."""

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from synthetic import typestore, write_fleet_run, write_run

from analyzer_node.graph_bags.analysis import analyze
from analyzer_node.graph_bags.episodes import iter_episodes
from planar_quad_common.fleet_cdr import split_fleet_command, split_fleet_state
from planar_quad_msgs.msg import FleetCommand, FleetState


def _ids(rollouts: bytes) -> tuple[np.ndarray, np.ndarray]:
    a = np.frombuffer(rollouts, dtype="<u4")
    n = int(a[0])
    assert a[1 + n] == n and a.size == 2 + 2 * n
    return a[1 : 1 + n], a[2 + n :]


def test_fleet_decoders_match_rosbags_for_any_frame_and_fleet_size():
    store = typestore(*("FleetState", "FleetCommand"))
    rng = np.random.default_rng(0)
    for frame in ("", "a", "abc", "payload_mismatch"):
        for n in (1, 2, 3, 7):
            s = FleetState(
                batch=4,
                step=9,
                terminal=bool(n % 2),
                seed=rng.integers(0, 9, n).tolist(),
                episode=rng.integers(0, 99, n).tolist(),
                active=(rng.random(n) > 0.5).tolist(),
            )
            s.header.frame_id = frame
            s.state = rng.normal(size=6 * n).tolist()
            raw = serialize_message(s)
            ref = store.deserialize_cdr(raw, "planar_quad_msgs/msg/FleetState")
            b, k, rollouts, x = split_fleet_state(raw)
            seed, ep = _ids(rollouts)
            assert (b, k) == (ref.batch, ref.step)
            assert np.array_equal(seed, ref.seed) and np.array_equal(ep, ref.episode)
            assert np.array_equal(x, np.reshape(ref.state, (n, 6)))
            c = FleetCommand(batch=4, step=9, seed=s.seed, episode=s.episode)
            c.header.frame_id = frame
            c.u = rng.normal(size=2 * n).tolist()
            b, k, c_rollouts, u = split_fleet_command(serialize_message(c))
            assert (b, k) == (4, 9) and np.array_equal(u, np.reshape(c.u, (n, 2)))
            assert c_rollouts == rollouts  # the same list, the same bytes, in either message
            other = FleetCommand(batch=4, step=9, seed=s.seed, episode=[e + 1 for e in s.episode], u=c.u)
            assert split_fleet_command(serialize_message(other))[2] != rollouts


def test_fleet_decoders_refuse_inconsistent_counts():
    s = FleetState(batch=1, step=0, seed=[1, 2], episode=[0], active=[True, True], state=[0.0] * 12)
    with pytest.raises(ValueError, match="2 seeds and another number of episodes"):
        split_fleet_state(serialize_message(s))
    s = FleetState(batch=1, step=0, seed=[1, 2], episode=[0, 1], active=[True, True], state=[0.0] * 6)
    with pytest.raises(ValueError, match="6 values; expected 12"):
        split_fleet_state(serialize_message(s))
    c = FleetCommand(batch=1, step=0, seed=[1], episode=[0], u=[0.0] * 4)
    with pytest.raises(ValueError, match="4 values; expected 2"):
        split_fleet_command(serialize_message(c))


def _arrays(r: int, horizon: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    return (
        rng.normal(size=(r, horizon + 1, 6)),
        rng.normal(size=(r, horizon, 2)),
        rng.normal(size=(r, horizon, 2)),
    )


def test_fleet_bag_gives_the_same_episodes_and_report_as_one_vehicle_bags(tmp_path):
    slots = [(s, e) for s in (0, 1) for e in range(5)]
    states, u_app, u_pi = _arrays(len(slots), 12)
    write_fleet_run(tmp_path / "fleet", slots, states, u_app, u_pi, batch_size=4, aborted={6: 3})
    eps = {(ep.run["seed"], ep.episode): ep for ep in iter_episodes(tmp_path / "fleet")}
    assert sorted(eps) == sorted(slots)
    for i, key in enumerate(slots):
        n = 3 if i == 6 else 12
        assert eps[key].status == ("aborted" if i == 6 else "completed")
        assert np.array_equal(eps[key].states, states[i, : n + 1]) and np.array_equal(
            eps[key].u_app, u_app[i, :n]
        )
        assert np.array_equal(eps[key].u_pi, u_pi[i, :n])
    for s in (0, 1):  # the same rollouts as one single-vehicle bag per seed
        idx = [i for i, (sd, _) in enumerate(slots) if sd == s and i != 6]
        write_run(tmp_path / f"single{s}", states[idx], u_app[idx], u_pi[idx], seed=s)
    fleet_rep = analyze([tmp_path / "fleet"], n_boot=50)
    single_rep = analyze([tmp_path / "single0", tmp_path / "single1"], n_boot=50)
    for gf, gs in zip(fleet_rep.groups, single_rep.groups, strict=True):
        assert gf.seed == gs.seed
        assert gf.aborted_episodes == ([1] if gf.seed == 1 else [])
        if gf.seed == 0:
            for m in ("trace_sigma_x", "action_var", "perturbation_var", "peak_state_norm"):
                assert gf.metrics[m].mean == gs.metrics[m].mean


def test_episode_info_decoder_matches_rosbags_field_by_field():
    from planar_quad_common.cdr import (
        EpisodeInfoRecord,
        decode_episode_ids,
        decode_episode_info,
        episode_info_status,
    )
    from planar_quad_msgs.msg import EpisodeInfo

    store = typestore("EpisodeInfo")
    rng = np.random.default_rng(3)
    for frame, text in (
        ("", ""),
        ("a", "x"),
        ("nominal_hover", "no command for episode 2 ü"),
        ("abc", "y" * 33),
    ):
        m = EpisodeInfo(
            scenario=frame or "nh",
            seed=int(rng.integers(2**32)),
            episode=7,
            n_episodes=144,
            horizon=80,
            dt=0.02,
            noise_level=float(rng.random()),
            noise_kind="white",
            beta=float(rng.random()),
            condition=text[:3],
            suppressor_mode="injection",
            timing_mode="lockstep",
            status=2,
            steps_completed=13,
            late_commands=4,
            reason=text,
        )
        m.header.frame_id = frame
        m.initial_state = rng.normal(size=6)
        m.period_jitter_p99, m.period_max = float(rng.random()), float(rng.random())
        raw = serialize_message(m)
        ref, got = store.deserialize_cdr(raw, "planar_quad_msgs/msg/EpisodeInfo"), decode_episode_info(raw)
        assert episode_info_status(raw) == ref.status and decode_episode_ids(raw) == (ref.seed, ref.episode)
        for name in EpisodeInfoRecord.__slots__:
            want = ref.header.frame_id if name == "frame_id" else getattr(ref, name)
            assert np.array_equal(np.asarray(getattr(got, name)), np.asarray(want)), name


def test_shared_bootstrap_equals_one_call_per_metric():
    from analyzer_node.statistics import bootstrap_ci, bootstrap_cis

    rng = np.random.default_rng(5)
    rows = {
        "a": rng.normal(size=30),
        "b": rng.normal(size=30) * 4,
        "c": np.r_[rng.normal(size=29), np.nan],
        "d": np.ones(1),
    }
    got = bootstrap_cis(rows, n_boot=300, seed=2)
    assert got == {k: bootstrap_ci(v, 300, 2) for k, v in rows.items()}


def test_a_late_record_of_a_finished_episode_does_not_report_it_twice(tmp_path):

    from analyzer_node.graph_bags.episodes import BagScan
    from planar_quad_msgs.msg import EpisodeInfo

    states, u_app, u_pi = _arrays(4, 5)
    w = write_run(tmp_path / "b", states, u_app, u_pi, close=False)
    late = EpisodeInfo(
        scenario="nominal_hover", episode=0, n_episodes=4, horizon=5, status=1, steps_completed=5
    )
    w.write("/quad/episode", 10**6, serialize_message(late))  # a repeat of episode 0's end, arriving last
    w.close()
    scan = BagScan(str(tmp_path / "b"))
    eps = [ep.episode for ep in iter_episodes(tmp_path / "b", scan)]
    assert eps == [0, 1, 2, 3] and scan.incomplete_episodes == []
