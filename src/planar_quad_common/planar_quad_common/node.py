"""The run loop every node of the graph shares: a stoppable node, the executor, clean exits.

Nodes stay thin: they subclass :class:`ManagedNode` and run through :func:`run_node`, which
turns a refused start-up parameter into a one-line error and exit code 2, and SIGINT/SIGTERM
into a clean stop.
"""

from __future__ import annotations

import difflib
import faulthandler
import gc
import os
import re
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from planar_quad_common import worker
from planar_quad_common.dds_profile import use_graph_profile
from planar_quad_common.sched import set_process_fair_slice

RCLError = rclpy_implementation.RCLError
#: Wall seconds a chain node (policy, suppressor) waits on stop for its last commands to be
#: acknowledged (:meth:`ManagedNode.wait_for_acks`; a reader that died never acknowledges).
CHAIN_ACK_TIMEOUT = 2.0


class ManagedNode(Node):  # type: ignore[misc]  # rclpy is Any (pyproject: untyped on Jazzy)
    """A node that :func:`run_node` can stop: set ``finished`` to end the spin loop, and
    override ``on_stop`` for work that must happen before exit (drain, close files)."""

    def __init__(self, node_name: str, **kwargs: Any) -> None:
        if worker.NODE_ARGS is not None:  # a worker process builds this run's node
            kwargs.setdefault("cli_args", worker.NODE_ARGS)
            # Nobody sets a worker node's parameters at run time (each run brings its own) or
            # reads /rosout (its log is the run's file): without the 12 parameter service
            # endpoints and the rosout publisher, a run makes and discovers 13 endpoints fewer
            # per node (docs/workers.md).
            kwargs.setdefault("start_parameter_services", False)
            kwargs.setdefault("enable_rosout", False)
        super().__init__(node_name, **kwargs)

    finished: bool = False
    exit_code: int = 0
    #: Monotonic time at which :meth:`on_deadline` is due (None: none). The spin loop waits
    #: for it itself, so a periodic task keeps an absolute schedule with the loop's own wake-up
    #: precision instead of an rclpy timer's (bench/realtime_rate.py).
    deadline: float | None = None
    #: The longest active wait before each ``deadline`` (s): the loop sleeps to shortly before
    #: it and then reads the clock without sleeping, the margin following the wake-up latency it
    #: measures (:class:`DeadlineWait`); it costs the margin's share of the period of a core.
    #: 0: sleep up to the deadline.
    deadline_margin: float = 0.0

    #: The executor this node spins with unless ``PLANAR_QUAD_EXECUTOR`` says otherwise (None:
    #: :data:`DEFAULT_EXECUTOR`). A node taking input from foreign stacks at any rate wants
    #: ``single``: the EventsExecutor queues one event per arrived message, unbounded, when the
    #: callbacks fall behind (rclcpp #3213), the wait-set executor only what the QoS history keeps.
    executor_kind: str | None = None

    #: Messages refused as undecodable (see :meth:`refuse_message`).
    refused_messages: int = 0

    def refuse_message(self, what: str, exc: Exception) -> None:
        """Count a message that could not be decoded and log why: the first one, then every
        1000th, so a stream of bad bytes cannot flood the log."""
        self.refused_messages += 1
        if self.refused_messages == 1 or self.refused_messages % 1000 == 0:
            self.get_logger().error(f"refused {what} message ({self.refused_messages} so far): {exc}")

    #: Publishes the middleware refused (see :meth:`publish`).
    failed_publishes: int = 0

    def publish(self, pub: Any, msg: Any) -> bool:
        """``pub.publish(msg)``, surviving a publish the middleware refuses (a reliable reader that
        does not keep up fills the writer's history: "Failed to publish: cannot publish data"):
        counted and logged, the first then every 1000th, instead of ending the node. False then."""
        try:
            pub.publish(msg)
        except RCLError as exc:
            self.failed_publishes += 1
            if self.failed_publishes == 1 or self.failed_publishes % 1000 == 0:
                reason = _without_c_locations(str(exc))
                self.get_logger().error(
                    f"{pub.topic_name}: publish failed ({self.failed_publishes} so far): {reason}"
                )
            return False
        return True

    def set_parameters_atomically(self, parameter_list: list[Parameter[Any]]) -> SetParametersResult:
        """rclpy's, refusing a parameter the node does not declare by name and the nearest one it
        does (the parameter service calls this for every set; rclpy's own refusal reads
        "Invalid access to undeclared parameter(s): []")."""
        unknown = [p.name for p in parameter_list if not self.has_parameter(p.name)]
        if unknown:
            return SetParametersResult(successful=False, reason=unknown_parameters(self, unknown))
        return super().set_parameters_atomically(parameter_list)

    def wait_for_acks(self, pubs: list[Any], timeout: float, what: str = "") -> bool:
        """Wait, ``timeout`` seconds in all, until every reliable subscriber acknowledged what
        ``pubs`` published (at once when it has); False after a warning otherwise. A reader
        SIGKILLed mid-run stays matched until its lease expires and never acknowledges."""
        from rclpy.duration import Duration

        deadline = time.monotonic() + timeout
        for pub in pubs:
            left = max(0.0, deadline - time.monotonic())
            if not pub.wait_for_all_acked(Duration(seconds=left)):
                self.get_logger().warning(
                    f"{pub.topic_name}: not every subscriber acknowledged the last messages within "
                    f"{what or f'{timeout} s'} (a reader that died?); exiting"
                )
                return False
        return True

    def on_deadline(self) -> None:
        """Called by the spin loop once ``deadline`` has passed; set the next one here."""

    def on_stop(self, executor: Executor) -> None:
        """Called once after the spin loop ends, before the node is destroyed."""


