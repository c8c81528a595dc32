"""Suppressor node as a process: exact output, bad input, watchdog, resets, drop-in types."""

import time

import numpy as np
import pytest
from conftest import quiet, run_refused
from geometry_msgs.msg import Twist
from std_msgs.msg import Float64MultiArray

from planar_quad_common.qos import LATCHED_QOS
from planar_quad_msgs.msg import EpisodeInfo, PlanarQuadState, RotorCommand, SuppressorStatus
from suppressor_node.core import Suppressor, config_from_params

pytestmark = pytest.mark.graph


def _start(graph, probe, params=None, remaps=None):
    # The watchdog is off unless a test is about it: on a loaded machine a pause between two of
    # a test's commands may pass the timeout, and the safe command then moves the filter.
    params = {"watchdog_timeout": 0.0, **(params or {})}
    return graph.start("suppressor_node", "suppressor", "suppressor", params=params, remaps=remaps)


def _wait_matched(probe, pub, *outputs, timeout=30, prime=True):
    assert probe.wait_matched(pub, outputs=outputs, timeout=timeout), "suppressor and probe did not match"
    if prime and pub.msg_type is RotorCommand:
        # the suppressor's writers may match the probe's readers after the probe's side did:
        # a start-up handshake answered on every output proves both ways (answers not kept)
        make = lambda: _cmd(PlanarQuadState.HANDSHAKE_EPISODE, 0, [0.0, 0.0])  # noqa: E731
        assert probe.prime_handshake(pub, make, outputs, timeout), "no handshake answer on every output"


def _cmd(e, k, u):
    m = RotorCommand(episode=e, step=k)
    m.u = np.asarray(u, dtype=float)
    return m


def test_output_equals_the_core_and_resets_on_episode_counter(graph, probe):
    params = {"beta": 0.4, "mode": "command", "noise_kind": "white", "noise_std": 0.1, "seed": 3}
    node = _start(graph, probe, params)
    out = probe.collect(RotorCommand, "/quad/cmd")
    status = probe.collect(SuppressorStatus, "/quad/suppressor/status")
    pub = probe.publisher(RotorCommand, "/quad/cmd_raw")
    _wait_matched(probe, pub, out, status)
    rng = np.random.default_rng(0)
    sent = [(e, k, rng.normal(size=2)) for e in (0, 1) for k in range(20)]
    for i, (e, k, u) in enumerate(sent):
        pub.publish(_cmd(e, k, u))
        assert probe.spin_until(lambda i=i: len(out) > i and len(status) > i, 5), node.log()
    core = Suppressor(config_from_params(params))
    for (e, k, u), msg, st in zip(sent, out, status, strict=True):
        assert (msg.episode, msg.step) == (e, k) and (st.episode, st.step) == (e, k)
        assert np.array_equal(msg.u, core(u, e, k))
        assert np.array_equal(st.u_app, msg.u) and np.array_equal(st.u_pi, u)
        assert np.allclose(np.asarray(st.u_raw), np.asarray(st.u_pi) + np.asarray(st.eta), rtol=0, atol=0)
    # episode 1 restarted the filter: its first output is u_raw itself
    first = next(i for i, (e, k, _) in enumerate(sent) if e == 1)
    assert np.array_equal(status[first].u_app, status[first].u_raw)


def test_nan_and_wrong_length_are_never_forwarded(graph, probe):
    node = _start(graph, probe, {"beta": 0.5})
    out = probe.collect(RotorCommand, "/quad/cmd")
    status = probe.collect(SuppressorStatus, "/quad/suppressor/status")
    pub = probe.publisher(RotorCommand, "/quad/cmd_raw")
    _wait_matched(probe, pub, out, status)
    seq = [[0.2, 0.2], [np.nan, 0.0], [np.inf, 1.0], [-np.inf, np.nan], [0.4, 0.0]]
    for k, u in enumerate(seq):
        pub.publish(_cmd(0, k, u))
        assert probe.spin_until(lambda k=k: len(out) > k and len(status) > k, 5), node.log()
    us = [np.asarray(m.u) for m in out]
    assert all(np.all(np.isfinite(u)) for u in us)
    assert (
        np.array_equal(us[1], us[0]) and np.array_equal(us[2], us[0]) and np.array_equal(us[3], us[0])
    )  # held
    assert np.array_equal(
        us[4], 0.5 * np.array([0.2, 0.2]) + 0.5 * np.array([0.4, 0.0])
    )  # filter skipped the bad ones
    assert [s.rejected_count for s in status] == [0, 1, 2, 3, 3]
    log = node.log()
    assert log.count("refused raw command") == 1  # once per burst
    assert "non-finite values" in log and "valid raw commands again after 3 refused" in log


