"""The fair scheduler's time slice of a process: normal scheduling (SCHED_OTHER), no privilege.

Linux 6.12 and later schedule normal tasks by EEVDF, where a task may ask for a shorter slice
than the default (``sched_setattr`` with ``sched_runtime``, 0.1-100 ms): a task that wakes up
with a shorter slice than the running one preempts it (a busy process beside a realtime graph
otherwise keeps the core for the rest of its slice: a loop sleeping to 10 ms deadlines woke up
to 4 ms late, bench/wakeup_latency.py). It gives no more CPU, only the turn sooner; any user may
set it, and children inherit it. No rclpy; Python has no ``sched_setattr``, so it is called through libc.
"""

from __future__ import annotations

import ctypes
import errno
import os
import platform

#: The kernel's bounds for a custom slice (kernel/sched/syscalls.c), seconds.
SLICE_MIN, SLICE_MAX = 1e-4, 0.1
#: sched_setattr, sched_getattr by architecture.
_SYSCALLS = {"x86_64": (314, 315), "aarch64": (274, 275)}
#: The C library the system calls go through (errno kept for the messages).
_LIBC = ctypes.CDLL(None, use_errno=True)


class _Attr(ctypes.Structure):
    _fields_ = [
        ("size", ctypes.c_uint32),
        ("sched_policy", ctypes.c_uint32),
        ("sched_flags", ctypes.c_uint64),
        ("sched_nice", ctypes.c_int32),
        ("sched_priority", ctypes.c_uint32),
        ("sched_runtime", ctypes.c_uint64),
        ("sched_deadline", ctypes.c_uint64),
        ("sched_period", ctypes.c_uint64),
        ("sched_util_min", ctypes.c_uint32),
        ("sched_util_max", ctypes.c_uint32),
    ]


def _syscalls() -> tuple[int, int]:
    machine = platform.machine()
    if platform.system() != "Linux" or machine not in _SYSCALLS:
        raise OSError(f"a fair-scheduler slice needs Linux on {' or '.join(_SYSCALLS)}; this is {machine}")
    return _SYSCALLS[machine]


def _get(pid: int) -> _Attr:
    attr = _Attr()
    if _LIBC.syscall(_syscalls()[1], pid, ctypes.byref(attr), ctypes.sizeof(_Attr), 0) != 0:
        err = ctypes.get_errno()
        raise OSError(err, f"sched_getattr: {os.strerror(err)}")
    return attr


def fair_slice(pid: int = 0) -> float:
    """The fair-scheduler slice of ``pid`` (0: this thread), seconds (0.0: a kernel before 6.12,
    which does not say it)."""
    return float(_get(pid).sched_runtime) / 1e9


def set_fair_slice(seconds: float, pid: int = 0) -> float:
    """Ask for a ``seconds`` slice under normal scheduling for ``pid`` (0: this thread, and what
    it starts from now on; ``seconds`` 0: back to the kernel's default); returns the slice the
    kernel reports. OSError naming the value when refused, or when the kernel keeps its own
    (before 6.12: no custom slices)."""
    if seconds != 0 and not SLICE_MIN <= seconds <= SLICE_MAX:
        raise ValueError(
            f"slice {seconds} s refused: expected [{SLICE_MIN}, {SLICE_MAX}] s (the kernel's bounds) or 0"
        )
    current = _get(pid)
    if current.sched_policy not in (os.SCHED_OTHER, os.SCHED_BATCH):
        raise OSError(
            f"slice {seconds} s not applied: the task runs under policy {current.sched_policy}, "
            "not SCHED_OTHER"
        )
    attr = _Attr(size=ctypes.sizeof(_Attr), sched_policy=current.sched_policy, sched_nice=current.sched_nice)
    attr.sched_runtime = round(seconds * 1e9)
    if _LIBC.syscall(_syscalls()[0], pid, ctypes.byref(attr), 0) != 0:
        err = ctypes.get_errno()
        raise OSError(err, f"slice {seconds} s not applied: sched_setattr: {os.strerror(err)}")
    got = fair_slice(pid)
    if seconds and abs(got - seconds) > 1e-9:
        raise OSError(
            f"slice {seconds} s not applied: the kernel reports {got} s ({platform.release()}; custom "
            "slices need Linux 6.12 or later)"
        )
    return got


def set_process_fair_slice(seconds: float) -> int:
    """:func:`set_fair_slice` for every thread of this process (the middleware's too: they were
    started before a node could ask); returns how many threads were set."""
    tids = sorted(int(t) for t in os.listdir("/proc/self/task"))
    done = 0
    for tid in tids:
        try:
            set_fair_slice(seconds, tid)
        except OSError as exc:
            if exc.errno == errno.ESRCH:  # a thread that ended meanwhile
                continue
            raise
        done += 1
    return done
