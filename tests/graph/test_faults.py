"""Faults mid-run: a killed node ends in a clear report and the harness never hangs."""

import os
import re
import signal
import threading
import time

import pytest
from conftest import Probe

from analyzer_node.graph_bags.episodes import iter_episodes
from planar_quad_eval.graph.run import run_graph
from planar_quad_eval.graph.spec import GraphRunSpec
from planar_quad_msgs.msg import PlanarQuadState, SuppressorStatus

pytestmark = pytest.mark.graph

SUPPRESSOR = {
    "mode": "injection",
    "beta": 0.85,
    "noise_kind": "white",
    "noise_std": 0.05,
    "watchdog_timeout": 0.2,
    "safe_command_period": 0.05,
}


class Killer:
    """Watches the graph from a probe; at (episode, step) it SIGKILLs one node's process group."""

    def __init__(self, victim: str, episode: int, step: int) -> None:
        self.victim, self.at = victim, (episode, step)
        self.t_kill_wall: float | None = None  # the kill on the clock of the nodes' log lines
        self.status: list[SuppressorStatus] = []  # in publish order; when they arrived is no clue
        self.thread: threading.Thread | None = None
        self.error: BaseException | None = None
        self.stop = threading.Event()  # set by the test once it has seen what it waits for

    def __call__(self, nodes: dict, domain: int) -> None:
        self.thread = threading.Thread(target=self._run, args=(nodes, domain), daemon=True)
        self.thread.start()

    def _run(self, nodes: dict, domain: int) -> None:
        try:
            probe = Probe(domain)
            try:
                last: list = [(-1, -1)]

                def on_state(m: PlanarQuadState) -> None:
                    if m.episode != PlanarQuadState.HANDSHAKE_EPISODE:
                        last[0] = (m.episode, m.step)

                # Every status, in publish order (a deep reliable queue): the probe may lag the
                # chain by seconds under load, so the test goes by their order, never by when
                # they arrived. The status subscription first, and the state one only once it has
                # found the suppressor's writer: the simulator starts on the probe's state
                # subscription, and a busy CI run once never saw the kill point (most likely
                # its status subscription had not matched before the run ended).
                status_sub = probe.node.create_subscription(
                    SuppressorStatus,
                    "/quad/suppressor/status",
                    self.status.append,
                    100_000,
                )
                assert probe.spin_until(lambda: status_sub.get_publisher_count() > 0, 60), (
                    "the probe never found the suppressor's status writer"
                )
                # The newest state only (depth 1): the kill point follows the chain, not a backlog.
                probe.node.create_subscription(PlanarQuadState, "/quad/state", on_state, 1)
                # ... and not before a raw status came (the writer may match the probe later
                # than the probe matched it).
                assert probe.spin_until(
                    lambda: last[0] >= self.at and any(not m.watchdog_active for m in self.status), 60
                ), ("the run never reached the kill point", last[0], len(self.status))
                os.killpg(nodes[self.victim].pid, signal.SIGKILL)
                self.t_kill_wall = time.time()
                # The reader keeps what arrived after its writers ended: spin until the test
                # has what it waits for (bounded).
                probe.spin_until(self.stop.is_set, 120)
            finally:
                probe.close()
        except BaseException as exc:  # reported by the test, not lost in the thread
            self.error = exc


def _run(tmp_path, killer: Killer, n_episodes: int = 8, wait_for=None, **spec_kw) -> tuple:
    # The simulator also waits for the killer's probe (a third state subscriber), so the probe
    # watches the run from its first step and kills at the point asked for. 400-step episodes
    # (~0.3 s at the lockstep rate): the probe, lagging the chain under load, still kills in
    # the episode asked for. (A policy dying between episodes: tests/suppressor_node/test_node.py.)
    spec = GraphRunSpec(
        scenario="nominal_hover",
        n_episodes=n_episodes,
        horizon=400,
        cmd_timeout=1.0,
        suppressor=dict(SUPPRESSOR),
        sim_params={"wait_for_subscribers": 3},
        **spec_kw,
    )
    t0 = time.monotonic()
    try:
        result = run_graph(spec, tmp_path, timeout=120, on_started=killer)
        wall = time.monotonic() - t0
        if wait_for is not None:
            deadline = time.monotonic() + 60
            while not wait_for(result) and time.monotonic() < deadline and killer.thread.is_alive():
                time.sleep(0.05)
    finally:
        killer.stop.set()
        if killer.thread is not None:
            killer.thread.join(30)
    assert killer.error is None, killer.error
    return result, wall


def _bursts(status: list[SuppressorStatus]) -> list[int]:
    """Indices of the statuses that start a watchdog burst (inactive -> active), in publish order."""
    active = [m.watchdog_active for m in status]
    return [i for i, a in enumerate(active) if a and (i == 0 or not active[i - 1])]


