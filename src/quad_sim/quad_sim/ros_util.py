"""ROS glue shared by the project's nodes: QoS profiles, validated parameters, the spin loop.

Nodes stay thin: they declare :class:`ParamSpec` lists, create topics with the profiles
below, and run through :func:`run_node`, which turns a refused start-up parameter into a
one-line error and exit code 2, and SIGINT/SIGTERM into a clean stop.
"""

from __future__ import annotations

import gc
import os
import signal
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterException, ParameterUninitializedException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

#: State and command topics: every step matters (lockstep waits on it), so reliable;
#: volatile, since a late joiner has no use for old steps. Depth 100: the writer keeps the
#: last 100 samples for repair, so a reader starved of CPU for a moment (a recorder on a busy
#: machine) gets what it missed re-sent instead of losing it.
STREAM_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
#: Episode info: latched (transient local), so a recorder or late node learns the episode.
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: /clock: reliable publisher, which best-effort ``use_sim_time`` subscribers also accept.
CLOCK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

Check = Callable[[Any], "str | None"]


@dataclass(frozen=True)
class ParamSpec:
    """A node parameter: default (which fixes its type), description, and a validity check.

    ``check(value)`` returns the reason a value is refused, or None. ``read_only`` parameters
    can be set at start-up (command line, YAML) but not changed at runtime.
    """

    name: str
    default: Any
    description: str
    check: Check | None = None
    read_only: bool = False
    constraints: str = ""


def one_of(*choices: str) -> Check:
    """Refuse anything but the listed strings."""
    return lambda v: None if v in choices else f"expected one of {', '.join(map(repr, choices))}"


def int_at_least(lo: int) -> Check:
    """Refuse anything but integers >= lo (bool is not an integer here)."""
    return lambda v: None if isinstance(v, int) and not isinstance(v, bool) and v >= lo else f"expected an integer >= {lo}"


def scenario_name(v: Any) -> str | None:
    """Refuse names that are not in the scenario table."""
    from quad_sim.scenarios import SCENARIO_KEYS, get_scenario

    try:
        get_scenario(str(v))
    except ValueError:
        return f"expected one of {', '.join(SCENARIO_KEYS)}"
    return None


def number_in(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False, hi_open: bool = False) -> Check:
    """Refuse non-finite numbers and numbers outside the interval given."""

    def check(v: Any) -> str | None:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or v != v or v in (float("inf"), float("-inf")):
            return "expected a finite number"
        left = "(" if lo_open else "["
        right = ")" if hi_open else "]"
        span = f"{left}{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}{right}"
        if lo is not None and (v < lo or (lo_open and v == lo)):
            return f"expected a value in {span}"
        if hi is not None and (v > hi or (hi_open and v == hi)):
            return f"expected a value in {span}"
        return None

    return check


def parse_topic_counts(entries: list[str]) -> dict[str, int]:
    """``['quad/cmd=2', ...]`` to ``{'quad/cmd': 2}``; empty entries are ignored."""
    out = {}
    for e in entries:
        if not str(e).strip():
            continue
        name, sep, count = str(e).partition("=")
        if not sep or not name.strip() or not count.strip().isdigit():
            raise ValueError(f"entry {e!r}: expected 'topic=N' with N a non-negative integer")
        out[name.strip()] = int(count)
    return out


def topic_counts_check(v: object) -> str | None:
    """ParamSpec check for a 'topic=N' list."""
    try:
        parse_topic_counts(list(v))  # type: ignore[call-overload]
    except ValueError as exc:
        return str(exc)
    return None


def string_list_check(v: object) -> str | None:
    """ParamSpec check for a list of non-empty strings."""
    ok = not isinstance(v, str) and all(isinstance(x, str) and x.strip() for x in v)  # type: ignore[attr-defined]
    return None if ok else "expected a list of non-empty strings"


