"""The run loop every node of the graph shares: a stoppable node, the executor, clean exits.

Nodes stay thin: they subclass :class:`ManagedNode` and run through :func:`run_node`, which
turns a refused start-up parameter into a one-line error and exit code 2, and SIGINT/SIGTERM
into a clean stop.
"""

from __future__ import annotations

import gc
import os
import signal
import sys
import time
from collections.abc import Callable

import rclpy
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions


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

    def on_stop(self, executor: Executor) -> None:
        """Called once after the spin loop ends, before the node is destroyed."""


#: Executors a node can spin with (``PLANAR_QUAD_EXECUTOR``); see bench/graph_cycle_rate.py.
EXECUTORS = ("single", "events")
DEFAULT_EXECUTOR = "events"  # 1.5x the lockstep cycle rate of "single" (bench/graph_cycle_rate.py)


def make_executor(kind: str | None = None, context: Context | None = None) -> Executor:
    """``single``: rclpy's SingleThreadedExecutor; ``events``: rclpy.experimental.EventsExecutor
    (driven by ``spin_once`` loops: its ``spin()`` was seen to busy-loop). ``None`` reads
    ``PLANAR_QUAD_EXECUTOR`` (default :data:`DEFAULT_EXECUTOR`)."""
    kind = kind or os.environ.get("PLANAR_QUAD_EXECUTOR", DEFAULT_EXECUTOR)
    if kind == "single":
        return SingleThreadedExecutor(context=context)
    if kind == "events":
        from rclpy.experimental.events_executor import EventsExecutor

        return EventsExecutor(context=context)
    raise ValueError(
        f"executor {kind!r} unknown; expected one of {', '.join(EXECUTORS)} (PLANAR_QUAD_EXECUTOR)"
    )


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
            # rclpy wraps a refusal of ours as
            # "Invalid parameter value (...) for parameter. Reason: <ours>: <name>"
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
        if profiler is not None and profile_dir:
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
