"""The graph's Fast DDS profile (heartbeats every 50 ms), loaded by every node unless the user
names one. No rclpy import: it only sets the environment before ``rclpy.init``.

A reliable reader learns what it missed only from the writer's heartbeat (Fast DDS default:
every 3 s), and the writer re-sends only what it still holds (``qos.WRITER_DEPTH``). A recorder
stopped for 0.3 s in a lockstep run then lost every later command of the run (the repair came
after it had closed the bag); with 50 ms it lost none (tests/graph/test_recording.py). Every
node's end waits for its readers' acknowledgements (``wait_for_all_acked``), which a 3 s
heartbeat also makes last up to 3 s: what made Jazzy's graph runs 4x slower than Kilted's.

The two Fast DDS generations differ in both the variable and the XML: Fast DDS 3.x (Kilted)
reads ``FASTDDS_DEFAULT_PROFILES_FILE`` with ``heartbeat_period``; Fast DDS 2.x (Humble, Jazzy)
reads ``FASTRTPS_DEFAULT_PROFILES_FILE`` with ``heartbeatPeriod`` and refuses the other spelling
(and 3.x still reads the old variable, refusing 2.x's spelling). So the installed generation is
found (its library's name) and only its variable is set, to its file.

With discovery on loopback (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, which every process of
this project sets) the ``*_loopback.xml`` variant is loaded: the same writer profile, and the
participant's transports (shared memory; UDPv4 allowed on 127.0.0.1 only) so that no socket
listens on the wildcard or an external address.
"""

from __future__ import annotations

import os
import sys
from collections.abc import MutableMapping
from pathlib import Path

#: The variable each Fast DDS generation reads its default XML profiles from, and our file.
PROFILE_ENVS = {3: "FASTDDS_DEFAULT_PROFILES_FILE", 2: "FASTRTPS_DEFAULT_PROFILES_FILE"}
PROFILE_NAMES = {3: "fastdds_profile.xml", 2: "fastrtps_profile.xml"}
#: Fast DDS 3.x's variable (the default generation).
PROFILE_ENV = PROFILE_ENVS[3]
PROFILE_NAME = PROFILE_NAMES[3]
#: The generation of each distro's Fast DDS, when no library says it.
DISTRO_FASTDDS = {"humble": 2, "jazzy": 2, "kilted": 3}


def fastdds_generation(env: MutableMapping[str, str] = os.environ, prefix: str = sys.prefix) -> int:
    """2 or 3: the Fast DDS this process will load, by its library (``libfastrtps.so`` is 2.x,
    ``libfastdds.so`` 3.x) in the interpreter's ``prefix`` (the PyPI wheels), the ROS prefixes
    and the library path; else by ``ROS_DISTRO``; else 3."""
    dirs = [Path(prefix) / "lib"]
    dirs += [Path(p) / "lib" for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    dirs += [Path(p) for p in env.get("LD_LIBRARY_PATH", "").split(os.pathsep) if p]
    for d in dirs:
        if (d / "libfastdds.so").exists():
            return 3
        if (d / "libfastrtps.so").exists():
            return 2
    return DISTRO_FASTDDS.get(env.get("ROS_DISTRO", ""), 3)


def profile_path(generation: int = 3, loopback: bool = False) -> Path:
    """The installed profile of a Fast DDS generation: ``share/planar_quad_common/<file>``
    (``loopback``: its variant with the transports confined to loopback)."""
    # <prefix>/lib/pythonX.Y/site-packages/planar_quad_common/ -> <prefix>/share/planar_quad_common
    name = PROFILE_NAMES[generation]
    if loopback:
        name = name.replace(".xml", "_loopback.xml")
    here = Path(__file__).resolve().parent
    for prefix in here.parents:
        candidate = prefix / "share" / "planar_quad_common" / name
        if candidate.is_file():
            return candidate
    return here.parent / "config" / name  # a source checkout


def use_graph_profile(env: MutableMapping[str, str] = os.environ) -> str | None:
    """Point the installed Fast DDS at the graph's profile unless either variable is set
    already (the user's own profile wins); returns the file Fast DDS will read, if any."""
    for var in PROFILE_ENVS.values():
        if env.get(var):
            return env[var]
    generation = fastdds_generation(env)
    path = profile_path(generation, loopback=env.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST")
    if not path.is_file():
        return None
    env[PROFILE_ENVS[generation]] = str(path)
    return str(path)
