"""Parameters through the services as a hostile user sets them (docs/RELIABILITY.md, round 3,
items 1, 2, 5, 6): a deletion is refused and the node goes on, every number has a bound, beta
and a chain are refused together at start-up too, and a chain swapped mid-ramp goes on from
the last output sent."""

import numpy as np
import pytest
from conftest import run_refused
from geometry_msgs.msg import Twist

pytestmark = pytest.mark.graph


def test_deleting_a_parameter_is_refused_and_the_nodes_keep_answering(graph, probe):
    """Tried: `ros2 param delete` of beta, mode or watchdog_timeout (suppressor) and of
    wait_for_subscribers or state_limit (simulator): no answer, the node died (TypeError)."""
    sup = graph.start("suppressor_node", "suppressor", "suppressor", params={"message_type": "twist"})
    sim = graph.start("quad_sim", "sim", "quad_sim", params={"startup_timeout": 60.0})  # waits for peers
    for node, name, params in (
        # (safe_command, typed without a default, rclpy itself keeps: "Static parameter cannot be
        # undeclared")
        (sup, "suppressor", ("beta", "mode", "watchdog_timeout", "filter_chain")),
        (sim, "quad_sim", ("wait_for_subscribers", "state_limit")),
    ):
        for p in params:
            (res,) = probe.set_params(name, {p: None})
            assert not res.successful and f"parameter {p} cannot be deleted" in res.reason, (p, node.log())
        assert node.proc.poll() is None, node.log()
    (ok,) = probe.set_params("suppressor", {"beta": 0.5})  # still declared, still settable
    assert ok.successful, ok.reason
    out = probe.collect(Twist, "/quad/cmd")
    pub = probe.publisher(Twist, "/quad/cmd_raw")
    assert probe.wait_matched(pub, outputs=(out,)), sup.log()
    assert probe.prime(pub, Twist(), out), sup.log()
    assert "Traceback" not in sup.log() + sim.log()


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("max_step_skip:=4294967295", "max_step_skip=4294967295 refused: expected an integer in [0, 10000]"),
        ("diagnostics_period:=1e-9", "diagnostics_period=1e-09 refused: expected 0 or [0.1, 3600.0]"),
        ("action_dim:=100000000", "action_dim=100000000 refused: expected an integer in [1, 1024]"),
        ("qos_depth:=2147483648", "qos_depth=2147483648 refused: expected an integer in [1, 100000]"),
        ("watchdog_timeout:=1e300", "watchdog_timeout=1e+300 refused: expected a value in [0.0, 3600.0]"),
    ],
)
def test_unbounded_values_are_refused_at_start_up(graph, value, message):
    """Tried: each stalled the node, burned a core, took 1.2 GB or gave a TypeError traceback."""
    out = run_refused(graph, "suppressor_node", "suppressor", "-p", value)
    assert out.returncode == 2 and message in out.stderr and "Traceback" not in out.stderr, out.stderr


def test_beta_with_a_chain_is_refused_at_start_up_as_at_runtime(graph):
    """Tried: beta 0.5 with a filter_chain at start-up: the log said beta=0.5, nothing smoothed."""
    out = run_refused(
        graph,
        "suppressor_node",
        "suppressor",
        "-p",
        "beta:=0.5",
        "-p",
        "filter_chain:='[{type: clamp, min: -1, max: 1}]'",
    )
    assert out.returncode == 2 and "beta=0.5 and filter_chain refused together" in out.stderr, out.stderr


def test_a_rate_limit_swapped_mid_ramp_goes_on_from_the_last_output_sent(graph, probe):
    """Tried on a Twist stack: a ramp at 1/s through rate_limit, the chain changed to 2/s: the
    next output stepped 0.30 -> 1.0 (+0.70 against 0.04 allowed per period)."""
    chain = "[{type: rate_limit, max_increase: 1.0, max_decrease: 1.0}]"
    node = graph.start(
        "suppressor_node",
        "suppressor",
        "suppressor",
        params={"message_type": "twist", "filter_chain": chain, "watchdog_timeout": 0.0},
    )
    out = probe.collect(Twist, "/quad/cmd")
    pub = probe.publisher(Twist, "/quad/cmd_raw")
    assert probe.wait_matched(pub, outputs=(out,)), node.log()
    assert probe.prime(pub, Twist(), out), node.log()  # at rest at 0 (repeats change nothing)
    step = Twist()
    step.linear.x = 1.0
    for i in range(15):  # (late answers to the priming zeros may still come: count the ramp's)
        pub.publish(step)
        assert probe.spin_until(lambda i=i: sum(o.linear.x > 0 for o in out) > i, 5), node.log()
    assert out[-1].linear.x == pytest.approx(0.30)
    (ok,) = probe.set_params("suppressor", {"filter_chain": chain.replace("1.0", "2.0")})
    assert ok.successful, ok.reason
    m = len(out)
    pub.publish(step)
    assert probe.spin_until(lambda: len(out) > m, 5), node.log()
    assert np.isclose(out[-1].linear.x, 0.30 + 2.0 * 0.02), [o.linear.x for o in out[-3:]]