def test_undecodable_command_bytes_are_refused_by_name_and_never_forwarded(graph, probe):
    """RotorCommands are taken serialized: bytes that are none are counted and logged, and
    nothing is sent for them (they carry no step to answer)."""
    # watchdog off: a loaded machine may delay the answer past its timeout (safe commands then
    # follow, which is not what this test is about)
    node = _start(graph, probe, {"beta": 1.0, "watchdog_timeout": 0.0})
    out = probe.collect(RotorCommand, "/quad/cmd")
    status = probe.collect(SuppressorStatus, "/quad/suppressor/status")
    pub = probe.publisher(RotorCommand, "/quad/cmd_raw")
    _wait_matched(probe, pub, out, status)
    pub.publish(b"\x00\x07\x00\x00" + bytes(36))  # XCDR2
    pub.publish(b"\x00\x01\x00\x00" + bytes(14))  # truncated
    pub.publish(_cmd(0, 0, [0.25, -0.5]))
    assert probe.spin_until(lambda: len(out) >= 1 and len(status) >= 1, 10), node.log()
    probe.spin_for(0.3)
    assert len(out) == 1 and (out[0].episode, out[0].step) == (0, 0) and list(out[0].u) == [0.25, -0.5]
    assert status[0].rejected_count == 2
    log = node.log()
    assert "refused raw command message: unsupported CDR encapsulation 0007" in log and "Traceback" not in log


def test_wrong_length_is_refused_for_variable_length_types(graph, probe):
    node = _start(graph, probe, {"beta": 1.0, "message_type": "float64_multi_array", "action_dim": 3})
    out = probe.collect(Float64MultiArray, "/quad/cmd")
    status = probe.collect(SuppressorStatus, "/quad/suppressor/status")
    pub = probe.publisher(Float64MultiArray, "/quad/cmd_raw")
    _wait_matched(probe, pub, out, status)
    # matched both ways (a first answer went nowhere once, on Kilted in a fresh clone): a marker
    # input, answered unchanged at beta 1, until both outputs answered; its answers stay out
    marker = [9.0, 9.0, 9.0]
    skips = {id(out): lambda m: list(m.data) == marker, id(status): lambda s: list(s.u_raw) == marker}
    assert probe.prime_marked(pub, lambda: Float64MultiArray(data=marker), skips, (out, status)), node.log()
    for i, v in enumerate(([1.0, 2.0, 3.0], [1.0, 2.0], [1.0, 2.0, 3.0, 4.0], [4.0, 5.0, 6.0])):
        pub.publish(Float64MultiArray(data=v))
        assert probe.spin_until(lambda i=i: len(out) > i and len(status) > i, 5), node.log()
    assert [list(m.data) for m in out] == [[1.0, 2.0, 3.0]] * 3 + [[4.0, 5.0, 6.0]]
    assert [s.rejected_count for s in status] == [0, 1, 2, 2]
    assert "length 2, expected 3" in node.log()


