"""The graph's Fast DDS profile (heartbeats every 50 ms), loaded by every node unless the user
names one. No rclpy import: it only sets the environment before ``rclpy.init``.

A reliable reader learns what it missed only from the writer's heartbeat (Fast DDS default:
every 3 s), and the writer re-sends only what it still holds (``qos.WRITER_DEPTH``). A recorder
stopped for 0.3 s in a lockstep run then lost every later command of the run (the repair came
after it had closed the bag); with 50 ms it lost none (tests/graph/test_recording.py).
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping
from pathlib import Path

#: Fast DDS reads its default XML profiles from the file this variable names.
PROFILE_ENV = "FASTDDS_DEFAULT_PROFILES_FILE"
PROFILE_NAME = "fastdds_profile.xml"


def profile_path() -> Path:
    """The installed profile: ``share/planar_quad_common/fastdds_profile.xml`` of this install."""
    # <prefix>/lib/pythonX.Y/site-packages/planar_quad_common/ -> <prefix>/share/planar_quad_common
    here = Path(__file__).resolve().parent
    for prefix in here.parents:
        candidate = prefix / "share" / "planar_quad_common" / PROFILE_NAME
        if candidate.is_file():
            return candidate
    return here.parent / "config" / PROFILE_NAME  # a source checkout


def use_graph_profile(env: MutableMapping[str, str] = os.environ) -> str | None:
    """Point Fast DDS at the graph's profile unless ``FASTDDS_DEFAULT_PROFILES_FILE`` is set
    already (the user's own profile wins); returns the file Fast DDS will read, if any."""
    if env.get(PROFILE_ENV):
        return env[PROFILE_ENV]
    path = profile_path()
    if not path.is_file():
        return None
    env[PROFILE_ENV] = str(path)
    return str(path)
