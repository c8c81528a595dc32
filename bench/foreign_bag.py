"""Benchmark: ``analyze --state/--command`` on another stack's bag against rosbags' own reading
and deserializing of the same bag, and the analysis's peak memory for 1x and 10x the messages.

The bag is written here with rosbags (rosbag2, MCAP storage): a ``std_msgs/Float64MultiArray``
state topic (6 values) and a ``geometry_msgs/Twist`` command topic at 50 Hz from a stable
non-normal linear plant, episodes of ``--steps`` steps separated by 2 s pauses (the analysis's
default ``gap:1.0`` episodes). Per size: rosbags' ``AnyReader`` reading and deserializing every
message, then the analysis as a child process (``analyzer_node.analyze_cli``, the ``analyze``
command), alternated ``--repeat`` times, medians; peak RSS (the child's ru_maxrss).

    source ros2_ws/env.sh && python bench/foreign_bag.py [--messages 1000000] [--scales 1 10]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

DT_NS = 20_000_000
PAUSE_NS = 2_000_000_000
A = np.array(
    [
        [0.95, 0.5, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.9, 0.4, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.85, 0.3, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.8, 0.2, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.75, 0.1],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.7],
    ]
)
B = np.array([[0.0], [0.0], [0.0], [0.0], [0.0], [0.2]])


def write_bag(path: Path, messages: int, steps: int, seed: int = 0) -> int:
    """A rosbag2 (MCAP storage) of ``messages`` messages, written with rosbags; returns the count."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    F64 = ts.types["std_msgs/msg/Float64MultiArray"]
    Layout = ts.types["std_msgs/msg/MultiArrayLayout"]
    Twist = ts.types["geometry_msgs/msg/Twist"]
    Vector3 = ts.types["geometry_msgs/msg/Vector3"]
    rng = np.random.default_rng(seed)
    n, t = 0, 1_000_000_000
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c_state = w.add_connection("/state", F64.__msgtype__, typestore=ts)
        c_cmd = w.add_connection("/cmd_vel", Twist.__msgtype__, typestore=ts)
        layout = Layout(dim=[], data_offset=0)
        zero = Vector3(0.0, 0.0, 0.0)
        while n < messages:
            x = rng.uniform(-1, 1, size=6)
            for k in range(steps + 1):
                if n >= messages:
                    break
                w.write(c_state, t, ts.serialize_cdr(F64(layout=layout, data=x.copy()), F64.__msgtype__))
                n += 1
                if k < steps and n < messages:
                    u = -0.5 * x[5] + 0.3 * rng.standard_normal()
                    cmd = Twist(linear=Vector3(float(u), 0.0, 0.0), angular=zero)
                    w.write(c_cmd, t + DT_NS // 2, ts.serialize_cdr(cmd, Twist.__msgtype__))
                    n += 1
                    x = A @ x + B[:, 0] * u + 0.01 * rng.standard_normal(6)
                t += DT_NS
            t += PAUSE_NS
    return n


def rosbags_read(path: Path) -> tuple[int, float]:
    """rosbags reading and deserializing every message: (count, seconds)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    t0 = time.perf_counter()
    n = 0
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, _t, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            n += 1
    return n, time.perf_counter() - t0


CHILD = """
import resource, sys, time
t0 = time.perf_counter()
from analyzer_node.analyze_cli import main
rc = main(sys.argv[1:])
print(time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, rc)
"""


def analyze(path: Path, out: Path) -> tuple[float, float, dict]:
    """The analysis in a child process: (seconds, peak RSS MB, the bag's report)."""
    cmd = [sys.executable, "-c", CHILD, str(path), "--state", "/state:data", "--command", "/cmd_vel:linear.x"]
    res = subprocess.run([*cmd, "--out", str(out)], capture_output=True, text=True, check=False)
    if res.returncode != 0:
        sys.exit(f"analysis failed:\n{res.stdout}\n{res.stderr}")
    secs, rss, _rc = res.stdout.strip().splitlines()[-1].split()
    report = json.loads((out / "report.json").read_text())["bags"][0]
    return float(secs), float(rss), report


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--messages", type=int, default=1_000_000, help="messages of the 1x bag")
    ap.add_argument("--scales", type=int, nargs="+", default=[1, 10], help="bag sizes, in multiples")
    ap.add_argument("--steps", type=int, default=500, help="steps per episode")
    ap.add_argument("--repeat", type=int, default=1, help="alternated rounds at the 1x size")
    ap.add_argument("--keep", type=Path, help="write the bags here (and keep them)")
    args = ap.parse_args()
    print(f"# foreign bag, {time.strftime('%Y-%m-%d %H:%M')}, {platform.node()}, {platform.machine()}")
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep or Path(tmp)
        rss = {}
        for scale in args.scales:
            bag = root / f"bag_{scale}x"
            n = args.messages * scale
            if not bag.exists():
                t0 = time.perf_counter()
                write_bag(bag, n, args.steps)
                print(f"{scale}x: wrote {n} messages with rosbags in {time.perf_counter() - t0:.1f} s")
            raw, an = [], []
            for _ in range(args.repeat if scale == args.scales[0] else 1):
                raw.append(rosbags_read(bag)[1])
                secs, rss[scale], rep = analyze(bag, root / f"out_{scale}x")
                an.append(secs)
            t_raw, t_an = statistics.median(raw), statistics.median(an)
            print(
                f"{scale}x: {n} messages: rosbags read+deserialize {t_raw:.2f} s ({n / t_raw:.0f} msg/s); "
                f"analyze {t_an:.2f} s ({n / t_an:.0f} msg/s) = {t_raw / t_an:.2f}x rosbags; peak RSS "
                f"{rss[scale]:.0f} MB; {rep['episodes']} episodes, {rep['steps']} steps, "
                f"rho {rep['amplifier'].get('rho', float('nan')):.4f}"
            )
        if len(rss) > 1:
            lo, hi = args.scales[0], args.scales[-1]
            print(f"peak RSS {hi}x / {lo}x = {rss[hi] / rss[lo]:.3f}")


if __name__ == "__main__":
    main()
