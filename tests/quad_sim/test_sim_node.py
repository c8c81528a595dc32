"""Simulator node as a process: aborts instead of hanging, refuses bad parameters, realtime mode."""

import time

import numpy as np
import pytest
import rclpy
from conftest import run_refused
from rcl_interfaces.srv import SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

pytestmark = pytest.mark.graph

FAST = {"startup_settle": 0.0, "handshake": False}


def _recorder(graph, tmp_path, topics=("/quad/state", "/quad/episode", "/quad/cmd"), ready=False):
    """A recorder; ``ready``: it announces recorder/ready once it matched a writer on every topic."""
    params = {"output": str(tmp_path / "bag"), "stop_on_run_end": True, "topics": list(topics)}
    if ready:
        params["expected_publishers"] = [f"{t}=1" for t in topics]
    return graph.start("analyzer_node", "recorder", "recorder", params=params)


def test_missing_commands_abort_each_episode_and_the_run_ends(graph, tmp_path):
    rec = _recorder(graph, tmp_path)
    sim = graph.start(
        "quad_sim",
        "sim",
        "sim",
        params={**FAST, "n_episodes": 3, "horizon": 5, "cmd_timeout": 0.3, "wait_for_command_publishers": 0},
    )
    assert sim.wait(30) == 0, sim.log()  # (the run ends by itself: each abort is the timeout's event)
    assert rec.wait(15) == 0, rec.log()
    from analyzer_node.graph_bags.records import load_run

    run = load_run(tmp_path / "bag")
    assert sorted(run.episodes) == [0, 1, 2]
    for e, info in run.episodes.items():
        assert info["status"] == "aborted" and info["steps_completed"] == 0
        assert f"no command for episode {e} step 0 within cmd_timeout=0.3 s" in info["reason"]
    assert sorted(run.states) == [(0, 0), (1, 0), (2, 0)] and not run.duplicates
    assert "3 aborted" in sim.log()


@pytest.mark.parametrize(
    "arg, expected",
    [
        ("scenario:=bogus", "parameter scenario='bogus' refused: expected one of nominal_hover"),
        ("horizon:=0", "parameter horizon=0 refused: expected an integer in [1, 4294967295]"),
        ("cmd_timeout:=-1.0", "parameter cmd_timeout=-1.0 refused: expected a value in (0.0, 3600.0]"),
        ("timing_mode:=fast", "parameter timing_mode='fast' refused: expected one of 'lockstep', 'realtime'"),
        ("beta:=1.5", "parameter beta=1.5 refused: expected a value in (0.0, 1.0]"),
        ("seeds:=[1,-2]", "parameter seeds=[1, -2] refused: expected a list of integers in [0, 4294967295]"),
        ("horizon:=abc", "parameter horizon='abc' refused: expected an integer, got a string"),
        (  # issue 32 item 19: the hint says what an integer parameter needs (it said "write 1.0, not 1")
            "horizon:=80.0",
            "parameter horizon=80.0 refused: expected an integer (write 80, not 80.0), got a floating-point "
            "number",
        ),
        (
            "cmd_timeout:=[1]",
            "parameter cmd_timeout=[1] refused: expected a floating-point number, got a list of integers",
        ),
        ("handshake:=3", "parameter handshake=3 refused: expected a boolean (true/false), got an integer"),
    ],
)
def test_bad_startup_parameters_exit_2_naming_the_value(graph, arg, expected):
    out = run_refused(graph, "quad_sim", "sim", "-p", arg)
    assert out.returncode == 2, out
    assert expected in out.stderr
    assert "Traceback" not in out.stderr


def test_fleet_mode_refuses_realtime_naming_both(graph):
    out = run_refused(graph, "quad_sim", "sim", "-p", "fleet_size:=4", "-p", "timing_mode:=realtime")
    assert out.returncode == 2, out
    assert (
        "parameter fleet_size=4 refused: fleet mode needs timing_mode lockstep, got 'realtime'" in out.stderr
    )
    assert "Traceback" not in out.stderr


