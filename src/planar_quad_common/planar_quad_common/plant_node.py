"""What every plant node of the graph shares, no simulator in it: the run's parameters, the
start-up (peers, the handshake through the whole command chain, ready flags), the episode
records and the run's end. A plant (``quad_sim``, ``gym_sim``) adds its own parameters and its
:class:`planar_quad_common.plant_drivers.Plant`; what happens per step is the timing mode's driver.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool

from planar_quad_common import cdr, protocol
from planar_quad_common.node import ManagedNode
from planar_quad_common.param_rules import (
    SCHED_SLICE,
    ParamSpec,
    int_in,
    number_in,
    one_of,
    parse_topic_counts,
    string_list_check,
    topic_counts_check,
)
from planar_quad_common.protocol import U32_MAX
from planar_quad_common.qos import CLOCK_QOS, LATCHED_QOS
from planar_quad_common.rollouts import sim_time, stamp_parts

#: The parameters of every plant node (its own come first: scenario or env, horizon, limits).
PLANT_PARAMS = [
    ParamSpec(
        "seed",
        0,
        "Run seed (uint32); initial states (and noise) derive from (seed, episode).",
        int_in(0, U32_MAX),
        True,
    ),
    ParamSpec("n_episodes", 48, "Episodes (rollouts) in the run (uint32).", int_in(1, U32_MAX), True),
    ParamSpec(
        "fleet_size",
        0,
        "0: one rollout per message (the state and command topics). N in [1, 100000]: fleet mode, N "
        "rollouts per message (the fleet topics); lockstep only.",
        int_in(0, 100_000),
        True,
    ),
    ParamSpec(
        "seeds",
        Parameter.Type.INTEGER_ARRAY,
        "Fleet mode: run seeds; the rollouts are every (seed, episode), "
        "seed-major, in batches of fleet_size (unset = [seed]).",
        lambda v: (
            None
            if all(isinstance(x, int) and 0 <= x <= U32_MAX for x in v)
            else f"expected a list of integers in [0, {U32_MAX}]"
        ),
        True,
    ),
    ParamSpec(
        "first_episode",
        0,
        "Index of the first episode (to resume or split a run); episodes are uint32 below the handshake's.",
        int_in(0, U32_MAX - 1),
        True,
    ),
    ParamSpec(
        "timing_mode",
        "lockstep",
        "lockstep (wait for each command) or realtime (timer, zero-order hold).",
        one_of("lockstep", "realtime"),
        True,
    ),
    ParamSpec(
        "cmd_timeout",
        1.0,
        "Wall seconds without the expected command before the episode is aborted, in (0, 3600].",
        number_in(0.0, 3600.0, lo_open=True),
    ),
    ParamSpec(
        "startup_timeout",
        30.0,
        "Wall seconds to wait for peers before giving up (exit code 1), in (0, 3600].",
        number_in(0.0, 3600.0, lo_open=True),
    ),
    ParamSpec(
        "startup_settle",
        0.2,
        "Wall seconds to wait after the handshake before the first episode, in [0, 60].",
        number_in(0.0, 60.0),
    ),
    ParamSpec(
        "handshake",
        True,
        "Before the first episode, repeat a HANDSHAKE_EPISODE state until a command "
        "answering it returns through the whole chain (policy, suppressor, ...) and every "
        "wait_for_ready flag reads true (a recorder may wait for the probes).",
    ),
    ParamSpec(
        "handshake_period",
        0.1,
        "Wall seconds between two handshake probes while no answer has come back, in [0.001, 60].",
        number_in(0.001, 60.0),
    ),
    ParamSpec(
        "wait_for_topics",
        Parameter.Type.STRING_ARRAY,
        "Also wait until each 'topic=N' has at least N "
        "subscriptions in the graph (e.g. 'quad/cmd=2' for the simulator and a recorder).",
        topic_counts_check,
    ),
    ParamSpec(
        "wait_for_ready",
        Parameter.Type.STRING_ARRAY,
        "Latched std_msgs/Bool topics (e.g. a recorder's "
        "'recorder/ready') that must read true before the first episode; the handshake's probes "
        "go on until they do.",
        string_list_check,
    ),
    ParamSpec(
        "wait_for_subscribers",
        1,
        "State subscribers (policy, recorder, ...) required before the run starts, in [0, 1000].",
        int_in(0, 1000),
    ),
    ParamSpec(
        "wait_for_command_publishers",
        1,
        "Command publishers required before the run starts, in [0, 1000].",
        int_in(0, 1000),
    ),
    ParamSpec(
        "realtime_factor",
        1.0,
        "Realtime mode: wall-clock speed-up of the control timer, in (0, 1000] (1 = real time).",
        number_in(0.0, 1000.0, lo_open=True),
        True,
    ),
    ParamSpec("publish_clock", True, "Publish /clock with the simulation time."),
    ParamSpec(
        "ack_timeout",
        3.0,
        "At the end, wall seconds to wait in all for reliable subscribers (a recorder) to acknowledge "
        "the last messages; a reader that died without leaving the graph never does.",
        number_in(0.0, 60.0),
    ),
    ParamSpec(
        "deadline_margin",
        0.0,
        "Realtime mode: the longest active wait before each tick (s, in [0, 0.05]; at most a quarter "
        "of the period): the simulator sleeps to shortly before the tick and reads the clock for the "
        "rest, the margin following the wake-up latency it measures, so a sleep that wakes up late "
        "does not delay the tick; it costs the margin's share of a core (0, the default: sleep to the "
        "tick). bench/realtime_rate.py --margins compares them.",
        number_in(0.0, 0.05),
        True,
    ),
    ParamSpec(
        "sched_priority",
        0,
        "Realtime mode: run the simulator under SCHED_FIFO with this priority (1-99; "
        "needs CAP_SYS_NICE, else a warning and normal scheduling). 0 = normal scheduling.",
        int_in(0, 99),
        True,
    ),
    # Labels copied into EpisodeInfo so that a recorded bag describes its own run.
    ParamSpec("condition", "", "Run condition label recorded in EpisodeInfo (e.g. white, filtered)."),
    ParamSpec(
        "noise_level", 0.0, "Label: source-noise std in normalised units, in [0, 1e6].", number_in(0.0, 1e6)
    ),
    ParamSpec("noise_kind", "none", "Label: source-noise kind.", one_of("none", "white", "ou")),
    ParamSpec(
        "beta", 1.0, "Label: suppressor smoothing factor in (0, 1].", number_in(0.0, 1.0, lo_open=True)
    ),
    ParamSpec(
        "suppressor_mode",
        "",
        "Label: suppressor mode (command, injection, or empty).",
        one_of("", "command", "injection"),
    ),
    SCHED_SLICE,
]


def check_counters(p: dict[str, Any], dt: float) -> None:
    """ValueError naming the values when the run's counters or stamps do not fit the messages:
    episode numbers are uint32 below the handshake's, stamps' seconds int32."""
    last = p["first_episode"] + p["n_episodes"] - 1
    if last >= U32_MAX:
        raise ValueError(
            f"parameters first_episode={p['first_episode']} and n_episodes={p['n_episodes']} refused: the "
            f"last episode {last} must be below {U32_MAX} (uint32, the handshake's episode)"
        )
    t_last = sim_time(last, p["horizon"], p["horizon"], dt)
    if t_last >= 2**31:
        raise ValueError(
            f"parameters first_episode={p['first_episode']}, n_episodes={p['n_episodes']} and horizon="
            f"{p['horizon']} refused: the last state's simulation time {t_last:.6g} s does not fit a "
            "builtin_interfaces/Time (int32 seconds)"
        )


class PlantNode(ManagedNode):
    """A plant node: its parameters ``p``, its plant and driver (set by the subclass before
    :meth:`start_plant`), the episode records, the start-up and the run's end."""

    p: dict[str, Any]
    plant: Any  # planar_quad_common.plant_drivers.Plant
    driver: Any  # planar_quad_common.plant_drivers.Driver

    def start_plant(self) -> None:
        """Publishers of the episode records and /clock, and the start-up timer."""
        #: x_0 of each rollout between its STARTED record and its last (see :meth:`publish_info`).
        self._x0: dict[tuple[int, int], np.ndarray] = {}
        self.pub_info = self.create_publisher(
            self.plant.episode_info_type, self.plant.topics["episode"], self.driver.info_qos
        )
        self.pub_clock = self.create_publisher(Clock, protocol.CLOCK, CLOCK_QOS)
        self.t_start = time.monotonic()
        self.t_matched: float | None = None
        self.topic_counts = parse_topic_counts(self.p["wait_for_topics"] or [])
        self.ready_topics = list(self.p["wait_for_ready"] or [])
        self.ready_flags: dict[str, bool] = {}
        for topic in self.ready_topics:
            self.create_subscription(Bool, topic, lambda m, t=topic: self._on_ready(t, m.data), LATCHED_QOS)
        self.handshake_done = False
        self.t_handshake = 0.0
        self.startup_timer = self.create_timer(0.02, self._startup)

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
        plant = self.plant
        r = cdr.EpisodeInfoRecord()
        r.frame_id = r.scenario = plant.key
        r.seed, r.episode, r.n_episodes, r.horizon = seed, episode, self.driver.n_rollouts, self.p["horizon"]
        r.dt, r.noise_level, r.noise_kind = (plant.dt, float(self.p["noise_level"]), self.p["noise_kind"])
        r.beta, r.condition = float(self.p["beta"]), self.p["condition"]
        r.suppressor_mode, r.timing_mode = self.p["suppressor_mode"], self.p["timing_mode"]
        r.status, r.steps_completed, r.late_commands, r.reason = status, steps, late, reason
        r.period_jitter_p99, r.period_max = (
            (float(jitter[0]), float(jitter[1])) if jitter is not None else (0.0, 0.0)
        )
        # the rollout's x_0, drawn once for its two records (its seeded draw costs 0.1 ms)
        key = (seed, episode)
        if status == protocol.STATUS_STARTED:
            x0 = self._x0[key] = plant.initial_state(seed, episode) if x0 is None else x0
        else:
            kept = self._x0.pop(key, None)
            x0 = x0 if x0 is not None else kept if kept is not None else plant.initial_state(seed, episode)
        r.initial_state = tuple(float(v) for v in x0)
        sec, nanosec = stamp_parts(sim_time(episode, 0, self.p["horizon"], plant.dt))
        self.pub_info.publish(cdr.encode_episode_info(r, sec, nanosec))

    # --- start-up -------------------------------------------------------------------
    def _missing_peers(self) -> tuple[list[str], list[str]]:
        """What the graph still lacks before the run can start: peers (the handshake probes only
        once they are there) and ready flags not yet true (the probes go on meanwhile: a
        recorder waits for a probe on each chain topic before it reads true)."""
        missing = []
        n_sub = self.driver.pub_state.get_subscription_count()
        if n_sub < self.p["wait_for_subscribers"]:
            missing.append(f"{n_sub} state subscribers (need {self.p['wait_for_subscribers']})")
        n_pub = self.driver.sub_cmd.get_publisher_count()
        if n_pub < self.p["wait_for_command_publishers"]:
            missing.append(f"{n_pub} command publishers (need {self.p['wait_for_command_publishers']})")
        for topic, need in self.topic_counts.items():
            have = self.count_subscribers(topic)
            if have < need:
                missing.append(f"{have} subscriptions on {topic} (need {need})")
        flags = [f"{t} not yet true" for t in self.ready_topics if not self.ready_flags.get(t, False)]
        return missing, flags

    def _startup(self) -> None:
        now = time.monotonic()
        peers, flags = self._missing_peers()
        missing = peers + flags
        probes = self.p["handshake"] and self.p["wait_for_command_publishers"] > 0
        awaiting_handshake = probes and not self.handshake_done
        if (
            probes
            and not peers
            and (awaiting_handshake or flags)
            and now - self.t_handshake >= self.p["handshake_period"]
        ):
            self.t_handshake = now
            self.driver.publish_handshake()  # peers are there: probe the whole chain, every handshake_period
        if missing or awaiting_handshake:
            self.t_matched = None
            if now - self.t_start > self.p["startup_timeout"]:
                if awaiting_handshake:
                    missing.append("no answer to the handshake state through the command chain")
                self.get_logger().error(
                    f"peers not found within startup_timeout={self.p['startup_timeout']} s: "
                    + "; ".join(missing)
                )
                self.exit_code = 1
                self.finished = True
            return
        if self.t_matched is None:
            self.t_matched = now
        if now - self.t_matched < self.p["startup_settle"]:
            return
        self.startup_timer.cancel()
        self.driver.start()

    def handshake_answered(self) -> None:
        """A command answering the start-up probe came back through the whole chain."""
        if not self.handshake_done:
            self.handshake_done = True
            self.get_logger().info("handshake answered: the command chain is connected")
            self._startup_now()

    def _on_ready(self, topic: str, value: bool) -> None:
        self.ready_flags[topic] = value
        if value:
            self._startup_now()

    def _startup_now(self) -> None:
        """What the start-up timer checks, at once (the answer or the flag that was missing came
        in), rather than at its next tick: up to 20 ms less per run."""
        if not self.startup_timer.is_canceled():
            self._startup()

    # --- the run's end ------------------------------------------------------------
    def on_deadline(self) -> None:
        self.driver.on_deadline()

    def finish(self) -> None:
        """The last episode ended: log the run's tally and stop."""
        self.deadline = None
        self.driver.stop()
        d = self.driver
        self.get_logger().info(
            f"run done: {d.completed} completed, {len(d.aborted)} aborted, {d.stale} stale commands ignored"
            + (
                f", {self.refused_messages} undecodable command messages refused"
                if self.refused_messages
                else ""
            )
        )
        self.finished = True

    def on_stop(self, executor: Any) -> None:
        """Let reliable subscribers (a recorder) acknowledge the last messages before exit, for at
        most ``ack_timeout`` in all: a reader SIGKILLed mid-run stays matched until its lease
        expires and would hold every publisher's wait for seconds."""
        timeout = self.p["ack_timeout"]
        self.wait_for_acks([self.driver.pub_state, self.pub_info], timeout, f"ack_timeout={timeout} s")