#: Executors a node can spin with (``PLANAR_QUAD_EXECUTOR``); see bench/graph_cycle_rate.py.
EXECUTORS = ("single", "events")
DEFAULT_EXECUTOR = "events"  # 1.5x the lockstep cycle rate of "single" (bench/graph_cycle_rate.py)


def make_executor(
    kind: str | None = None, context: Context | None = None, fallback: str | None = None
) -> Executor:
    """``single``: rclpy's SingleThreadedExecutor; ``events``: rclpy.experimental.EventsExecutor
    (driven by ``spin_once`` loops: its ``spin()`` was seen to busy-loop). ``None`` reads
    ``PLANAR_QUAD_EXECUTOR``, then ``fallback``, then :data:`DEFAULT_EXECUTOR`."""
    kind = kind or os.environ.get("PLANAR_QUAD_EXECUTOR") or fallback or DEFAULT_EXECUTOR
    if kind == "single":
        return SingleThreadedExecutor(context=context)
    if kind == "events":
        from rclpy.experimental.events_executor import EventsExecutor

        return EventsExecutor(context=context)
    raise ValueError(
        f"executor {kind!r} unknown; expected one of {', '.join(EXECUTORS)} (PLANAR_QUAD_EXECUTOR)"
    )


def _without_c_locations(text: str) -> str:
    """An rcl/rmw error message without the C source locations it appends (", at /x.c:12")."""
    return re.sub(r"(, at /\S+:\d+)+", "", text)


def _rcl_error_text(exc: Exception) -> str:
    """rcl's argument error without its C source locations, and what is wrong with a params file."""
    text = _without_c_locations(str(exc)).replace("failed to initialize rcl: ", "").strip()
    text = text.replace(". Error: error not set", "")
    m = re.search(r"params file: '--params-file (.+?)'", text)
    if m:
        path = Path(m.group(1))
        if not path.exists():
            text += f" ({path} does not exist)"
        elif path.is_dir():
            text += f" ({path} is a directory, not a YAML file)"
    return f"invalid ROS arguments: {text}"