def test_startup_timeout_exits_1_with_a_reason(graph):
    sim = graph.start("quad_sim", "sim", "sim", params={"startup_timeout": 1.0})
    assert sim.wait(30) == 1
    assert "peers not found within startup_timeout=1.0 s: 0 state subscribers (need 1)" in sim.log()


def test_runtime_parameter_changes_are_validated(graph):
    sim = graph.start("quad_sim", "sim", "sim", params={"startup_timeout": 60.0})
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=graph.domain)
    node = rclpy.create_node("param_probe", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        client = node.create_client(SetParameters, "/quad_sim/set_parameters")
        assert client.wait_for_service(timeout_sec=20), sim.log()

        def set_param(name, value):
            req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
            fut = client.call_async(req)
            executor.spin_until_future_complete(fut, timeout_sec=10)
            return fut.result().results[0]

        bad = set_param("cmd_timeout", -2.0)
        assert not bad.successful and "cmd_timeout=-2.0 refused" in bad.reason
        ro = set_param("scenario", "agile_pitch")
        assert not ro.successful and "read-only" in ro.reason
        wrong_type = set_param("cmd_timeout", "fast")
        assert not wrong_type.successful, wrong_type.reason
        assert "parameter cmd_timeout='fast' refused: expected a floating-point number" in wrong_type.reason
        ok = set_param("cmd_timeout", 0.5)
        assert ok.successful
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
        sim.stop()


def _realtime_run(graph, tmp_path, factor, horizon, may_diverge=False):
    # The recorder says when it has matched every writer, and the simulator waits for it: at a
    # 0.1 ms period the run is over in ~50 ms, before a late-discovered policy command writer
    # would be matched (a fresh-clone CI run recorded 0 commands that way).
    rec = _recorder(graph, tmp_path, ready=True)
    graph.start("policy_node", "policy", "policy", remaps={"quad/cmd_raw": "quad/cmd"})
    t0 = time.monotonic()
    sim = graph.start(
        "quad_sim",
        "sim",
        "sim",
        params={
            **FAST,
            "handshake": True,
            "timing_mode": "realtime",
            "realtime_factor": factor,
            "n_episodes": 2,
            "horizon": horizon,
            "wait_for_subscribers": 2,
            "wait_for_ready": ["recorder/ready"],
        },
    )
    assert sim.wait(60) == 0, sim.log()
    wall = time.monotonic() - t0
    assert rec.wait(15) == 0, rec.log()
    from analyzer_node.graph_bags.records import load_run

    run = load_run(tmp_path / "bag")
    for e in (0, 1):
        info = run.episodes[e]
        if info["status"] != "completed":
            # Holding a command over many ticks delays the loop, which the plant may not survive:
            # then the state bound ends the episode (the plant's doing, not the simulator's).
            assert may_diverge and info["status"] == "aborted" and "left the bound" in info["reason"], info
        assert [k for k in range(info["steps_completed"] + 1) if (e, k) not in run.states] == [], e
    assert not run.duplicates
    return run, wall


def test_realtime_mode_is_paced_by_the_control_period_and_completes_every_step(graph, tmp_path):
    run, wall = _realtime_run(graph, tmp_path, factor=1.0, horizon=50)
    assert wall > 2.0  # paced: 100 control periods of 20 ms cannot finish sooner (lockstep would)
    assert [run.episodes[e]["steps_completed"] for e in (0, 1)] == [50, 50]


def test_realtime_mode_counts_late_commands_and_holds_the_last_one(graph, tmp_path):
    # a 0.1 ms control period is far below the policy's round trip: most ticks find no fresh command
    from quad_sim.model import rk4_step_single
    from quad_sim.scenarios import get_scenario

    run, _ = _realtime_run(graph, tmp_path, factor=200.0, horizon=200, may_diverge=True)
    sc = get_scenario("nominal_hover")
    held_total = 0
    for e in (0, 1):
        info, xs = run.episodes[e], run.episode_states(e)
        # Every recorded transition is the step's own command or the held previous one (the
        # scenario's trim before the first), exactly; the held ones are what the simulator counted.
        u_prev, held, either = np.asarray(sc.u_op, dtype=float), 0, 0
        for k in range(info["steps_completed"]):
            fresh = run.commands["/quad/cmd"].get((e, k))
            x_held = rk4_step_single(xs[k], u_prev, sc.plant, sc.dt)
            if fresh is not None and np.array_equal(
                rk4_step_single(xs[k], fresh, sc.plant, sc.dt), xs[k + 1]
            ):
                either += int(np.array_equal(x_held, xs[k + 1]))
                u_prev = fresh
            else:
                assert np.array_equal(x_held, xs[k + 1]), (
                    f"episode {e} step {k}: neither its command nor the held one"
                )
                held += 1
        assert held <= info["late_commands"] <= held + either, (e, held, either, info)
        held_total += held
    assert held_total > 100, held_total


def test_nan_command_aborts_the_episode_and_thrust_beyond_limits_saturates(graph, probe):
    from planar_quad_common.qos import LATCHED_QOS
    from planar_quad_msgs.msg import EpisodeInfo, PlanarQuadState, RotorCommand
    from quad_sim.model import rk4_step
    from quad_sim.scenarios import get_scenario

    states = probe.collect(PlanarQuadState, "/quad/state")
    infos = probe.collect(EpisodeInfo, "/quad/episode", LATCHED_QOS)
    pub = probe.publisher(RotorCommand, "/quad/cmd")
    sim = graph.start(
        "quad_sim", "sim", "sim", params={**FAST, "n_episodes": 2, "horizon": 3, "cmd_timeout": 5.0}
    )
    answers = {(0, 0): [5.0, -7.0], (0, 1): [np.nan, 0.0], (1, 0): [np.inf, 0.0]}
    answered = set()

    def reply() -> bool:
        for s in states:
            key = (s.episode, s.step)
            if key in answers and key not in answered:
                answered.add(key)
                pub.publish(RotorCommand(episode=s.episode, step=s.step, u=answers[key]))
        return sim.proc.poll() is not None

    assert probe.spin_until(reply, 60), sim.log()
    assert sim.proc.returncode == 0, sim.log()
    probe.spin_for(0.3)
    ends = {i.episode: i for i in infos if i.status != EpisodeInfo.STATUS_STARTED}
    assert ends[0].status == EpisodeInfo.STATUS_ABORTED and ends[0].steps_completed == 1
    assert "refused command for step 1: command [nan, 0.0] is not finite" in ends[0].reason
    assert ends[1].status == EpisodeInfo.STATUS_ABORTED and "[inf, 0.0] is not finite" in ends[1].reason
    s = get_scenario("nominal_hover")
    x0 = next(m for m in states if (m.episode, m.step) == (0, 0)).state
    x1 = next(m for m in states if (m.episode, m.step) == (0, 1)).state
    assert np.array_equal(
        x1, rk4_step(np.asarray(x0), np.array([1.0, -1.0]), s.plant, s.dt)
    )  # clipped to the limits


def test_undecodable_command_bytes_are_refused_and_the_step_still_answered(graph, probe):
    """Commands are taken serialized: bytes that are no RotorCommand are logged by name and
    ignored; the pending step is still applied by the valid command that follows."""
    from planar_quad_msgs.msg import PlanarQuadState, RotorCommand

    states = probe.collect(PlanarQuadState, "/quad/state")
    pub = probe.publisher(RotorCommand, "/quad/cmd")
    sim = graph.start(
        "quad_sim", "sim", "sim", params={**FAST, "n_episodes": 1, "horizon": 2, "cmd_timeout": 5.0}
    )
    sent = set()

    def reply() -> bool:
        for s in states:
            if s.step not in sent:
                sent.add(s.step)
                pub.publish(b"\x00\x07\x00\x00" + bytes(36))
                pub.publish(RotorCommand(episode=s.episode, step=s.step, u=[0.0, 0.0]))
        return sim.proc.poll() is not None

    assert probe.spin_until(reply, 60), sim.log()
    assert sim.proc.returncode == 0, sim.log()
    assert sorted(s.step for s in states) == [0, 1, 2]
    log = sim.log()
    assert "refused command message (1 so far): unsupported CDR encapsulation 0007" in log
    assert "run done: 1 completed, 0 aborted" in log
