"""Output folders checked before the work, no rclpy: every command line that writes a folder
refuses one it cannot use (a file, a path under a file, unwritable, or holding results already)
at once, naming it, instead of failing after minutes of work with a traceback."""

from __future__ import annotations

import os
from pathlib import Path


def output_folder_refusal(out: Path, must_be_empty: bool = True) -> str | None:
    """Why ``out`` cannot be written as an output folder, or None; it is made (with its parents)
    when missing. ``must_be_empty``: a folder that holds anything is refused too."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        return f"output folder {str(out)!r} is a file, not a folder"
    if must_be_empty and out.is_dir() and any(out.iterdir()):
        return f"output folder {str(out)!r} exists and is not empty"
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".write_test-{os.getpid()}"
        probe.touch()
        probe.unlink()
    except OSError as exc:
        return f"output folder {str(out)!r} cannot be made or written: {exc.strerror or exc}"
    return None
