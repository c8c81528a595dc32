"""The drop-in smoother as other stacks use it: TwistStamped in and out with the stated stamps,
a chain through the node, the input timeout's ramp, and /diagnostics."""

import json

import numpy as np
import pytest
from geometry_msgs.msg import TwistStamped

from suppressor_node.chain import parse_chain

pytestmark = pytest.mark.graph


def _start(graph, params):
    return graph.start(
        "suppressor_node", "suppressor", "suppressor", params={"watchdog_timeout": 0.0, **params}
    )


def _twist(wz: float, sec: int, frame: str = "base_link") -> TwistStamped:
    t = TwistStamped()
    t.header.frame_id, t.header.stamp.sec = frame, sec
    t.twist.angular.z = wz
    return t


@pytest.mark.parametrize("policy", ["input", "now"])
def test_twist_stamped_in_gives_twist_stamped_out_with_the_stated_stamp(graph, probe, policy):
    chain = [{"type": "smoother", "beta": 0.5}, {"type": "clamp", "min": -1.5, "max": 1.5}]
    node = _start(
        graph, {"message_type": "twist_stamped", "stamp_policy": policy, "filter_chain": json.dumps(chain)}
    )
    out = probe.collect(TwistStamped, "/quad/cmd")
    pub = probe.publisher(TwistStamped, "/quad/cmd_raw")
    assert probe.wait_matched(pub, outputs=(out,)), node.log()
    assert probe.prime(pub, _twist(2.0, 100), out), node.log()
    for i, sec in enumerate((101, 102)):
        pub.publish(_twist(0.0, sec))
        assert probe.spin_until(lambda i=i: sum(m.twist.angular.z != 1.5 for m in out) > i, 5), node.log()
    zs = [m.twist.angular.z for m in out]
    primed = len(zs) - 2
    assert zs[:primed] == [1.5] * primed  # 2.0 held, clamped to 1.5
    ref = parse_chain(json.dumps(chain), 6, 0.02)
    want = [ref(np.array([0, 0, 0, 0, 0, w]))[5] for w in [2.0] * primed + [0.0, 0.0]]
    assert np.allclose(zs, want, rtol=0, atol=1e-15)
    assert all(m.header.frame_id == "base_link" for m in out)
    if policy == "input":
        assert [m.header.stamp.sec for m in out[primed:]] == [101, 102]
    else:  # the node's clock: this machine's time, not the input's 100-102 s
        assert all(m.header.stamp.sec > 1_000_000_000 for m in out)


def test_the_timeout_ramps_to_the_safe_command_within_the_rate_limit_then_stops(graph, probe):
    chain = [{"type": "rate_limit", "max_increase": 10.0, "max_decrease": 2.0}]
    params = {
        "message_type": "twist_stamped",
        "filter_chain": json.dumps(chain),
        "watchdog_timeout": 0.3,
        "timeout_action": "ramp",
        "safe_command_period": 0.05,
    }
    node = _start(graph, params)
    out = probe.collect(TwistStamped, "/quad/cmd")
    pub = probe.publisher(TwistStamped, "/quad/cmd_raw")
    assert probe.wait_matched(pub, outputs=(out,)), node.log()
    assert probe.prime(pub, _twist(1.0, 5), out), node.log()
    # the ramp: 1.0 down to 0.0 at 2.0 units/s, 0.1 per 0.05 s period: ten commands, then none
    assert probe.spin_until(lambda: any(m.twist.angular.z == 0.0 for m in out), 10), node.log()
    n = len(out)
    probe.spin_for(0.5)
    assert len(out) == n, "the ramp ended at the safe command and the node stopped publishing"
    ramp = [m.twist.angular.z for m in out if m.twist.angular.z != 1.0]
    steps = np.diff([1.0, *ramp])
    assert np.all(steps >= -0.1 - 1e-12) and np.all(steps < 0) and ramp[-1] == 0.0
    assert np.allclose(steps[:10], -0.1, atol=1e-12)  # the limit binds: 0.1 a period
    assert "publishing safe_command" in node.log()