def declare_params(
    node: Node,
    specs: Sequence[ParamSpec],
    on_change: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Declare ``specs`` with descriptors, validate every set (start-up and runtime) in a
    set-parameters callback, and call ``on_change`` with the accepted new values."""
    table = {s.name: s for s in specs}

    def validate(params: list[Parameter]) -> SetParametersResult:
        for p in params:
            spec = table.get(p.name)
            if spec is None or p.value is None:
                continue  # None: a typed parameter left unset (its default is derived by the node)
            want = _param_type(spec.default)
            if p.type_ != want:
                return SetParametersResult(successful=False, reason=(
                    f"parameter {p.name}={p.value!r} refused: expected {_TYPE_WORDS.get(want, want.name)}, "
                    f"got {_TYPE_WORDS.get(p.type_, p.type_.name)}"))
            if spec.check is None:
                continue
            reason = spec.check(p.value)
            if reason is not None:
                return SetParametersResult(successful=False, reason=f"parameter {p.name}={p.value!r} refused: {reason}")
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(validate)
    for s in specs:
        # Types are checked in ``validate`` (dynamic typing on), so a value of the wrong type is
        # refused naming the parameter, the value and the type expected, like any bad value.
        typed_unset = isinstance(s.default, Parameter.Type)
        node.declare_parameter(
            s.name,
            s.default,
            ParameterDescriptor(description=s.description, read_only=s.read_only, additional_constraints=s.constraints,
                                dynamic_typing=not typed_unset),
        )
    if on_change is not None:
        node.add_post_set_parameters_callback(
            lambda params: on_change({p.name: p.value for p in params if p.name in table})
        )
    return {s.name: _value_or_none(node, s.name) for s in specs}


_TYPE_WORDS = {
    Parameter.Type.BOOL: "a boolean (true/false)", Parameter.Type.INTEGER: "an integer",
    Parameter.Type.DOUBLE: "a floating-point number (write 1.0, not 1)", Parameter.Type.STRING: "a string",
    Parameter.Type.INTEGER_ARRAY: "a list of integers", Parameter.Type.DOUBLE_ARRAY: "a list of floating-point numbers",
    Parameter.Type.STRING_ARRAY: "a list of strings", Parameter.Type.BOOL_ARRAY: "a list of booleans",
}


def _param_type(default: Any) -> Parameter.Type:
    """The parameter type a spec's default fixes (a Type for parameters without a default)."""
    return default if isinstance(default, Parameter.Type) else Parameter.Type.from_parameter_value(default)


def _value_or_none(node: Node, name: str) -> Any:
    try:
        return node.get_parameter(name).value
    except ParameterUninitializedException:
        return None


class ManagedNode(Node):
    """A node that :func:`run_node` can stop: set ``finished`` to end the spin loop, and
    override ``on_stop`` for work that must happen before exit (drain, close files)."""

    finished: bool = False
    exit_code: int = 0
    #: Monotonic time at which :meth:`on_deadline` is due (None: none). The spin loop waits
    #: for it itself, so a periodic task keeps an absolute schedule with the loop's own wake-up
    #: precision instead of an rclpy timer's (bench/realtime_rate.py).
    deadline: float | None = None

    #: Messages refused as undecodable (see :meth:`refuse_message`).
    refused_messages: int = 0

    def refuse_message(self, what: str, exc: Exception) -> None:
        """Count a message that could not be decoded and log why: the first one, then every
        1000th, so a stream of bad bytes cannot flood the log."""
        self.refused_messages += 1
        if self.refused_messages == 1 or self.refused_messages % 1000 == 0:
            self.get_logger().error(f"refused {what} message ({self.refused_messages} so far): {exc}")

    def on_deadline(self) -> None:
        """Called by the spin loop once ``deadline`` has passed; set the next one here."""

    def on_stop(self, executor: SingleThreadedExecutor) -> None:
        """Called once after the spin loop ends, before the node is destroyed."""


#: Executors a node can spin with (``PLANAR_QUAD_EXECUTOR``); see bench/graph_cycle_rate.py.
EXECUTORS = ("single", "events")
DEFAULT_EXECUTOR = "events"  # 1.5x the lockstep cycle rate of "single" (bench/graph_cycle_rate.py)


def make_executor(kind: str | None = None, context=None):
    """``single``: rclpy's SingleThreadedExecutor; ``events``: rclpy.experimental.EventsExecutor
    (driven by ``spin_once`` loops: its ``spin()`` was seen to busy-loop). ``None`` reads
    ``PLANAR_QUAD_EXECUTOR`` (default :data:`DEFAULT_EXECUTOR`)."""
    import os

    kind = kind or os.environ.get("PLANAR_QUAD_EXECUTOR", DEFAULT_EXECUTOR)
    if kind == "single":
        return SingleThreadedExecutor(context=context)
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    raise ValueError(f"executor {kind!r} unknown; expected one of {', '.join(EXECUTORS)} (PLANAR_QUAD_EXECUTOR)")


def run_node(factory: Callable[[], ManagedNode], args: list[str] | None = None, prog: str = "node") -> int:
    """Create the node, spin until it finishes or SIGINT/SIGTERM, then stop it cleanly.

    A start-up parameter refused by validation (or a ValueError from the node's set-up)
    prints ``prog: error: ...`` and returns 2 instead of a traceback.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = {"requested": False}

    def request_stop(signum: int, _frame: object) -> None:
        stop["requested"] = True

    previous = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    node: ManagedNode | None = None
    try:
        try:
            executor = make_executor()
            node = factory()
        except (ParameterException, ValueError) as exc:
            text = str(exc)
            # rclpy wraps a refusal of ours as "Invalid parameter value (...) for parameter. Reason: <ours>: <name>"
            if "Reason: parameter " in text:
                text = text.split("Reason: ", 1)[1].rsplit(": ", 1)[0]
            print(f"{prog}: error: {text}", file=sys.stderr, flush=True)
            return 2
        executor.add_node(node)
        # Everything allocated during start-up (modules, type support, the node) is long-lived:
        # freezing it keeps the collector's full passes, a pause of several ms otherwise, off
        # the control loop (bench/realtime_rate.py).
        gc.collect()
        gc.freeze()
        profile_dir = os.environ.get("PLANAR_QUAD_PROFILE")  # bench/: cProfile of the spin loop
        profiler = None
        if profile_dir:
            import cProfile

            profiler = cProfile.Profile()
            profiler.enable()
        try:
            while rclpy.ok() and not node.finished and not stop["requested"]:
                if node.deadline is None:
                    executor.spin_once(timeout_sec=0.05)
                    continue
                wait = node.deadline - time.monotonic()
                if wait > 0:
                    executor.spin_once(timeout_sec=min(wait, 0.05))
                else:
                    node.on_deadline()
        except ExternalShutdownException:
            pass
        if profiler is not None:
            profiler.disable()
            profiler.dump_stats(os.path.join(profile_dir, f"{prog}-{os.getpid()}.prof"))
        node.on_stop(executor)
        return node.exit_code
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)
