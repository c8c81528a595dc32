"""The plant node's timing modes, one driver each, chosen once at start-up, for any plant.

A driver owns its topics and its state: lockstep (publish state k, wait for the command
answering (episode, k), integrate), realtime (ticks on an absolute schedule, zero-order hold
of the latest command, late commands counted) and fleet (:mod:`planar_quad_common.plant_fleet`).
The node (:mod:`planar_quad_common.plant_node`) owns parameters, start-up, the handshake and
episode info; the plant (:class:`Plant`: the quadrotor, a Gymnasium env) its cores, message types
and codecs. States, commands and /clock go as serialized CDR.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from planar_quad_common import cdr, protocol
from planar_quad_common.plant_node import PlantNode
from planar_quad_common.qos import LATCHED_QOS, STREAM_QOS, STREAM_WRITER_QOS
from planar_quad_common.rollouts import sim_time, stamp_parts


class EpisodeCore(Protocol):
    """One rollout at a time: ``reset(episode)``, then ``apply(u)`` per step."""

    seed: int
    episode: int
    step: int
    horizon: int
    state_limit: float

    def reset(self, episode: int) -> Any: ...

    def check_command(self, u: np.ndarray) -> str | None: ...

    def apply(self, u: np.ndarray) -> Any: ...

    def outcome(self) -> tuple[int, str] | None:
        """After a step: ``(status, reason)`` when the episode has ended, else None."""
        ...


class FleetCore(Protocol):
    """Several rollouts ``(seed, episode)`` advanced together (see :class:`EpisodeCore`)."""

    slots: list[tuple[int, int]]
    step: int
    horizon: int
    state_limit: float
    active: np.ndarray

    def reset(self, slots: list[tuple[int, int]]) -> Any: ...

    def apply(self, u: np.ndarray) -> Any: ...

    def abort(self, i: int, reason: str) -> None: ...

    def finish(self) -> None:
        """The batch is done: mark the slots the horizon ended (if the core keeps such marks)."""
        ...

    def outcome(self, i: int) -> tuple[int, str]: ...

    def initial_state(self, i: int) -> np.ndarray | None: ...

    def steps_completed(self, i: int) -> int: ...

    @property
    def done(self) -> bool: ...


class Plant(Protocol):
    """What a plant gives the drivers: its name, period, cores, message types, topics, codecs."""

    key: str
    dt: float
    act_dim: int
    u_rest: np.ndarray
    episode_info_type: type
    #: Message types: state, command, fleet_state, fleet_command.
    types: dict[str, type]
    #: Topic names: state, command, fleet_state, fleet_command, episode.
    topics: dict[str, str]

    def episode_core(self, p: dict[str, Any]) -> EpisodeCore: ...

    def fleet_core(self, p: dict[str, Any]) -> FleetCore: ...

    def initial_state(self, seed: int, episode: int) -> np.ndarray: ...

    def handshake_state(self) -> Any: ...

    def fleet_handshake(self) -> Any: ...

    def encode_state(self, hdr: bytes, core: Any, terminal: bool) -> bytes: ...

    def decode_command(self, raw: bytes) -> tuple[int, int, Any]: ...

    def encode_fleet_state(
        self, hdr: bytes, batch: int, core: Any, terminal: bool, rollouts: bytes
    ) -> bytes: ...


class Driver:
    """What every timing mode shares: the run's tally and the hooks the node calls."""

    info_qos = LATCHED_QOS

    def __init__(self, node: PlantNode) -> None:
        self.node = node
        self.p = node.p
        self.plant: Plant = node.plant
        self.episodes = range(self.p["first_episode"], self.p["first_episode"] + self.p["n_episodes"])
        self.completed = 0
        self.aborted: list[tuple[int, str]] = []
        self.stale = 0
        self.running = False  # an episode (or batch) is in progress
        self.t_sent = 0.0  # wall time the pending state went out
        self.watch_timer: Any = None

    @property
    def n_rollouts(self) -> int:
        return int(self.p["n_episodes"])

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
    """One rollout per message (the plant's state and command topics): what lockstep and
    realtime share."""

    def __init__(self, node: PlantNode) -> None:
        super().__init__(node)
        self.sim = self.plant.episode_core(self.p)
        self.next_index = 0
        types, topics = self.plant.types, self.plant.topics
        self.pub_state = node.create_publisher(types["state"], topics["state"], STREAM_WRITER_QOS)
        self.sub_cmd = node.create_subscription(
            types["command"], topics["command"], self._on_raw, STREAM_QOS, raw=True
        )

    def set_state_limit(self, limit: float) -> None:
        self.sim.state_limit = limit

    def publish_handshake(self) -> None:
        self.pub_state.publish(self.plant.handshake_state())

    def _on_raw(self, raw: bytes) -> None:
        try:
            episode, step, u = self.plant.decode_command(raw)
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
        ended = self.sim.outcome()
        if ended is not None:
            self.end_episode(*ended, True)
        else:
            self.publish_state(terminal=False)

    def publish_state(self, terminal: bool) -> None:
        sec, nanosec = stamp_parts(sim_time(self.sim.episode, self.sim.step, self.sim.horizon, self.plant.dt))
        raw = self.plant.encode_state(cdr.header(sec, nanosec, self.plant.key), self.sim, terminal)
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

    def __init__(self, node: PlantNode) -> None:
        super().__init__(node)
        self.period = self.plant.dt / self.p["realtime_factor"]
        # the active wait takes at most a quarter of a period (a fast realtime_factor keeps it)
        node.deadline_margin = min(float(self.p["deadline_margin"]), 0.25 * self.period)
        self.reset_episode()

    def reset_episode(self) -> None:
        self.late = 0
        self.periods: list[float] = []  # wall-clock periods of this episode's ticks
        self.t_tick: float | None = None
        self.latest_cmd: tuple[int, tuple[float, ...]] | None = None  # (step, u) of the latest command
        self.u_hold = np.asarray(self.plant.u_rest, dtype=float)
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