def test_diagnostics_report_the_effective_chain_refusals_and_the_watchdog(graph, probe):
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Float64MultiArray

    chain = [{"type": "smoother", "tau": 0.1}, {"type": "clamp", "min": -0.2, "max": 0.2}]
    params = {
        "message_type": "float64_multi_array",
        "action_dim": 2,
        "filter_chain": json.dumps(chain),
        "diagnostics_period": 0.2,
    }
    node = _start(graph, params)
    diag = probe.collect(DiagnosticArray, "/diagnostics")
    out = probe.collect(Float64MultiArray, "/quad/cmd")
    pub = probe.publisher(Float64MultiArray, "/quad/cmd_raw")
    assert probe.wait_matched(pub, outputs=(out, diag)), node.log()
    assert probe.prime(pub, Float64MultiArray(data=[1.0, 0.0]), out), node.log()
    pub.publish(Float64MultiArray(data=[float("nan"), 0.0]))
    assert probe.spin_until(
        lambda: any(dict((v.key, v.value) for v in a.status[0].values).get("rejected") == "1" for a in diag),
        10,
    ), node.log()
    st = diag[-1].status[0]
    values = {v.key: v.value for v in st.values}
    assert st.name == "/suppressor: suppressor"  # the node's full name, then what it is
    eff = json.loads(values["filter_chain (effective)"])
    assert eff[0]["type"] == "smoother" and eff[0]["beta"] == pytest.approx(1 - np.exp(-0.02 / 0.1))
    assert int(values["hits: stage 1 (clamp)"]) >= 1 and values["watchdog"] == "off"
    assert any(a.status[0].level == b"\x01" for a in diag)  # WARN in the report after the refusal


def test_a_bad_chain_is_refused_at_start_up_and_at_runtime_naming_the_stage(graph, probe):
    from conftest import run_refused

    out = run_refused(
        graph, "suppressor_node", "suppressor", "-p", "filter_chain:='[{type: lowpass, cutoff_hz: 40}]'"
    )
    assert out.returncode == 2, out.stderr
    assert "stage 0 (lowpass): cutoff_hz=40: expected a frequency in (0, 25) Hz" in out.stderr
    assert "Traceback" not in out.stderr
    node = _start(graph, {"filter_chain": "[{type: smoother, beta: 0.5}]"})
    bad = probe.set_params(
        "suppressor", {"filter_chain": "[{type: rate_limit, max_increase: -1, max_decrease: 1}]"}
    )
    assert not bad[0].successful and "stage 0 (rate_limit): max_increase=-1" in bad[0].reason, node.log()
    beta = probe.set_params("suppressor", {"beta": 0.3})[0]
    assert not beta.successful and "beta drives the default chain only" in beta.reason
    ok = probe.set_params("suppressor", {"filter_chain": "[{type: clamp, min: -1, max: 1}]"})[0]
    assert ok.successful, ok.reason
    fleet = run_refused(
        graph,
        "suppressor_node",
        "suppressor",
        "-p",
        "message_type:=fleet_command",
        "-p",
        "timeout_action:=ramp",
    )
    assert (
        fleet.returncode == 2
        and "timeout_action=ramp refused: fleet_command sends safe_command only" in fleet.stderr
    )


def _transition(probe, transition_id: int) -> bool:
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState

    client = probe.node.create_client(ChangeState, "/suppressor/change_state")
    assert client.wait_for_service(timeout_sec=20), "no lifecycle services"
    fut = client.call_async(ChangeState.Request(transition=Transition(id=transition_id)))
    probe.executor.spin_until_future_complete(fut, timeout_sec=20)
    return bool(fut.result().success)


def test_the_lifecycle_node_answers_only_while_active(graph, probe):
    from lifecycle_msgs.msg import Transition
    from std_msgs.msg import Float64MultiArray

    params = {"message_type": "float64_multi_array", "action_dim": 1, "beta": 0.5, "watchdog_timeout": 0.0}
    node = graph.start("suppressor_node", "suppressor_lifecycle", "suppressor", params=params)
    out = probe.collect(Float64MultiArray, "/quad/cmd")
    pub = probe.publisher(Float64MultiArray, "/quad/cmd_raw")
    assert _transition(probe, Transition.TRANSITION_CONFIGURE), node.log()
    assert probe.wait_matched(pub, outputs=(out,)), node.log()
    for _ in range(5):  # configured, inactive: nothing goes out
        pub.publish(Float64MultiArray(data=[1.0]))
        probe.spin_for(0.05)
    assert out == []
    assert _transition(probe, Transition.TRANSITION_ACTIVATE), node.log()
    assert probe.prime(pub, Float64MultiArray(data=[4.0]), out), node.log()
    assert out[0].data[0] == 4.0  # a fresh filter: the inactive inputs left no state
    assert _transition(probe, Transition.TRANSITION_DEACTIVATE), node.log()
    probe.spin_for(0.3)
    n = len(out)
    for _ in range(5):
        pub.publish(Float64MultiArray(data=[0.0]))
        probe.spin_for(0.05)
    assert len(out) == n
    assert _transition(probe, Transition.TRANSITION_CLEANUP), node.log()
    assert probe.spin_until(lambda: pub.get_subscription_count() == 0, 10)  # the topics are gone