def _fired(log: str) -> list[float]:
    """Wall stamps of the suppressor's "no raw command" lines: one per burst, in order."""
    pattern = r"\[WARN\] \[(\d+\.\d+)\] \[suppressor\]: no raw command"
    return [float(m.group(1)) for m in re.finditer(pattern, log)]


def _fired_before(log: str, t_wall: float) -> int:
    """How many watchdog bursts the suppressor's log stamps at or before ``t_wall``."""
    return sum(t <= t_wall for t in _fired(log))


def test_killed_policy_gets_the_safe_command_an_abort_and_the_run_carries_on(tmp_path):
    killer = Killer("policy", episode=1, step=20)

    def kill_response_received(result) -> bool:
        k = _fired_before(result.logs.get("suppressor", ""), killer.t_kill_wall) if killer.t_kill_wall else 0
        return len(_bursts(list(killer.status))) > k

    result, wall = _run(tmp_path, killer, n_episodes=14, wait_for=kill_response_received, respawn=1)
    # The suppressor turns to the safe command within the watchdog timeout plus two safe-command
    # periods of the last raw command, so of the kill (its log line's stamp against the kill's).
    # (A stall of the loaded machine may trip the watchdog before the kill too: that is the
    # watchdog doing its job, and its old counters keep the plant from taking it as a step.)
    log = result.logs["suppressor"]
    fired = _fired(log)
    k = _fired_before(log, killer.t_kill_wall)  # the bursts before the kill
    after = [t - killer.t_kill_wall for t in fired[k:]]
    # it fired after the kill, and not before watchdog_timeout had passed (an ordering of events;
    # how soon after is a timing: bench/peer_kill_stall.py and docs/RELIABILITY.md measure it)
    assert after and after[0] >= SUPPRESSOR["watchdog_timeout"] * 0.99, (after, log)
    # Its safe commands reach the subscribers (Fast DDS was seen to hold every send of the graph
    # for 1.0 s after a peer's SIGKILL, docs/RELIABILITY.md). Each burst of active statuses is
    # one "no raw command" line, so the kill's response is burst k in publish order, however
    # far the probe lagged; the killed episode is the one the last raw status before it answered.
    status = killer.status
    bursts = _bursts(status)
    assert len(bursts) > k and bursts[k] > 0, (
        "the kill's safe command never reached the probe",
        k,
        len(bursts),
        [(m.episode, m.step, m.watchdog_active) for m in status[-3:]],
        log[-1500:],
    )
    first_safe = status[bursts[k]]
    killed = status[bursts[k] - 1].episode
    assert list(first_safe.u_app) == [0.0, 0.0] and first_safe.episode == killed
    eps = {ep.episode: ep for ep in iter_episodes(result.bag)}
    assert eps[killed].status == "aborted" and "no command for episode" in result.logs["quad_sim"]
    assert all(eps[e].status == "completed" for e in range(killed))
    assert eps[13].status == "completed", "the harness did not carry on after restarting the policy"
    text = "\n".join(result.problems)
    assert "policy was killed by SIGKILL" in text and "restarted, the run carried on" in text
    assert "episode(s) aborted" in text and f"(0, {killed})" in text
    assert not result.ok and result.exit_codes["quad_sim"] == 0


@pytest.mark.parametrize("victim", ["suppressor", "quad_sim"])
def test_killed_suppressor_or_simulator_ends_in_a_clear_report(tmp_path, victim):
    killer = Killer(victim, episode=1, step=40)
    result, wall = _run(tmp_path, killer)
    text = "\n".join(result.problems)
    assert f"{victim} was killed by SIGKILL" in text, (text, result.exit_codes, result.events)
    assert result.bag.joinpath("metadata.yaml").exists(), "the recorder did not close the bag"
    eps = {ep.episode: ep for ep in iter_episodes(result.bag)}
    assert eps[0].status == "completed"  # what was recorded before the kill is kept
    if victim == "suppressor":  # the simulator aborts the rest on its command timeout and ends the run
        assert result.exit_codes["quad_sim"] == 0
        first_bad = min(e for e in range(8) if e not in eps or eps[e].status != "completed")
        assert first_bad >= 1 and all(eps[e].status == "aborted" for e in range(first_bad + 1, 8))
        # The episode cut at the kill is aborted, or incomplete when the dying suppressor's last
        # command reached the simulator but not the recorder. Either way the report says so.
        assert (
            first_bad in eps and eps[first_bad].status == "aborted"
        ) or f"episode(s) [{first_bad}] incomplete in the bag" in text, text
        assert "episode(s) aborted" in text
    else:
        assert "before the run ended; the bag holds what was recorded up to then" in text
    # the harness never waits for a dead node: no run timeout was reached (the run ended by events)
    assert not any(ev.get("event") == "timeout" for ev in result.events), (result.events, wall)
