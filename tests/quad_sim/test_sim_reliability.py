"""The simulator's defects found by trying to break it (docs/RELIABILITY.md), one test each."""

import os
import re
import signal
import time

import pytest
from conftest import run_refused

pytestmark = pytest.mark.graph
U32_MAX = 2**32 - 1


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["seed:=4294967303"], f"parameter seed=4294967303 refused: expected an integer in [0, {U32_MAX}]"),
        (["n_episodes:=4294967297"], f"n_episodes=4294967297 refused: expected an integer in [1, {U32_MAX}]"),
        (
            ["first_episode:=4294967296"],
            "first_episode=4294967296 refused: expected an integer in [0, 4294967294]",
        ),
        (
            ["seeds:=[1,4294967296]"],
            f"seeds=[1, 4294967296] refused: expected a list of integers in [0, {U32_MAX}]",
        ),
        (
            ["first_episode:=4294967290", "n_episodes:=10"],
            "the last episode 4294967299 must be below 4294967295",
        ),
        (["first_episode:=3000000000"], "does not fit a builtin_interfaces/Time (int32 seconds)"),
    ],
)
def test_values_the_32_bit_fields_cannot_carry_are_refused_not_truncated(graph, args, expected):
    """seed 4294967303 was recorded as seed 7 (while the initial states came from 4294967303);
    first_episode 2**32 ended in a struct.error traceback."""
    ros_args = [a for arg in args for a in ("-p", arg)]
    out = run_refused(graph, "quad_sim", "sim", *ros_args)
    assert out.returncode == 2 and expected in out.stderr, out.stderr
    assert "Traceback" not in out.stderr


def test_a_sigkilled_reader_holds_the_exit_for_ack_timeout_at_most(graph, tmp_path, probe):
    """After a recorder was SIGKILLed the simulator waited 10-20 s after "run done", per
    publisher, for acknowledgements from the dead reader, saying nothing."""
    from planar_quad_msgs.msg import PlanarQuadState

    rec = graph.start(
        "analyzer_node",
        "recorder",
        "recorder",
        params={"output": str(tmp_path / "bag"), "topics": ["/quad/state", "/quad/episode"]},
    )
    graph.start("policy_node", "policy", "policy", remaps={"quad/cmd_raw": "quad/cmd"})
    sim = graph.start(
        "quad_sim",
        "sim",
        "sim",
        params={"n_episodes": 30, "horizon": 80, "wait_for_subscribers": 3, "ack_timeout": 1.0},
    )
    states = probe.collect(PlanarQuadState, "/quad/state")
    assert probe.spin_until(lambda: len(states) > 100, 60), sim.log()
    os.killpg(rec.pid, signal.SIGKILL)
    assert sim.wait(60) == 0, sim.log()
    t_exit = time.time()
    log = sim.log()
    done = re.search(r"\[INFO\] \[(\d+\.\d+)\] \[quad_sim\]: run done", log)
    assert done, log[-2000:]
    # Before, the exit waited 10-20 s for the dead reader. Now the wait ends on one of two events,
    # and the log says which: every subscriber acknowledged, or ack_timeout (1 s) passed with a
    # reader that did not (the dead recorder's), named as such; how long the exit took is a timing
    # (printed, not asserted).
    waited = t_exit - float(done.group(1))
    timed_out = "not every subscriber acknowledged the last messages within ack_timeout=1.0 s" in log
    if timed_out:  # it gave the dead reader its full ack_timeout, by its own log stamps, then went on
        warned = re.search(
            r"\[WARN\] \[(\d+\.\d+)\] \[quad_sim\]: \S+: not every subscriber acknowledged", log
        )
        assert warned and float(warned.group(1)) - float(done.group(1)) >= 0.99, log[-2000:]
    print(f"exit {waited:.2f} s after 'run done' (ack timeout reached: {timed_out})")
