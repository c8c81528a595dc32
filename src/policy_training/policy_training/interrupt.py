"""Ctrl-C and SIGTERM for the training command lines, no rclpy: both end the work by an exception
that ``except Exception`` in a library cannot swallow, so staging folders are removed and child
processes stopped on the way out, and the command says so in one line (exit 130 / 143)."""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any


class Terminated(BaseException):
    """SIGTERM, raised in the main thread like KeyboardInterrupt is for SIGINT."""


@dataclass
class Stopped:
    """Which signal ended the block (None: none), and the exit code it means."""

    signal: str | None = None
    exit_code: int = 0


@contextlib.contextmanager
def interruptible(prog: str) -> Iterator[Stopped]:
    """Run the block with SIGTERM raising :class:`Terminated`; a SIGINT or SIGTERM that ends it is
    recorded in the yielded :class:`Stopped` instead of propagating."""
    stopped = Stopped()

    def on_term(signum: int, frame: Any) -> None:
        raise Terminated(prog)

    old = signal.signal(signal.SIGTERM, on_term)
    try:
        yield stopped
    except KeyboardInterrupt:
        stopped.signal, stopped.exit_code = "SIGINT", 130
    except Terminated:
        stopped.signal, stopped.exit_code = "SIGTERM", 143
    finally:
        signal.signal(signal.SIGTERM, old)