def undeclared_overrides(node: Node) -> str:
    """Why start-up values for parameters the node does not declare are refused (a typo such as
    ``betta`` would otherwise be ignored without a word), or "" when there are none."""
    # rclpy keeps the overrides given for this node (command line, params files) here; it has
    # no public accessor for them.
    given = set(getattr(node, "_parameter_overrides", {}))
    unknown = sorted(given - set(node._parameters) - {"use_sim_time"})  # (no public accessor either)
    return unknown_parameters(node, unknown) if unknown else ""


def unknown_parameters(node: Node, unknown: list[str]) -> str:
    """ "unknown parameter(s) betta (did you mean beta?); <node> has: ..." for names it lacks."""
    declared = sorted(node._parameters)  # (no public accessor)
    hints = [
        f"{u} (did you mean {m[0]}?)" if (m := difflib.get_close_matches(u, declared, 1)) else u
        for u in unknown
    ]
    return f"unknown parameter(s) {', '.join(hints)}; {node.get_name()} has: {', '.join(declared)}"


def _startup_refusal(exc: Exception) -> str:
    """The reason of a refused start-up value, without rclpy's wrapping."""
    text = str(exc)
    # rclpy wraps a refusal of ours as
    # "Invalid parameter value (...) for parameter. Reason: <ours>: <name>"
    if "Reason: parameter " in text:
        text = text.split("Reason: ", 1)[1].rsplit(": ", 1)[0]
    return text


class DeadlineWait:
    """How the spin loop waits for a deadline: it sleeps (in the executor, handling what arrives)
    to ``margin`` before it, then waits actively, reading the clock, so the deadline's task runs
    on time however late a sleep wakes up. The margin follows the wake-ups it measures: the
    latest of the last :attr:`WINDOW` sleeps that ran to their end, plus :attr:`SAFETY`, at most
    the node's ``deadline_margin``. On a quiet machine a sleep can wake up to a millisecond late
    (a virtual CPU leaving its idle state), so the margin grows to cover it; on a busy one
    wake-ups are prompt and the active wait stays short, where a long one would be preempted by
    the load (bench/realtime_rate.py, docs/operations.md)."""

    WINDOW = 32
    SAFETY = 1e-4

    def __init__(self, cap: float) -> None:
        self.cap = cap
        self.late: list[float] = []
        self.margin = cap  # until measured

    def observe(self, lateness: float) -> None:
        """A sleep that ran to its end woke ``lateness`` seconds after it was due."""
        self.late.append(lateness)
        if len(self.late) > self.WINDOW:
            del self.late[0]
        self.margin = min(self.cap, max(self.late) + self.SAFETY)


def _spin(node: ManagedNode, executor: Executor, stop: dict[str, bool], prog: str) -> None:
    """Spin until the node finishes or a stop is requested; deadlines are kept by the loop
    (:class:`DeadlineWait`)."""
    profile_dir = os.environ.get("PLANAR_QUAD_PROFILE")  # bench/: cProfile of the spin loop
    profiler = None
    if profile_dir:
        import cProfile

        profiler = cProfile.Profile()
        profiler.enable()
    waiting = DeadlineWait(node.deadline_margin)
    try:
        while rclpy.ok() and not node.finished and not stop["requested"]:
            if node.deadline is None:
                executor.spin_once(timeout_sec=0.05)
                continue
            if waiting.cap != node.deadline_margin:  # the node set another margin
                waiting = DeadlineWait(node.deadline_margin)
            now = time.monotonic()
            wait = node.deadline - now
            if wait > waiting.margin:
                sleep = min(wait - waiting.margin, 0.05)
                executor.spin_once(timeout_sec=sleep)
                if waiting.cap > 0 and (late := time.monotonic() - now - sleep) >= 0:
                    waiting.observe(late)  # (< 0: an event ended the sleep early)
            elif wait > 0:  # inside the margin: an active wait
                while time.monotonic() < node.deadline:
                    pass
            else:
                node.on_deadline()
    except ExternalShutdownException:
        pass
    if profiler is not None and profile_dir:
        profiler.disable()
        profiler.dump_stats(os.path.join(profile_dir, f"{prog}-{os.getpid()}.prof"))


