"""The simulator node's timing modes, one driver each, chosen once at start-up.

A driver owns its topics and its state: lockstep (publish state k, wait for the command
answering (episode, k), integrate), realtime (ticks on an absolute schedule, zero-order hold
of the latest command, late commands counted) and fleet (:mod:`quad_sim.fleet_driver`).
The node (:mod:`quad_sim.sim_node`) owns parameters, start-up, the handshake and episode info.
The one-vehicle state, command and /clock go as serialized CDR (:mod:`planar_quad_common.cdr`).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from planar_quad_common import cdr, protocol
from planar_quad_common.node import ManagedNode
from planar_quad_common.qos import LATCHED_QOS, STREAM_QOS, STREAM_WRITER_QOS
from planar_quad_msgs.msg import PlanarQuadState, RotorCommand
from quad_sim.scenarios import Scenario
from quad_sim.sim_core import EpisodeSimulator, sim_time


def stamp_parts(t: float) -> tuple[int, int]:
    """``(sec, nanosec)`` of simulation time ``t``."""
    sec = math.floor(t)
    return sec, min(round((t - sec) * 1e9), 999_999_999)


class SimHost(ManagedNode):
    """What a driver uses of the simulator node (:class:`quad_sim.sim_node.SimNode`)."""

    p: dict[str, Any]
    scenario: Scenario
    driver: Driver
    pub_info: Any
    pub_clock: Any
    #: x_0 of each rollout between its STARTED record and its last (see :meth:`publish_info`).
    _x0: dict[tuple[int, int], np.ndarray]

    def publish_info(
        self,
        status: int,
        reason: str,
        seed: int,
        episode: int,
        steps: int,
        late: int = 0,
        jitter: tuple[float, float] | None = None,
        x0: np.ndarray | None = None,
    ) -> None:
        """The latched EpisodeInfo of one rollout; ``jitter`` is (p99 period deviation, max period),
        ``x0`` its initial state when the caller holds it (a fleet's reset drew it). Published as
        bytes (:func:`planar_quad_common.cdr.encode_episode_info`): a fleet batch starts and ends
        with one per rollout, 288 per CI-3 run."""
        r = cdr.EpisodeInfoRecord()
        r.frame_id = r.scenario = self.scenario.key
        r.seed, r.episode, r.n_episodes, r.horizon = seed, episode, self.driver.n_rollouts, self.p["horizon"]
        r.dt, r.noise_level, r.noise_kind = (
            self.scenario.dt,
            float(self.p["noise_level"]),
            self.p["noise_kind"],
        )
        r.beta, r.condition = float(self.p["beta"]), self.p["condition"]
        r.suppressor_mode, r.timing_mode = self.p["suppressor_mode"], self.p["timing_mode"]
        r.status, r.steps_completed, r.late_commands, r.reason = status, steps, late, reason
        r.period_jitter_p99, r.period_max = (
            (float(jitter[0]), float(jitter[1])) if jitter is not None else (0.0, 0.0)
        )
        # the rollout's x_0, drawn once for its two records (its seeded draw costs 0.1 ms)
        key = (seed, episode)
        if status == protocol.STATUS_STARTED:
            x0 = self._x0[key] = self.scenario.initial_state(seed, episode) if x0 is None else x0
        else:
            kept = self._x0.pop(key, None)
            x0 = (
                x0
                if x0 is not None
                else kept
                if kept is not None
                else self.scenario.initial_state(seed, episode)
            )
        r.initial_state = tuple(float(v) for v in x0)
        sec, nanosec = stamp_parts(sim_time(episode, 0, self.p["horizon"], self.scenario.dt))
        self.pub_info.publish(cdr.encode_episode_info(r, sec, nanosec))

    def handshake_answered(self) -> None:
        raise NotImplementedError

    def finish(self) -> None:
        raise NotImplementedError


class Driver:
    """What every timing mode shares: the run's tally and the hooks the node calls."""

    info_qos = LATCHED_QOS

    def __init__(self, node: SimHost) -> None:
        self.node = node
        self.p = node.p
        self.scenario = node.scenario
        self.episodes = range(self.p["first_episode"], self.p["first_episode"] + self.p["n_episodes"])
        self.completed = 0
        self.aborted: list[tuple[int, str]] = []
        self.stale = 0
        self.running = False  # an episode (or batch) is in progress
        self.t_sent = 0.0  # wall time the pending state went out
        self.watch_timer: Any = None

    @property
    def n_rollouts(self) -> int:
        return self.p["n_episodes"]

    def publish_handshake(self) -> None:
        raise NotImplementedError

    def start(self) -> None:
        """The handshake is done and peers are settled: run the first episode."""
        raise NotImplementedError

    def set_state_limit(self, limit: float) -> None:
        raise NotImplementedError

    def on_deadline(self) -> None:
        """A realtime tick (only the realtime driver sets the node's deadline)."""

    def stop(self) -> None:
        """The run is over: no more timers."""
        if self.watch_timer is not None:
            self.watch_timer.cancel()

    def _watch(self, check: Callable[[], None]) -> None:
        self.watch_timer = self.node.create_timer(min(0.02, self.p["cmd_timeout"] / 4), check)

    def _timed_out(self) -> bool:
        return self.running and time.monotonic() - self.t_sent > self.p["cmd_timeout"]


class EpisodeDriver(Driver):
    """One vehicle per message (quad/state, quad/cmd): what lockstep and realtime share."""

    def __init__(self, node: SimHost) -> None:
        super().__init__(node)
        self.sim = EpisodeSimulator(self.scenario, self.p["seed"], self.p["horizon"], self.p["state_limit"])
        self.next_index = 0
        self.pub_state = node.create_publisher(PlanarQuadState, protocol.STATE, STREAM_WRITER_QOS)
        self.sub_cmd = node.create_subscription(
            RotorCommand, protocol.COMMAND, self._on_raw, STREAM_QOS, raw=True
        )

    def set_state_limit(self, limit: float) -> None:
        self.sim.state_limit = limit

    def publish_handshake(self) -> None:
        msg = PlanarQuadState(episode=protocol.HANDSHAKE_EPISODE, step=0, terminal=False)
        msg.header.frame_id = self.scenario.key
        msg.state = np.asarray(self.scenario.x_op, dtype=float)
        self.pub_state.publish(msg)

    def _on_raw(self, raw: bytes) -> None:
        try:
            episode, step, u = cdr.decode_command_tuple(raw)
        except ValueError as exc:
            self.node.refuse_message("command", exc)
            return
        if episode == protocol.HANDSHAKE_EPISODE:
            self.node.handshake_answered()
        elif not self.running or episode != self.sim.episode or step > self.sim.step:
            self.stale += 1
        else:
            self.on_command(step, u)

    def on_command(self, step: int, u: tuple[float, ...]) -> None:
        raise NotImplementedError

    def reset_episode(self) -> None:
        """Per-episode state of the mode, cleared before each episode."""

    def start_next_episode(self) -> None:
        if self.next_index >= len(self.episodes):
            self.node.finish()
            return
        episode = self.episodes[self.next_index]
        self.next_index += 1
        self.sim.reset(episode)
        self.reset_episode()
        self.running = True
        self.publish_info(protocol.STATUS_STARTED, "")
        self.publish_state(terminal=False)

    def publish_info(self, status: int, reason: str) -> None:
        self.node.publish_info(status, reason, self.p["seed"], self.sim.episode, self.sim.step)

    def end_episode(self, status: int, reason: str, state_pending: bool) -> None:
        """End the episode; ``state_pending`` says the current state is not yet published
        (it then goes out once, marked terminal), so every (episode, step) is sent once."""
        self.running = False
        if state_pending:
            self.publish_state(terminal=True)
        self.publish_info(status, reason)
        if status == protocol.STATUS_COMPLETED:
            self.completed += 1
        else:
            self.aborted.append((self.sim.episode, reason))
            self.node.get_logger().warning(
                f"episode {self.sim.episode} aborted at step {self.sim.step}: {reason}"
            )
        self.after_episode()

    def after_episode(self) -> None:
        self.start_next_episode()

    def apply(self, u: np.ndarray) -> None:
        """Apply one command to the pending state and publish what follows."""
        bad = self.sim.check_command(u)
        if bad is not None:
            self.end_episode(
                protocol.STATUS_ABORTED, f"refused command for step {self.sim.step}: {bad}", False
            )
            return
        self.sim.apply(u)
        bad = self.sim.out_of_bounds()
        if bad is not None:
            self.end_episode(protocol.STATUS_ABORTED, bad, True)
        elif self.sim.done:
            self.end_episode(protocol.STATUS_COMPLETED, "", True)
        else:
            self.publish_state(terminal=False)

    def publish_state(self, terminal: bool) -> None:
        sec, nanosec = stamp_parts(
            sim_time(self.sim.episode, self.sim.step, self.sim.horizon, self.scenario.dt)
        )
        raw = cdr.encode_state(
            cdr.header(sec, nanosec, self.scenario.key),
            self.sim.episode,
            self.sim.step,
            terminal,
            self.sim.state.tolist(),
        )
        self.t_sent = time.monotonic()
        self.pub_state.publish(raw)  # first: the state is on the lockstep's critical path, /clock is not
        if self.p["publish_clock"]:
            self.node.pub_clock.publish(cdr.encode_clock(sec, nanosec))


class LockstepDriver(EpisodeDriver):
    """Publish state k, wait for the command answering (episode, k); a missing command past
    ``cmd_timeout`` aborts the episode and the run moves on."""

    def start(self) -> None:
        self._watch(self._watchdog)
        self.start_next_episode()

    def on_command(self, step: int, u: tuple[float, ...]) -> None:
        if step != self.sim.step:
            self.stale += 1
            return
        self.apply(np.array(u))

    def _watchdog(self) -> None:
        if self._timed_out():
            self.end_episode(
                protocol.STATUS_ABORTED,
                f"no command for episode {self.sim.episode} step "
                f"{self.sim.step} within cmd_timeout={self.p['cmd_timeout']} s",
                False,
            )


class RealtimeDriver(EpisodeDriver):
    """Ticks at the control rate on an absolute schedule; each tick applies the command that
    answers the pending step, or holds the last one (zero-order hold) and counts it late."""

    def __init__(self, node: SimHost) -> None:
        super().__init__(node)
        self.period = self.scenario.dt / self.p["realtime_factor"]
        # the active wait takes at most a quarter of a period (a fast realtime_factor keeps it)
        node.deadline_margin = min(float(self.p["deadline_margin"]), 0.25 * self.period)
        self.reset_episode()

    def reset_episode(self) -> None:
        self.late = 0
        self.periods: list[float] = []  # wall-clock periods of this episode's ticks
        self.t_tick: float | None = None
        self.latest_cmd: tuple[int, tuple[float, ...]] | None = None  # (step, u) of the latest command
        self.u_hold = np.asarray(self.scenario.u_op, dtype=float)
        self.t_last_cmd = time.monotonic()

    def start(self) -> None:
        priority = self.p["sched_priority"]
        applied = False
        if priority:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
                self.node.get_logger().info(f"SCHED_FIFO priority {priority}")
                applied = True
            except OSError as exc:
                self.node.get_logger().warning(
                    f"sched_priority={priority} not applied ({exc}); running with normal scheduling"
                )
        inherited = os.sched_getscheduler(0) in (os.SCHED_FIFO, os.SCHED_RR)
        if not applied and inherited:  # started under chrt, as the whole chain can be
            level = os.sched_getparam(0).sched_priority
            self.node.get_logger().info(f"real-time scheduling inherited (priority {level})")
        elif not applied:
            self.node.get_logger().warning(
                "realtime mode with normal scheduling: the ticks' period jitter follows the machine's "
                "load (measured figures, and sched_priority for SCHED_FIFO with CAP_SYS_NICE or root: "
                "docs/operations.md, bench/realtime_rate.py)"
            )
        self.start_next_episode()
        self.node.deadline = time.monotonic() + self.period  # ticks on an absolute schedule

    def on_command(self, step: int, u: tuple[float, ...]) -> None:
        self.latest_cmd = (step, u)
        self.t_last_cmd = time.monotonic()

    def after_episode(self) -> None:
        if self.next_index >= len(self.episodes):
            self.node.finish()  # otherwise the next tick starts the next episode

    def publish_info(self, status: int, reason: str) -> None:
        jitter = None
        if status != protocol.STATUS_STARTED and self.periods:
            dev = np.abs(np.asarray(self.periods) - self.period)
            jitter = (float(np.quantile(dev, 0.99)), float(max(self.periods)))
        self.node.publish_info(
            status, reason, self.p["seed"], self.sim.episode, self.sim.step, self.late, jitter
        )

    def on_deadline(self) -> None:
        """Due every ``period`` on an absolute schedule (a late tick does not shift the later
        ones; ticks missed entirely are skipped, not bunched)."""
        deadline = self.node.deadline
        assert deadline is not None
        deadline += self.period
        now = time.monotonic()
        if deadline < now:
            deadline += self.period * np.ceil((now - deadline) / self.period)
        self.node.deadline = deadline
        self._tick()

    def _tick(self) -> None:
        """Integrate the pending state with the command that answers it, or hold the last one."""
        if not self.running:
            self.start_next_episode()
            return
        now = time.monotonic()
        if now - self.t_last_cmd > self.p["cmd_timeout"]:
            self.end_episode(
                protocol.STATUS_ABORTED,
                f"no command in episode {self.sim.episode} for more than "
                f"cmd_timeout={self.p['cmd_timeout']} s (at step {self.sim.step})",
                False,
            )
            return
        if self.t_tick is not None:
            self.periods.append(now - self.t_tick)
        self.t_tick = now
        cmd = self.latest_cmd
        if cmd is not None and cmd[0] == self.sim.step:
            self.u_hold = np.array(cmd[1])
        else:
            self.late += 1  # zero-order hold of the last applied command
        self.apply(self.u_hold)
