"""Benchmark: where a lockstep cycle's time goes, hop by hop (a trace, not a profile).

Runs the graph of ``graph_cycle_rate.py`` (simulator, LQR policy, suppressor, recorder) once
with a tracer loaded into every node process through ``sitecustomize`` (a temporary folder
put first on PYTHONPATH; nothing in the nodes changes): it takes CLOCK_MONOTONIC at every
subscription callback's entry and exit and around every publish of the chain's topics, with
the message's (episode, step) (the recorder's callbacks are not traced). Matched by
(episode, step), it prints the median (and p90) of
each segment: publish, transport to the next callback, work between a callback's start and
its publish, and the whole cycle. The tracer adds a few microseconds per event.

    source ros2_ws/env.sh && python bench/hop_trace.py [--episodes 50]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

import numpy as np

from planar_quad_common.protocol import HANDSHAKE_EPISODE
from planar_quad_eval.graph.run import run_graph
from planar_quad_eval.graph.spec import GraphRunSpec

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from graph_cycle_rate import SUPPRESSOR  # noqa: E402

TRACER = r"""
import atexit, json, os, time
_ev = []
_dir = os.environ.get("PLANAR_QUAD_HOP_TRACE")


def _install():
    import rclpy.node
    import rclpy.publisher
    from planar_quad_common import cdr

    def ids(topic, m):
        t = topic.lstrip("/")
        if isinstance(m, bytes):
            if t == "quad/state":
                return cdr.decode_state_tuple(m)[:2]
            if t in ("quad/cmd", "quad/cmd_raw"):
                return cdr.decode_command_tuple(m)[:2]
            return None
        if t in ("quad/state", "quad/cmd", "quad/cmd_raw"):
            return m.episode, m.step
        return None

    publish = rclpy.publisher.Publisher.publish

    def traced_publish(self, msg):
        t0 = time.monotonic_ns()
        publish(self, msg)
        t1 = time.monotonic_ns()
        key = ids(self.topic_name, msg)
        if key is not None:
            _ev.append(("pub", self.topic_name.lstrip("/"), key[0], key[1], t0, t1))

    rclpy.publisher.Publisher.publish = traced_publish
    create = rclpy.node.Node.create_subscription

    def traced_create(self, msg_type, topic, callback, qos, **kw):
        if self.get_name() == "recorder":  # the chain's callbacks only
            return create(self, msg_type, topic, callback, qos, **kw)

        def cb(m, _cb=callback, _t=topic.lstrip("/")):
            t0 = time.monotonic_ns()
            _cb(m)
            t1 = time.monotonic_ns()
            key = ids(_t, m)
            if key is not None:
                _ev.append(("cb", _t, key[0], key[1], t0, t1))
        return create(self, msg_type, topic, cb, qos, **kw)

    rclpy.node.Node.create_subscription = traced_create


if _dir:
    _install()

    @atexit.register
    def _dump():
        if _ev:
            with open(os.path.join(_dir, f"trace-{os.getpid()}.json"), "w") as f:
                json.dump(_ev, f)
"""

#: (name, (kind, topic, 0 = start / 1 = end, same or next step), (...)): segment from a to b.
SEGMENTS = [
    ("simulator: publish state", ("pub", "quad/state", 0, 0), ("pub", "quad/state", 1, 0)),
    ("transport state -> policy", ("pub", "quad/state", 1, 0), ("cb", "quad/state", 0, 0)),
    ("policy: callback to publish", ("cb", "quad/state", 0, 0), ("pub", "quad/cmd_raw", 0, 0)),
    ("policy: publish cmd_raw", ("pub", "quad/cmd_raw", 0, 0), ("pub", "quad/cmd_raw", 1, 0)),
    ("transport cmd_raw -> suppressor", ("pub", "quad/cmd_raw", 1, 0), ("cb", "quad/cmd_raw", 0, 0)),
    ("suppressor: callback to publish", ("cb", "quad/cmd_raw", 0, 0), ("pub", "quad/cmd", 0, 0)),
    ("suppressor: publish cmd", ("pub", "quad/cmd", 0, 0), ("pub", "quad/cmd", 1, 0)),
    ("suppressor: after cmd (status)", ("pub", "quad/cmd", 1, 0), ("cb", "quad/cmd_raw", 1, 0)),
    ("transport cmd -> simulator", ("pub", "quad/cmd", 1, 0), ("cb", "quad/cmd", 0, 0)),
    ("simulator: callback to publish", ("cb", "quad/cmd", 0, 0), ("pub", "quad/state", 0, 1)),
    ("cycle", ("pub", "quad/state", 0, 0), ("pub", "quad/state", 0, 1)),
]


def segments(events: list) -> dict[str, np.ndarray]:
    """Microseconds of each segment over every (episode, step) where both ends were seen."""
    at: dict[tuple, dict] = defaultdict(dict)
    for kind, topic, ep, step, t0, t1 in events:
        at[(ep, step)][(kind, topic)] = (t0, t1)
    out: dict[str, list[float]] = {name: [] for name, _, _ in SEGMENTS}
    for ep, k in list(at):
        for name, a, b in SEGMENTS:
            ea = at.get((ep, k + a[3]), {}).get(a[:2])
            eb = at.get((ep, k + b[3]), {}).get(b[:2])
            if ea is not None and eb is not None:
                out[name].append((eb[b[2]] - ea[a[2]]) / 1e3)
    return {k: np.array(v) for k, v in out.items()}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=50, help="episodes x 80 steps (default 50)")
    args = ap.parse_args()
    os.environ.setdefault("PLANAR_QUAD_EXECUTOR", "events")
    with tempfile.TemporaryDirectory() as tmp:
        hook, traces = Path(tmp) / "hook", Path(tmp) / "traces"
        hook.mkdir()
        traces.mkdir()
        (hook / "sitecustomize.py").write_text(TRACER)
        os.environ["PYTHONPATH"] = f"{hook}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"
        os.environ["PLANAR_QUAD_HOP_TRACE"] = str(traces)
        spec = GraphRunSpec(
            scenario="nominal_hover", n_episodes=args.episodes, horizon=80, suppressor=SUPPRESSOR
        )
        res = run_graph(spec, Path(tmp) / "run", timeout=600)
        if not res.ok or res.problems:
            raise SystemExit(f"graph run failed: {res.problems} {res.exit_codes}")
        events = [e for f in sorted(traces.glob("trace-*.json")) for e in json.loads(f.read_text())]
    seg = segments([e for e in events if e[2] != HANDSHAKE_EPISODE])  # the start-up handshake left out
    print(
        f"# hop trace, {args.episodes} episodes x 80 steps, executor {os.environ['PLANAR_QUAD_EXECUTOR']}; "
        "microseconds, median and p90"
    )
    for name, v in seg.items():
        if v.size:
            print(f"{name:34s} {np.median(v):7.1f}  {np.percentile(v, 90):7.1f}   ({v.size} samples)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