def test_watchdog_publishes_the_safe_command_and_releases(graph, probe):
    node = _start(
        graph, probe, {"watchdog_timeout": 0.2, "safe_command": [-0.5, -0.5], "safe_command_period": 0.02}
    )
    out = probe.collect(RotorCommand, "/quad/cmd")
    status = probe.collect(SuppressorStatus, "/quad/suppressor/status")
    pub = probe.publisher(RotorCommand, "/quad/cmd_raw")
    _wait_matched(probe, pub, out, status)
    pub.publish(_cmd(0, 0, [0.3, 0.3]))
    assert probe.spin_until(lambda: len(out) >= 1, 5)
    assert probe.spin_until(lambda: any(s.watchdog_active for s in status), 3), node.log()
    safe = [m for m, s in zip(out, status, strict=False) if s.watchdog_active]
    assert np.array_equal(safe[0].u, [-0.5, -0.5])
    assert (safe[0].episode, safe[0].step) == (0, 0)  # counters of the last answered step: never a fresh step
    pub.publish(_cmd(0, 1, [0.3, 0.3]))
    assert probe.spin_until(lambda: not status[-1].watchdog_active and status[-1].step == 1, 5)
    assert "no raw command for 0.2 s" in node.log() and "watchdog released" in node.log()


def test_episode_info_resets_the_filter_and_rests_the_watchdog(graph, probe):
    node = _start(
        graph,
        probe,
        {"beta": 0.1, "message_type": "float64_multi_array", "action_dim": 3, "watchdog_timeout": 0.2},
    )
    out = probe.collect(Float64MultiArray, "/quad/cmd")
    pub = probe.publisher(Float64MultiArray, "/quad/cmd_raw")
    info = probe.publisher(EpisodeInfo, "/quad/episode", LATCHED_QOS)
    _wait_matched(probe, pub, out)
    for i, v in enumerate(([1.0, 1.0, 1.0], [0.0, 0.0, 0.0])):
        pub.publish(Float64MultiArray(data=v))
        assert probe.spin_until(lambda i=i: len(out) > i, 5), node.log()
    assert np.allclose(out[1].data, [0.9, 0.9, 0.9])
    # positive control: while the episode runs, the watchdog answers the silence (L seconds)
    t_last = time.monotonic()
    assert probe.spin_until(lambda: len(out) > 2, 10), node.log()
    latency = time.monotonic() - t_last
    info.publish(EpisodeInfo(episode=0, status=EpisodeInfo.STATUS_COMPLETED, n_episodes=2))
    # the episode ended: the safe commands stop, and stay stopped for 3 L (0.6 s at least)
    assert probe.spin_until(quiet(out, max(0.6, 3 * latency)), 30), (latency, len(out))
    n = len(out)
    probe.spin_for(max(0.6, 3 * latency))
    assert len(out) == n, (latency, len(out) - n)
    info.publish(EpisodeInfo(episode=1, status=EpisodeInfo.STATUS_STARTED, n_episodes=2))
    probe.spin_for(0.05)  # within watchdog_timeout of the start (a stall may still let a safe command out)
    pub.publish(Float64MultiArray(data=[5.0, -5.0, 2.0]))
    # fresh filter: u_app_0 = u_raw_0 (the old state would give 0.1 u_raw + 0.9 u_app_prev)
    assert probe.spin_until(lambda: any(list(m.data) == [5.0, -5.0, 2.0] for m in out[n:]), 5), [
        list(m.data) for m in out
    ]


