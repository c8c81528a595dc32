"""quad_sim node: wires the episode core to /clock, state, command and episode-info topics.

Lockstep: publish state k, wait for the command answering (episode, k), integrate, repeat;
a missing command past ``cmd_timeout`` aborts the episode and the run moves on. Realtime: a
timer at the control rate applies the latest command (zero-order hold) and counts late ones.
The one-vehicle state, command and /clock go as serialized CDR (:mod:`quad_sim.cdr`): the
same messages on the wire, no message objects built on the lockstep's critical path.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.duration import Duration
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool

from planar_quad_msgs.msg import EpisodeInfo, FleetCommand, FleetState, PlanarQuadState, RotorCommand
from quad_sim import cdr
from quad_sim.ros_util import (
    CLOCK_QOS,
    LATCHED_QOS,
    STREAM_QOS,
    ManagedNode,
    ParamSpec,
    declare_params,
    int_at_least,
    number_in,
    one_of,
    parse_topic_counts,
    run_node,
    scenario_name,
    string_list_check,
    topic_counts_check,
)
from quad_sim.scenarios import get_scenario
from quad_sim.sim_core import EpisodeSimulator, FleetSimulator, fleet_slots, sim_time

PARAMS = [
    ParamSpec("scenario", "nominal_hover", "Scenario key or abbreviation from the scenario table.", scenario_name, True),
    ParamSpec("seed", 0, "Run seed; initial states derive from (seed, episode).", int_at_least(0), True),
    ParamSpec("n_episodes", 48, "Episodes (rollouts) in the run.", int_at_least(1), True),
    ParamSpec("fleet_size", 0, "0: one vehicle per message (quad/state, quad/cmd). N > 0: fleet mode, N rollouts "
              "per FleetState/FleetCommand message (quad/fleet/state, quad/fleet/cmd); lockstep only.",
              int_at_least(0), True),
    ParamSpec("seeds", Parameter.Type.INTEGER_ARRAY, "Fleet mode: run seeds; the rollouts are every (seed, episode), "
              "seed-major, in batches of fleet_size (unset = [seed]).", lambda v: None if all(
                  isinstance(x, int) and x >= 0 for x in v) else "expected a list of integers >= 0", True),
    ParamSpec("first_episode", 0, "Index of the first episode (to resume or split a run).", int_at_least(0), True),
    ParamSpec("horizon", 80, "Commands per episode (T).", int_at_least(1), True),
    ParamSpec("timing_mode", "lockstep", "lockstep (wait for each command) or realtime (timer, zero-order hold).",
              one_of("lockstep", "realtime"), True),
    ParamSpec("cmd_timeout", 1.0, "Wall seconds without the expected command before the episode is aborted.",
              number_in(0.0, None, lo_open=True)),
    ParamSpec("startup_timeout", 30.0, "Wall seconds to wait for peers before giving up (exit code 1).",
              number_in(0.0, None, lo_open=True)),
    ParamSpec("startup_settle", 0.2, "Wall seconds to wait after the handshake before the first episode.",
              number_in(0.0, None)),
    ParamSpec("handshake", True, "Before the first episode, repeat a HANDSHAKE_EPISODE state until a command "
              "answering it returns through the whole chain (policy, suppressor, ...)."),
    ParamSpec("wait_for_topics", Parameter.Type.STRING_ARRAY, "Also wait until each 'topic=N' has at least N "
              "subscriptions in the graph (e.g. 'quad/cmd=2' for the simulator and a recorder).", topic_counts_check),
    ParamSpec("wait_for_ready", Parameter.Type.STRING_ARRAY, "Latched std_msgs/Bool topics (e.g. a recorder's "
              "'recorder/ready') that must read true before the first episode.", string_list_check),
    ParamSpec("wait_for_subscribers", 1, "State subscribers (policy, recorder, ...) required before the run starts.",
              int_at_least(0)),
    ParamSpec("wait_for_command_publishers", 1, "Command publishers required before the run starts.", int_at_least(0)),
    ParamSpec("state_limit", 100.0, "Abort the episode when any |state component| exceeds this (0 disables).",
              number_in(0.0, None)),
    ParamSpec("realtime_factor", 1.0, "Realtime mode: wall-clock speed-up of the control timer (1 = real time).",
              number_in(0.0, None, lo_open=True), True),
    ParamSpec("publish_clock", True, "Publish /clock with the simulation time."),
    ParamSpec("sched_priority", 0, "Realtime mode: run the simulator under SCHED_FIFO with this priority (1-99; "
              "needs CAP_SYS_NICE, else a warning and normal scheduling). 0 = normal scheduling.",
              lambda v: None if isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 99
              else "expected an integer in [0, 99]", True),
    # Labels copied into EpisodeInfo so that a recorded bag describes its own run.
    ParamSpec("condition", "", "Run condition label recorded in EpisodeInfo (e.g. white, filtered)."),
    ParamSpec("noise_level", 0.0, "Label: source-noise std in normalised units.", number_in(0.0, None)),
    ParamSpec("noise_kind", "none", "Label: source-noise kind.", one_of("none", "white", "ou")),
    ParamSpec("beta", 1.0, "Label: suppressor smoothing factor in (0, 1].", number_in(0.0, 1.0, lo_open=True)),
    ParamSpec("suppressor_mode", "", "Label: suppressor mode (command, injection, or empty).",
              one_of("", "command", "injection")),
]


def _stamp_parts(t: float) -> tuple[int, int]:
    """``(sec, nanosec)`` of simulation time ``t``."""
    sec = math.floor(t)
    return sec, min(round((t - sec) * 1e9), 999_999_999)


def _stamp(t: float) -> Time:
    sec, nanosec = _stamp_parts(t)
    return Time(sec=sec, nanosec=nanosec)


class SimNode(ManagedNode):
    """Planar-quadrotor simulator node (see module docstring)."""

    def __init__(self) -> None:
        super().__init__("quad_sim")
        self.p = declare_params(self, PARAMS, self._on_change)
        self.scenario = get_scenario(self.p["scenario"])
        self.sim = EpisodeSimulator(self.scenario, self.p["seed"], self.p["horizon"], self.p["state_limit"])
        self.lockstep = self.p["timing_mode"] == "lockstep"
        self.episodes = range(self.p["first_episode"], self.p["first_episode"] + self.p["n_episodes"])
        self.fleet_size = int(self.p["fleet_size"])
        info_qos = LATCHED_QOS
        if self.fleet_size:
            if not self.lockstep:
                raise ValueError(f"parameter fleet_size={self.fleet_size} refused: fleet mode needs "
                                 f"timing_mode lockstep, got {self.p['timing_mode']!r}")
            seeds = list(self.p["seeds"] or [self.p["seed"]])
            self.batches = fleet_slots(seeds, self.episodes, self.fleet_size)
            self.fleet = FleetSimulator(self.scenario, self.p["horizon"], self.p["state_limit"])
            self.batch = -1
            # Every slot's EpisodeInfo goes out in one burst at batch start and end: keep them all.
            info_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(10, 2 * self.fleet_size),
                                  reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
            self.pub_state = self.create_publisher(FleetState, "quad/fleet/state", STREAM_QOS)
            self.sub_cmd = self.create_subscription(FleetCommand, "quad/fleet/cmd", self._on_fleet_cmd, STREAM_QOS)
        else:
            self.pub_state = self.create_publisher(PlanarQuadState, "quad/state", STREAM_QOS)
            self.sub_cmd = self.create_subscription(RotorCommand, "quad/cmd", self._on_cmd, STREAM_QOS, raw=True)
        self.pub_info = self.create_publisher(EpisodeInfo, "quad/episode", info_qos)
        self.pub_clock = self.create_publisher(Clock, "/clock", CLOCK_QOS)
        self.next_index = 0
        self.running = False  # an episode is in progress
        self.t_sent = 0.0  # wall time the pending state went out
        self.t_last_cmd = 0.0  # realtime: wall time of the last command of this episode
        self.u_hold = np.asarray(self.scenario.u_op, dtype=float)
        self.latest_cmd: tuple[int, tuple[float, ...]] | None = None  # realtime: (step, u) of the latest
        self.late = 0
        self.periods: list[float] = []  # realtime: wall-clock periods of this episode's ticks
        self.t_tick: float | None = None
        self.stale = 0
        self.completed = 0
        self.aborted: list[tuple[int, str]] = []
        self.t_start = time.monotonic()
        self.t_matched: float | None = None
        self.topic_counts = parse_topic_counts(self.p["wait_for_topics"] or [])
        self.ready_topics = list(self.p["wait_for_ready"] or [])
        self.ready_flags: dict[str, bool] = {}
        for topic in self.ready_topics:
            self.create_subscription(Bool, topic, lambda m, t=topic: self.ready_flags.__setitem__(t, m.data), LATCHED_QOS)
        self.handshake_done = False
        self.t_handshake = 0.0
        self.startup_timer = self.create_timer(0.02, self._startup)
        self.watch_timer = None
        self.get_logger().info(
            f"scenario={self.scenario.key} seed={self.p['seed']} episodes={self.p['n_episodes']} "
            f"horizon={self.p['horizon']} mode={self.p['timing_mode']} dt={self.scenario.dt}"
        )

    def _on_change(self, values: dict) -> None:
        self.p.update(values)
        if "state_limit" in values:
            self.sim.state_limit = float(values["state_limit"])
            if self.fleet_size:
                self.fleet.state_limit = float(values["state_limit"])

    # --- start-up -------------------------------------------------------------------
    def _missing_peers(self) -> list[str]:
        """What the graph still lacks before the run can start (empty when ready)."""
        missing = []
        n_sub = self.pub_state.get_subscription_count()
        if n_sub < self.p["wait_for_subscribers"]:
            missing.append(f"{n_sub} state subscribers (need {self.p['wait_for_subscribers']})")
        n_pub = self.sub_cmd.get_publisher_count()
        if n_pub < self.p["wait_for_command_publishers"]:
            missing.append(f"{n_pub} command publishers (need {self.p['wait_for_command_publishers']})")
        for topic in self.ready_topics:
            if not self.ready_flags.get(topic, False):
                missing.append(f"{topic} not yet true")
        for topic, need in self.topic_counts.items():
            have = self.count_subscribers(topic)
            if have < need:
                missing.append(f"{have} subscriptions on {topic} (need {need})")
        return missing

    def _startup(self) -> None:
        now = time.monotonic()
        missing = self._missing_peers()
        awaiting_handshake = self.p["handshake"] and self.p["wait_for_command_publishers"] > 0 and not self.handshake_done
        if not missing and awaiting_handshake and now - self.t_handshake >= 0.1:
            self._publish_handshake()  # peers are there: probe the whole chain, every 0.1 s
        if missing or awaiting_handshake:
            self.t_matched = None
            if now - self.t_start > self.p["startup_timeout"]:
                if awaiting_handshake:
                    missing.append("no answer to the handshake state through the command chain")
                self.get_logger().error(
                    f"peers not found within startup_timeout={self.p['startup_timeout']} s: " + "; ".join(missing)
                )
                self.exit_code = 1
                self.finished = True
            return
        if self.t_matched is None:
            self.t_matched = now
        if now - self.t_matched < self.p["startup_settle"]:
            return
        self.startup_timer.cancel()
        if self.fleet_size:
            self.watch_timer = self.create_timer(min(0.02, self.p["cmd_timeout"] / 4), self._fleet_watchdog)
            self._start_next_batch()
        elif self.lockstep:
            self.watch_timer = self.create_timer(min(0.02, self.p["cmd_timeout"] / 4), self._watchdog)
            self._start_next_episode()
        else:
            self.period = self.scenario.dt / self.p["realtime_factor"]
            if self.p["sched_priority"]:
                try:
                    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.p["sched_priority"]))
                    self.get_logger().info(f"SCHED_FIFO priority {self.p['sched_priority']}")
                except (PermissionError, OSError) as exc:
                    self.get_logger().warning(f"sched_priority={self.p['sched_priority']} not applied ({exc}); "
                                              "running with normal scheduling")
            self._start_next_episode()
            self.deadline = time.monotonic() + self.period  # ticks on an absolute schedule

    # --- episodes -------------------------------------------------------------------
    def _start_next_episode(self) -> None:
        if self.next_index >= len(self.episodes):
            self._finish()
            return
        episode = self.episodes[self.next_index]
        self.next_index += 1
        self.sim.reset(episode)
        self.late = 0
        self.periods = []
        self.t_tick = None
        self.latest_cmd = None
        self.u_hold = np.asarray(self.scenario.u_op, dtype=float)
        self.t_last_cmd = time.monotonic()
        self.running = True
        self._publish_info(EpisodeInfo.STATUS_STARTED, "")
        self._publish_state(terminal=False)

    def _end_episode(self, status: int, reason: str, state_pending: bool) -> None:
        """End the episode; ``state_pending`` says the current state is not yet published
        (it then goes out once, marked terminal), so every (episode, step) is sent once."""
        self.running = False
        if state_pending:
            self._publish_state(terminal=True)
        self._publish_info(status, reason)
        if status == EpisodeInfo.STATUS_COMPLETED:
            self.completed += 1
        else:
            self.aborted.append((self.sim.episode, reason))
            self.get_logger().warning(f"episode {self.sim.episode} aborted at step {self.sim.step}: {reason}")
        if self.lockstep:
            self._start_next_episode()
        elif self.next_index >= len(self.episodes):
            self._finish()

    def _apply(self, u: np.ndarray) -> None:
        """Apply one command to the pending state and publish what follows."""
        bad = self.sim.check_command(u)
        if bad is not None:
            self._end_episode(EpisodeInfo.STATUS_ABORTED, f"refused command for step {self.sim.step}: {bad}", False)
            return
        self.sim.apply(u)
        bad = self.sim.out_of_bounds()
        if bad is not None:
            self._end_episode(EpisodeInfo.STATUS_ABORTED, bad, True)
        elif self.sim.done:
            self._end_episode(EpisodeInfo.STATUS_COMPLETED, "", True)
        else:
            self._publish_state(terminal=False)

    # --- lockstep -------------------------------------------------------------------
    def _publish_handshake(self) -> None:
        self.t_handshake = time.monotonic()
        if self.fleet_size:
            fmsg = FleetState(batch=FleetState.HANDSHAKE_BATCH, step=0, terminal=False, seed=[0], episode=[0],
                              active=[True])
            fmsg.header.frame_id = self.scenario.key
            fmsg.state = np.asarray(self.scenario.x_op, dtype=float).tolist()
            self.pub_state.publish(fmsg)
            return
        msg = PlanarQuadState(episode=PlanarQuadState.HANDSHAKE_EPISODE, step=0, terminal=False)
        msg.header.frame_id = self.scenario.key
        msg.state = np.asarray(self.scenario.x_op, dtype=float)
        self.pub_state.publish(msg)

    def _handshake_answered(self) -> None:
        if not self.handshake_done:
            self.handshake_done = True
            self.get_logger().info("handshake answered: the command chain is connected")

    def _on_cmd(self, raw: bytes) -> None:
        try:
            episode, step, u = cdr.decode_command_tuple(raw)
        except ValueError as exc:
            self.refuse_message("command", exc)
            return
        if episode == PlanarQuadState.HANDSHAKE_EPISODE:
            self._handshake_answered()
            return
        if not self.running or episode != self.sim.episode or step > self.sim.step:
            self.stale += 1
            return
        if self.lockstep:
            if step != self.sim.step:
                self.stale += 1
                return
            self._apply(np.array(u))
        else:
            self.latest_cmd = (step, u)
            self.t_last_cmd = time.monotonic()

    def _watchdog(self) -> None:
        if self.running and time.monotonic() - self.t_sent > self.p["cmd_timeout"]:
            self._end_episode(
                EpisodeInfo.STATUS_ABORTED,
                f"no command for episode {self.sim.episode} step {self.sim.step} within "
                f"cmd_timeout={self.p['cmd_timeout']} s",
                False,
            )

    # --- realtime -------------------------------------------------------------------
    def on_deadline(self) -> None:
        """Realtime tick: due every ``period`` on an absolute schedule (a late tick does not
        shift the later ones; ticks missed entirely are skipped, not bunched)."""
        self.deadline += self.period
        now = time.monotonic()
        if self.deadline < now:
            self.deadline += self.period * np.ceil((now - self.deadline) / self.period)
        self._tick()

    def _tick(self) -> None:
        """Integrate the pending state with the command that answers it, or hold the last one."""
        if not self.running:
            self._start_next_episode()
            return
        if time.monotonic() - self.t_last_cmd > self.p["cmd_timeout"]:
            self._end_episode(
                EpisodeInfo.STATUS_ABORTED,
                f"no command in episode {self.sim.episode} for more than cmd_timeout="
                f"{self.p['cmd_timeout']} s (at step {self.sim.step})",
                False,
            )
            return
        now = time.monotonic()
        if self.t_tick is not None:
            self.periods.append(now - self.t_tick)
        self.t_tick = now
        cmd = self.latest_cmd
        if cmd is not None and cmd[0] == self.sim.step:
            self.u_hold = np.array(cmd[1])
        else:
            self.late += 1  # zero-order hold of the last applied command
        self._apply(self.u_hold)

    # --- publishing -----------------------------------------------------------------
    def _publish_state(self, terminal: bool) -> None:
        sec, nanosec = _stamp_parts(sim_time(self.sim.episode, self.sim.step, self.sim.horizon, self.scenario.dt))
        raw = cdr.encode_state(cdr.header(sec, nanosec, self.scenario.key), self.sim.episode, self.sim.step, terminal,
                               self.sim.state.tolist())
        self.t_sent = time.monotonic()
        self.pub_state.publish(raw)  # first: the state is on the lockstep's critical path, /clock is not
        if self.p["publish_clock"]:
            self.pub_clock.publish(cdr.encode_clock(sec, nanosec))

    def _publish_info(self, status: int, reason: str, seed: int | None = None, episode: int | None = None,
                      steps: int | None = None) -> None:
        seed = self.p["seed"] if seed is None else seed
        episode = self.sim.episode if episode is None else episode
        msg = EpisodeInfo()
        msg.header.stamp = _stamp(sim_time(episode, 0, self.p["horizon"], self.scenario.dt))
        msg.header.frame_id = self.scenario.key
        msg.scenario = self.scenario.key
        msg.seed = seed
        msg.episode = episode
        msg.n_episodes = sum(len(b) for b in self.batches) if self.fleet_size else self.p["n_episodes"]
        msg.horizon = self.p["horizon"]
        msg.dt = self.scenario.dt
        msg.noise_level = float(self.p["noise_level"])
        msg.noise_kind = self.p["noise_kind"]
        msg.beta = float(self.p["beta"])
        msg.condition = self.p["condition"]
        msg.suppressor_mode = self.p["suppressor_mode"]
        msg.timing_mode = self.p["timing_mode"]
        msg.status = status
        msg.steps_completed = self.sim.step if steps is None else steps
        msg.late_commands = self.late
        if not self.lockstep and status != EpisodeInfo.STATUS_STARTED and self.periods:
            nominal = self.scenario.dt / self.p["realtime_factor"]
            dev = np.abs(np.asarray(self.periods) - nominal)
            msg.period_jitter_p99 = float(np.quantile(dev, 0.99))
            msg.period_max = float(max(self.periods))
        msg.reason = reason
        msg.initial_state = self.scenario.initial_state(seed, episode)
        self.pub_info.publish(msg)

    # --- fleet mode -----------------------------------------------------------------
    def _start_next_batch(self) -> None:
        self.batch += 1
        if self.batch >= len(self.batches):
            self._finish()
            return
        self.fleet.reset(self.batches[self.batch])
        self.running = True
        for seed, episode in self.fleet.slots:
            self._publish_info(EpisodeInfo.STATUS_STARTED, "", seed, episode, 0)
        self._publish_fleet_state()

    def _end_slots(self, slots, reason_of) -> None:
        for i in slots:
            seed, episode = self.fleet.slots[i]
            reason = reason_of(i)
            status = EpisodeInfo.STATUS_ABORTED if reason else EpisodeInfo.STATUS_COMPLETED
            self._publish_info(status, reason, seed, episode, self.fleet.steps_completed(i))
            if reason:
                self.aborted.append((episode, reason))
                self.get_logger().warning(f"rollout (seed {seed}, episode {episode}) aborted: {reason}")
            else:
                self.completed += 1

    def _on_fleet_cmd(self, msg: FleetCommand) -> None:
        if msg.batch == FleetState.HANDSHAKE_BATCH:
            self._handshake_answered()
            return
        if not self.running or msg.batch != self.batch or msg.step != self.fleet.step:
            self.stale += 1
            return
        n = len(self.fleet.slots)
        if len(msg.u) != 2 * n:
            self.stale += 1
            self.get_logger().warning(f"fleet command for batch {msg.batch} step {msg.step} has {len(msg.u)} values, "
                                      f"expected {2 * n} (2 per slot); ignored")
            return
        was_active = self.fleet.active.copy()
        self.fleet.apply(np.asarray(msg.u, dtype=float).reshape(n, 2))
        ended = np.flatnonzero(was_active & ~self.fleet.active)
        self._end_slots(ended, lambda i: self.fleet.reasons[int(i)])
        if self.fleet.done:
            self.running = False
            self._publish_fleet_state(terminal=True)
            self._end_slots(np.flatnonzero(self.fleet.active), lambda i: "")
            self._start_next_batch()
        else:
            self._publish_fleet_state()

    def _fleet_watchdog(self) -> None:
        if self.running and time.monotonic() - self.t_sent > self.p["cmd_timeout"]:
            self.running = False
            reason = (f"no fleet command for batch {self.batch} step {self.fleet.step} within "
                      f"cmd_timeout={self.p['cmd_timeout']} s")
            active = np.flatnonzero(self.fleet.active)
            self.fleet.active[:] = False
            self.fleet.ended_at[active] = self.fleet.step
            self._end_slots(active, lambda i: reason)
            self._start_next_batch()

    def _publish_fleet_state(self, terminal: bool = False) -> None:
        f = self.fleet
        msg = FleetState()
        msg.header.stamp = _stamp(sim_time(self.batch, f.step, f.horizon, self.scenario.dt))
        msg.header.frame_id = self.scenario.key
        msg.batch = self.batch
        msg.step = f.step
        msg.terminal = terminal
        msg.seed = [s for s, _ in f.slots]
        msg.episode = [e for _, e in f.slots]
        msg.active = f.active.tolist()
        msg.state = f.states.ravel().tolist()
        self.t_sent = time.monotonic()
        self.pub_state.publish(msg)
        if self.p["publish_clock"]:
            self.pub_clock.publish(Clock(clock=msg.header.stamp))

    def _finish(self) -> None:
        self.deadline = None
        if self.watch_timer is not None:
            self.watch_timer.cancel()
        self.get_logger().info(
            f"run done: {self.completed} completed, {len(self.aborted)} aborted, {self.stale} stale commands ignored"
            + (f", {self.refused_messages} undecodable command messages refused" if self.refused_messages else "")
        )
        self.finished = True

    def on_stop(self, executor) -> None:
        # Let reliable subscribers (recorder) acknowledge the last messages before exit.
        for pub in (self.pub_state, self.pub_info):
            pub.wait_for_all_acked(Duration(seconds=10.0))  # returns at once when all is acknowledged


def main(args: list[str] | None = None) -> int:
    return run_node(SimNode, args, prog="quad_sim")


if __name__ == "__main__":
    raise SystemExit(main())
