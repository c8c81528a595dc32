"""Fast DDS shared-memory segments a killed process leaves in /dev/shm, and their removal.

A participant maps ``/dev/shm/fastdds_<id>`` (Fast DDS 3.x, Kilted; ``fastrtps_<id>`` in 2.x,
Humble and Jazzy) and its ``_el`` companion for its lifetime and
removes them on a clean exit; one that was SIGKILLed leaves them behind. What this removes is
only what nobody maps any more and what appeared after a given time (the run's own start), so
another run's live segments, and the shared port files, are never touched.
"""

from __future__ import annotations

import re
import time
from pathlib import Path

SHM = Path("/dev/shm")
_SEGMENT = re.compile(r"(fastdds|fastrtps)_[0-9a-f]{16}(_el)?")


def _mapped() -> set[str]:
    """Names of /dev/shm files some process on this machine maps or holds open."""
    names: set[str] = set()
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            for line in (proc / "maps").read_text().splitlines():
                if "/dev/shm/" in line:
                    names.add(line.rsplit("/", 1)[-1].replace(" (deleted)", ""))
            for fd in (proc / "fd").iterdir():
                target = str(fd.readlink())
                if target.startswith("/dev/shm/"):
                    names.add(target[len("/dev/shm/") :])
        except OSError:  # the process ended meanwhile, or is not ours to read
            continue
    return names


def stale_segments(since: float, min_age: float = 1.0) -> list[Path]:
    """Segments created after ``since`` (wall time), older than ``min_age`` s, mapped by nobody."""
    if not SHM.is_dir():
        return []
    now = time.time()
    candidates = []
    for f in SHM.iterdir():
        if not _SEGMENT.fullmatch(f.name):
            continue
        try:
            mtime = f.stat().st_mtime
        except OSError:
            continue
        if mtime >= since and now - mtime >= min_age:
            candidates.append(f)
    if not candidates:
        return []
    in_use = _mapped()
    return sorted(f for f in candidates if f.name not in in_use and f.name.removesuffix("_el") not in in_use)


def remove_stale_segments(since: float) -> list[str]:
    """Remove :func:`stale_segments`; returns the names removed."""
    removed = []
    for f in stale_segments(since):
        try:
            f.unlink()
            removed.append(f.name)
        except OSError:
            continue
    return removed