@pytest.mark.parametrize("fleet", [False, True], ids=["rotor_command", "fleet_command"])
def test_watchdog_counts_from_the_episode_start_when_the_policy_died_between_episodes(graph, probe, fleet):
    """Raw commands that stop right after an episode's last step leave the next episode with
    none at all: the watchdog, resting between episodes, counts again from the next start."""
    from planar_quad_msgs.msg import FleetCommand

    params = {"beta": 0.5, "watchdog_timeout": 0.2, "safe_command": [-0.5, -0.5], "safe_command_period": 0.02}
    if fleet:
        node = _start(graph, probe, {**params, "message_type": "fleet_command"})
        out = probe.collect(FleetCommand, "/quad/fleet/cmd")
        pub = probe.publisher(FleetCommand, "/quad/fleet/cmd_raw")
        raws = [FleetCommand(batch=0, step=k, seed=[7], episode=[0], u=[0.3, 0.3]) for k in range(3)]
    else:
        node = _start(graph, probe, params)
        out = probe.collect(RotorCommand, "/quad/cmd")
        pub = probe.publisher(RotorCommand, "/quad/cmd_raw")
        raws = [_cmd(0, k, [0.3, 0.3]) for k in range(3)]
    seed = 7 if fleet else 0
    ended = EpisodeInfo(seed=seed, episode=0, status=EpisodeInfo.STATUS_COMPLETED, n_episodes=2)
    started = EpisodeInfo(seed=seed, episode=1, status=EpisodeInfo.STATUS_STARTED, n_episodes=2)
    info = probe.publisher(EpisodeInfo, "/quad/episode", LATCHED_QOS)
    status = probe.collect(SuppressorStatus, "/quad/suppressor/status")
    _wait_matched(probe, pub, out, *(() if fleet else (status,)))  # a fleet suppressor has no status
    assert probe.spin_until(lambda: info.get_subscription_count() >= 1, 10)
    answer = 0.0  # the slowest answer of this node here: a positive control of the quiet window
    for i, m in enumerate(raws):
        t0 = time.monotonic()
        pub.publish(m)
        assert probe.spin_until(lambda i=i: len(out) > i, 5), node.log()
        answer = max(answer, time.monotonic() - t0)
    info.publish(ended)
    window = max(0.5, 0.22 + 5 * answer)  # the 0.2 s timeout and its 0.02 s check, with margin
    probe.spin_for(window)
    assert len(out) == 3, ("the episode ended: no command is due, so no safe command", window)
    info.publish(started)
    assert probe.spin_until(lambda: len(out) > 3, 3), node.log()
    safe = out[3]
    assert np.array_equal(np.asarray(safe.u), [-0.5, -0.5])
    assert (safe.step, list(safe.episode) if fleet else safe.episode) == (
        2,
        [0] if fleet else 0,
    )  # old counters
    if not fleet:
        assert probe.spin_until(lambda: any(s.watchdog_active for s in status), 3)
    assert "no raw command for 0.2 s" in node.log()


def test_twist_drop_in_between_remapped_topics(graph, probe):
    node = _start(
        graph,
        probe,
        {"beta": 0.5, "message_type": "twist"},
        remaps={"quad/cmd_raw": "/teleop/cmd_vel", "quad/cmd": "/base/cmd_vel"},
    )
    out = probe.collect(Twist, "/base/cmd_vel")
    pub = probe.publisher(Twist, "/teleop/cmd_vel")
    _wait_matched(probe, pub, out)
    for i, vx in enumerate((1.0, 0.0)):
        t = Twist()
        t.linear.x, t.angular.z = vx, -vx
        pub.publish(t)
        assert probe.spin_until(lambda i=i: len(out) > i, 5), node.log()
    assert out[0].linear.x == 1.0 and out[1].linear.x == 0.5 and out[1].angular.z == -0.5


@pytest.mark.parametrize(
    "arg, expected",
    [
        ("beta:=1.5", "parameter beta=1.5 refused: expected a value in (0.0, 1.0]"),
        ("beta:=0.0", "parameter beta=0.0 refused: expected a value in (0.0, 1.0]"),
        ("mode:=both", "parameter mode='both' refused: expected one of 'command', 'injection'"),
        ("noise_correlation:=1.0", "parameter noise_correlation=1.0 refused: expected a value in [0.0, 1.0)"),
        ("safe_command:=[0.0,0.0,0.0]", "parameter safe_command=[0.0, 0.0, 0.0] refused: expected 2 values"),
        ("beta:=high", "parameter beta='high' refused: expected a floating-point number, got a string"),
        ("message_type:=fleet", "parameter message_type='fleet' refused: expected one of 'rotor_command'"),
    ],
)
def test_bad_startup_parameters_exit_2(graph, arg, expected):
    out = run_refused(graph, "suppressor_node", "suppressor", "-p", arg)
    assert out.returncode == 2 and expected in out.stderr, out.stderr
    assert "Traceback" not in out.stderr


