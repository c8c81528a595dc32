"""Process-parallel map for the offline analysis: the bags of a run are independent, so they
are read on every core. Results come back in input order, so a parallel analysis is the serial
one bit for bit.

Workers are forked: importing the analysis (python-control, scipy) takes about 2 s, which a
spawned worker would pay again. Forking a process that runs other threads can
deadlock the child on a lock one of them held, so with other threads alive (a ROS node, a
progress bar) the map runs in this process instead.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from typing import Any, TypeVar

R = TypeVar("R")

Mapper = Callable[..., Iterator[Any]]


def default_jobs() -> int:
    """The cores this process may use (its CPU affinity, not the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def effective_jobs(jobs: int | None, tasks: int) -> int:
    """How many worker processes a map of ``tasks`` items gets: ``jobs`` (None: every core this
    process may use), at most one per task, and 1 (this process) where forking is unsafe."""
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise ValueError(f"jobs={jobs!r}: expected a positive integer or None (every core)")
    n = min(default_jobs() if jobs is None else jobs, tasks)
    if n <= 1 or threading.active_count() > 1 or "fork" not in multiprocessing.get_all_start_methods():
        return 1
    return n


@contextmanager
def mapper(jobs: int | None, tasks: int) -> Iterator[Mapper]:
    """A ``map(fn, *iterables)`` that keeps input order, on ``effective_jobs`` processes."""
    n = effective_jobs(jobs, tasks)
    if n == 1:
        yield map
        return
    pool = ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("fork"), initializer=_worker_start)

    def pmap(fn: Callable[..., R], *its: Iterable[Any]) -> Iterator[R]:
        return pool.map(fn, *its)  # one item per task: a bag or a group is milliseconds of work

    try:
        yield pmap
    except BaseException:  # Ctrl-C or an error: drop the tasks not begun, let the running end
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _worker_start() -> None:
    """A worker leaves Ctrl-C to the process that started it (which cancels what is left), so an
    interrupted analysis ends with one message instead of a traceback per worker."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