def test_a_transition_not_valid_in_the_current_state_is_refused_and_the_node_stays(graph, probe):
    """Issue 32 item 1: activate while unconfigured, configure twice (a manager re-sending): rclpy's
    service raised RCLError and ended the process; now ``success: false`` and the same state."""
    from lifecycle_msgs.msg import Transition
    from std_msgs.msg import Float64MultiArray

    params = {"message_type": "float64_multi_array", "action_dim": 1, "watchdog_timeout": 0.0}
    node = graph.start("suppressor_node", "suppressor_lifecycle", "suppressor", params=params)
    assert not _transition(probe, Transition.TRANSITION_ACTIVATE)
    assert not _transition(probe, Transition.TRANSITION_DEACTIVATE)
    assert probe.spin_until(
        lambda: "transition 3 refused: not valid from state 'unconfigured'" in node.log(), 10
    )
    assert node.proc.poll() is None, node.log()
    assert _transition(probe, Transition.TRANSITION_CONFIGURE), node.log()
    assert not _transition(probe, Transition.TRANSITION_CONFIGURE)  # configure again: refused
    assert probe.spin_until(lambda: "not valid from state 'inactive'" in node.log(), 10), node.log()
    assert node.proc.poll() is None, node.log()
    out = probe.collect(Float64MultiArray, "/quad/cmd")
    pub = probe.publisher(Float64MultiArray, "/quad/cmd_raw")
    assert _transition(probe, Transition.TRANSITION_ACTIVATE), node.log()  # still inactive: activates
    assert probe.wait_matched(pub, outputs=(out,)), node.log()
    assert probe.prime(pub, Float64MultiArray(data=[2.0]), out), node.log()
    assert not _transition(probe, Transition.TRANSITION_ACTIVATE)
    assert node.proc.poll() is None, node.log()


def test_a_lifecycle_configure_that_cannot_succeed_fails_the_transition_and_says_why(graph, probe):
    from lifecycle_msgs.msg import Transition

    params = {"message_type": "twist", "action_dim": 3}
    node = graph.start("suppressor_node", "suppressor_lifecycle", "suppressor", params=params)
    assert not _transition(probe, Transition.TRANSITION_CONFIGURE)
    assert probe.spin_until(lambda: "configure failed: parameter action_dim=3 refused" in node.log(), 10), (
        node.log()
    )
    assert node.proc.poll() is None  # the node stays up, unconfigured, for a corrected configure
    # ... and can be corrected: action_dim was read-only, so it could never configure
    fixed = probe.set_params("suppressor", {"action_dim": 6})[0]
    assert fixed.successful, fixed.reason
    assert _transition(probe, Transition.TRANSITION_CONFIGURE), node.log()
    locked = probe.set_params("suppressor", {"action_dim": 2})[0]
    assert not locked.successful and "read-only while the node is configured" in locked.reason


def test_a_new_chain_applies_at_once_for_a_stream_without_episodes(graph, probe):
    node = _start(graph, {"message_type": "twist_stamped"})
    out = probe.collect(TwistStamped, "/quad/cmd")
    pub = probe.publisher(TwistStamped, "/quad/cmd_raw")
    assert probe.wait_matched(pub, outputs=(out,)), node.log()
    assert probe.prime(pub, _twist(2.0, 1), out), node.log()
    assert out[-1].twist.angular.z == 2.0  # the default chain at beta 1 passes it
    ok = probe.set_params("suppressor", {"filter_chain": "[{type: clamp, min: -0.5, max: 0.5}]"})[0]
    assert ok.successful, ok.reason
    n = len(out)
    pub.publish(_twist(2.0, 2))
    assert probe.spin_until(lambda: any(m.twist.angular.z == 0.5 for m in out[n:]), 5), node.log()
