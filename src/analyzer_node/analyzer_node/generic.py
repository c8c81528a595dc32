"""``analyze`` for any robot's bag: state and command streams by topic and field path, episodes,
the same metrics as for the graph's bags, and the measured amplifier. No rclpy.

Alignment rule: the state samples define the steps t_0 < t_1 < ... (receive times); the command
of step k is the last command received at or before t_{k+1}, the one a zero-order-hold plant ran
on while it went from x_k to x_{k+1}. Steps before the first command are dropped. Episodes come
from a topic (each of its messages starts one), fixed windows of N steps, or gaps: a state stream
pause longer than S seconds starts a new episode (default ``gap:1.0``). Episodes shorter than 3
states are dropped and counted.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from analyzer_node import metrics
from analyzer_node.analysis import bootstrap_ci
from analyzer_node.anybag import AnyBag, TopicSpec, expand, value_at
from analyzer_node.bag.errors import BagError
from analyzer_node.identify import IdentificationError, measured_amplifier

#: The per-episode figures of any bag (the graph's, without the planar-quad-specific ones).
GENERIC_METRICS = (
    "action_var",
    "control_rms",
    "du_rms",
    "d2u_rms",
    "caps_smoothness",
    "trace_sigma_x",
    "peak_state_norm",
    "state_rms",
)


@dataclass(frozen=True)
class GenericSpec:
    state: TopicSpec
    command: TopicSpec
    raw_command: TopicSpec | None = None
    episodes: str = "gap:1.0"

    def __post_init__(self) -> None:
        kind, _, arg = self.episodes.partition(":")
        ok = {"gap": _positive_float, "window": _positive_int, "topic": lambda a: a.startswith("/")}
        if kind not in ok or not ok[kind](arg):
            raise BagError(
                f"--episodes {self.episodes!r}: expected gap:SECONDS (> 0), window:STEPS (>= 2) "
                "or topic:/NAME"
            )


def _positive_float(a: str) -> bool:
    try:
        return float(a) > 0
    except ValueError:
        return False


def _positive_int(a: str) -> bool:
    return a.isdigit() and int(a) >= 2


@dataclass
class Stream:
    topic: str
    fields: list[str]
    t: np.ndarray  # (N,) ns
    v: np.ndarray  # (N, d)


def read_streams(bag: AnyBag, spec: GenericSpec) -> tuple[dict[str, Stream], list[int]]:
    """The state, command (and raw command) streams by field path, and the episode-start times
    of an episode topic."""
    specs = {"state": spec.state, "command": spec.command}
    if spec.raw_command is not None:
        specs["raw_command"] = spec.raw_command
    ep_topic = spec.episodes.partition(":")[2] if spec.episodes.startswith("topic:") else None
    topics = sorted({s.topic for s in specs.values()} | ({ep_topic} if ep_topic else set()))
    fields: dict[str, list[str]] = {}
    times: dict[str, list[int]] = {k: [] for k in specs}
    values: dict[str, list[list[float]]] = {k: [] for k in specs}
    starts: list[int] = []
    for topic, t_ns, msg in bag.messages(topics):
        if topic == ep_topic:
            starts.append(t_ns)
        for key, sp in specs.items():
            if sp.topic != topic:
                continue
            if key not in fields:
                fields[key] = expand(msg, sp.fields)
                if not fields[key]:
                    raise BagError(
                        f"{str(bag.path)!r}: {key} fields {', '.join(sp.fields)} of {topic} hold no number "
                        f"in its first message (an empty array?); expected at least one"
                    )
            times[key].append(t_ns)
            values[key].append([value_at(msg, f) for f in fields[key]])
    out = {}
    for key, sp in specs.items():
        if not times[key]:
            raise BagError(f"{str(bag.path)!r}: topic {sp.topic} ({key}) has no messages")
        out[key] = Stream(
            sp.topic,
            fields[key],
            np.asarray(times[key], dtype=np.int64),
            np.asarray(values[key], dtype=float),
        )
        check_stream(str(bag.path), key, out[key])
    return out, starts


def check_stream(bag: str, key: str, s: Stream) -> None:
    """BagError when a stream breaks what the analysis assumes, saying where: a non-finite
    sample (the metrics and the fit would be NaN, or drop it silently), or time going
    backwards (a clock reset: episodes then overlap in time and commands cannot be aligned to
    states by time)."""
    bad = ~np.isfinite(s.v)
    if bad.any():
        i, j = (int(a[0]) for a in np.nonzero(bad))
        raise BagError(
            f"{bag!r}: {key} topic {s.topic} has {int(bad.any(axis=1).sum())} message(s) with non-finite "
            f"values, the first at message {i} (t = {int(s.t[i])} ns), field {s.fields[j]} = {s.v[i, j]}; "
            "expected finite numbers (drop or repair those messages)"
        )
    back = np.nonzero(np.diff(s.t) < 0)[0]
    if back.size:
        i = int(back[0]) + 1
        raise BagError(
            f"{bag!r}: time goes backwards on {s.topic} ({key}) at message {i}: t = {int(s.t[i])} ns after "
            f"{int(s.t[i - 1])} ns ({back.size} time(s) in all; a clock reset between episodes?); episodes "
            "would overlap in time and commands could not be aligned to states: split the bag there"
        )


def align(state: Stream, cmd: Stream) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """States ``x_0..x_T``, commands ``u_0..u_{T-1}`` (the rule of the module docstring) and the
    state times, from the first step that has a command."""
    idx = np.searchsorted(cmd.t, state.t[1:], side="right") - 1  # last command at or before t_{k+1}
    first = int(np.argmax(idx >= 0)) if np.any(idx >= 0) else None
    if first is None:
        raise BagError(f"no command on {cmd.topic} arrives before the last state on {state.topic}")
    return state.v[first:], cmd.v[idx[first:]], state.t[first:]


def split(t: np.ndarray, rule: str, starts: list[int]) -> tuple[list[tuple[int, int]], int]:
    """Episode index ranges ``[i, j)`` of the state samples, and how many were too short."""
    kind, _, arg = rule.partition(":")
    n = len(t)
    if kind == "gap":
        cuts = [0, *(np.nonzero(np.diff(t) > float(arg) * 1e9)[0] + 1).tolist(), n]
    elif kind == "window":
        cuts = sorted({*range(0, n, int(arg) + 1), n})  # windows of N steps (N + 1 states)
    else:
        cuts = sorted({0, *np.searchsorted(t, np.asarray(starts, dtype=np.int64)).tolist(), n})
    ranges = [(a, b) for a, b in zip(cuts[:-1], cuts[1:], strict=True) if b - a >= 3]
    short = sum(1 for a, b in zip(cuts[:-1], cuts[1:], strict=True) if 0 < b - a < 3)
    return ranges, short


def episode_metrics(x: np.ndarray, u: np.ndarray) -> dict[str, float]:
    """:data:`GENERIC_METRICS` of one episode (states ``(T+1, n)``, commands ``(T, m)``)."""
    xs, us = x[None], u[None]
    return {
        "action_var": float(metrics.action_variance(us)[0]),
        "control_rms": float(metrics.control_rms(us)[0]),
        "du_rms": float(metrics.du_rms(us)[0]),
        "d2u_rms": float(metrics.du_rms(us, 2)[0]),
        "caps_smoothness": float(metrics.caps_smoothness(us)[0]),
        "trace_sigma_x": float(metrics.trace_state_covariance(xs)[0]),
        "peak_state_norm": float(metrics.peak_state_norm(xs)[0]),
        "state_rms": float(metrics.state_rms(xs)[0]),
    }


def _summary(rows: list[dict[str, float]], n_boot: int, seed: int) -> dict[str, Any]:
    out = {}
    for m in rows[0] if rows else []:
        v = np.array([r[m] for r in rows])
        out[m] = {"mean": float(np.nanmean(v)), "ci95": list(bootstrap_ci(v, n_boot, seed))}
    return out


def analyze_bag(path: str | Path, spec: GenericSpec, n_boot: int = 500, seed: int = 0) -> dict[str, Any]:
    """One bag: its topics, the fields read, the episodes, the metrics (mean and bootstrap CI
    over episodes) and the measured amplifier (or why it cannot be identified)."""
    bag = AnyBag(path)
    streams, starts = read_streams(bag, spec)
    x, u, t = align(streams["state"], streams["command"])
    ranges, short = split(t, spec.episodes, starts)
    if not ranges:
        raise BagError(f"{str(bag.path)!r}: no episode of 3 or more aligned states under {spec.episodes!r}")
    eps = [(x[a:b], u[a : b - 1]) for a, b in ranges]
    rows = [episode_metrics(xe, ue) for xe, ue in eps]
    out: dict[str, Any] = {
        "bag": str(bag.path),
        "topics": bag.topics,
        "fields": {k: {"topic": s.topic, "fields": s.fields} for k, s in streams.items()},
        "episodes": len(eps),
        "short_episodes_dropped": short,
        "steps": int(sum(len(ue) for _, ue in eps)),
        "metrics": _summary(rows, n_boot, seed),
    }
    if "raw_command" in streams:
        _, r, _ = align(streams["state"], streams["raw_command"])
        raw = [episode_metrics(xe, r[a : b - 1]) for (a, b), (xe, _) in zip(ranges, eps, strict=True)]
        out["raw_command_metrics"] = _summary(raw, n_boot, seed)
        out["reduction_pct"] = {
            m: float(metrics.reduction_pct(out["raw_command_metrics"][m]["mean"], out["metrics"][m]["mean"]))
            for m in ("action_var", "du_rms", "d2u_rms", "caps_smoothness")
            if out["raw_command_metrics"][m]["mean"]
        }
    try:
        out["amplifier"] = measured_amplifier(eps, n_boot=min(n_boot, 500), seed=seed)
    except IdentificationError as exc:
        out["amplifier"] = {"error": str(exc)}
    return out