def build_node(factory: Callable[[], ManagedNode], prog: str) -> tuple[ManagedNode, Executor] | None:
    """The node and its executor, or None after printing why a start-up value was refused."""
    node: ManagedNode | None = None
    try:
        node = factory()
        executor = make_executor(fallback=node.executor_kind)
        refused = undeclared_overrides(node)
    except (ParameterException, ValueError) as exc:
        refused = _startup_refusal(exc)
    except RCLError as exc:  # node-local arguments rcl cannot parse (a worker's params file)
        refused = _rcl_error_text(exc)
    if refused:
        print(f"{prog}: error: {refused}", file=sys.stderr, flush=True)
        if node is not None:
            node.destroy_node()
        return None
    assert node is not None
    apply_sched_slice(node)
    return node, executor


#: The slice this process last set on its threads (0: the kernel's default): a worker's next run
#: asks again only when its value differs.
_SLICE_SET = {"seconds": 0.0}


def apply_sched_slice(node: Node) -> None:
    """Give every thread of the process the node's ``sched_slice`` (a node that declares it);
    a kernel that cannot is warned about, and the node runs with the default slice."""
    if not node.has_parameter("sched_slice"):
        return
    want = float(node.get_parameter("sched_slice").value)
    if want == _SLICE_SET["seconds"]:
        return
    try:
        threads = set_process_fair_slice(want)
    except OSError as exc:
        node.get_logger().warning(f"sched_slice={want} not applied ({exc}); the kernel's default slice")
        return
    _SLICE_SET["seconds"] = want
    if want:
        node.get_logger().info(f"fair-scheduler slice {want * 1e3:g} ms on the process's {threads} threads")


def spin_node(
    node: ManagedNode, executor: Executor, stop: dict[str, bool], prog: str, freeze: bool = True
) -> int:
    """Spin a built node until it finishes or ``stop`` is requested, then let it stop."""
    executor.add_node(node)
    # Everything allocated during start-up (modules, type support, the node) is long-lived:
    # freezing it keeps the collector's full passes, a pause of several ms otherwise, off
    # the control loop (bench/realtime_rate.py). A worker freezes once, at its first run
    # (what is left to collect later is one run's node, a few thousand objects).
    gc.collect()
    if freeze:
        gc.freeze()
    _spin(node, executor, stop, prog)
    node.on_stop(executor)
    return node.exit_code


def run_node(factory: Callable[[], ManagedNode], args: list[str] | None = None, prog: str = "node") -> int:
    """Create the node, spin until it finishes or SIGINT/SIGTERM, then stop it cleanly.

    A start-up parameter refused by validation (or a ValueError from the node's set-up), ROS
    arguments rcl cannot parse, and a parameter the node does not declare print
    ``prog: error: ...`` and return 2 instead of a traceback. With ``PLANAR_QUAD_WORKER=1`` the
    process is a graph worker instead, handed run after run (:mod:`planar_quad_common.worker`).
    """
    use_graph_profile()  # heartbeats every 50 ms, unless the user names a profile
    # SIGUSR1 writes every thread's stack to stderr: how a node that will not stop is read
    # (the launcher sends it before a SIGKILL)
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:
        print(f"{prog}: error: {_rcl_error_text(exc)}", file=sys.stderr, flush=True)
        return 2
    stop = {"requested": False, "exit": False}

    def request_stop(signum: int, _frame: object) -> None:
        stop["requested"] = stop["exit"] = True

    previous = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    node: ManagedNode | None = None
    try:
        if os.environ.get("PLANAR_QUAD_WORKER") == "1":
            return worker.serve(factory, stop, prog, build_node, spin_node)
        built = build_node(factory, prog)
        if built is None:
            return 2
        node, executor = built
        return spin_node(node, executor, stop, prog)
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)