def test_runtime_parameters_are_validated_and_applied(graph, probe):
    node = _start(graph, probe, {"beta": 1.0})
    out = probe.collect(RotorCommand, "/quad/cmd")
    pub = probe.publisher(RotorCommand, "/quad/cmd_raw")
    _wait_matched(probe, pub, out)
    bad = probe.set_params("suppressor", {"beta": 0.0})[0]
    assert not bad.successful and "beta=0.0 refused" in bad.reason
    bad_len = probe.set_params("suppressor", {"safe_command": [1.0]})[0]
    assert not bad_len.successful and "expected 2 values" in bad_len.reason
    ro = probe.set_params("suppressor", {"message_type": "twist"})[0]
    assert not ro.successful
    # rclpy's own refusal read "Invalid access to undeclared parameter(s): []"
    typo = probe.set_params("suppressor", {"betta": 0.5})[0]
    assert not typo.successful and "unknown parameter(s) betta (did you mean beta?)" in typo.reason, typo
    wrong_type = probe.set_params("suppressor", {"beta": "high"})[0]
    assert (
        not wrong_type.successful
        and "parameter beta='high' refused: expected a floating" in wrong_type.reason
    )
    pub.publish(_cmd(0, 0, [1.0, 1.0]))
    assert probe.spin_until(lambda: len(out) == 1, 5)
    assert probe.set_params("suppressor", {"beta": 0.25})[0].successful
    pub.publish(_cmd(0, 1, [0.0, 0.0]))
    assert probe.spin_until(lambda: len(out) == 2, 5), node.log()
    assert np.array_equal(out[1].u, [0.75, 0.75])


@pytest.mark.parametrize("stale_episode", [1, 3], ids=["late-earlier", "early-next"])
def test_episode_info_out_of_order_with_counted_commands_does_not_reset_the_filter(
    graph, probe, stale_episode
):
    node = _start(graph, probe, {"beta": 0.5})
    out = probe.collect(RotorCommand, "/quad/cmd")
    pub = probe.publisher(RotorCommand, "/quad/cmd_raw")
    info = probe.publisher(EpisodeInfo, "/quad/episode", LATCHED_QOS)
    _wait_matched(probe, pub, out)
    pub.publish(_cmd(2, 0, [1.0, 1.0]))
    assert probe.spin_until(lambda: len(out) == 1, 5)
    info.publish(EpisodeInfo(episode=stale_episode, status=EpisodeInfo.STATUS_STARTED, n_episodes=4))
    probe.spin_for(0.3)
    pub.publish(_cmd(2, 1, [0.0, 0.0]))
    assert probe.spin_until(lambda: len(out) == 2, 5), node.log()
    assert np.array_equal(out[1].u, [0.5, 0.5])  # the counters decide: the filter kept its state


@pytest.mark.parametrize("fleet", [False, True], ids=["rotor_command", "fleet_command"])
def test_every_repeat_of_the_start_up_handshake_is_answered(graph, probe, fleet):
    """The simulator repeats its probe with the same counters until an answer gets through
    discovery: the suppressor must answer each one, not drop the repeats as duplicates."""
    from planar_quad_msgs.msg import FleetCommand, FleetState, PlanarQuadState

    if fleet:
        node = _start(graph, probe, {"message_type": "fleet_command", "beta": 0.5})
        out = probe.collect(FleetCommand, "/quad/fleet/cmd")
        pub = probe.publisher(FleetCommand, "/quad/fleet/cmd_raw")

        def make(v):
            return FleetCommand(batch=FleetState.HANDSHAKE_BATCH, step=0, seed=[0], episode=[0], u=[v, v])
    else:
        node = _start(graph, probe, {"beta": 0.5})
        out = probe.collect(RotorCommand, "/quad/cmd")
        pub = probe.publisher(RotorCommand, "/quad/cmd_raw")

        def make(v):
            return _cmd(PlanarQuadState.HANDSHAKE_EPISODE, 0, [v, v])

    _wait_matched(probe, pub, out, prime=False)  # the handshake is what this test sends
    # matched both ways first: repeat one probe until it is answered (as the simulator does)
    assert probe.prime(pub, make(9.0), out), node.log()
    for v in (0.1, 0.2, 0.3):
        pub.publish(make(v))
        # each repeat answered afresh: the filter (beta 0.5) restarts, so the answer is the input
        assert probe.spin_until(lambda v=v: any(np.allclose(m.u, [v, v]) for m in out), 5), node.log()
