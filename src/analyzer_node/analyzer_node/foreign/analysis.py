"""``analyze`` for any robot's bag: state and command streams by topic and field path, the
episodes of :mod:`analyzer_node.foreign.episodes` (its alignment and episode rules), the same
metrics as for the graph's bags, and the measured amplifier. No rclpy. The bag is read once, in
chunks, each stream checked as it goes (a non-finite sample, time going backwards), and each
episode analysed as soon as it is complete, so memory holds about one episode.
"""

from __future__ import annotations

from array import array
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from analyzer_node import metrics
from analyzer_node.bag.errors import BagError
from analyzer_node.foreign.episodes import Episodes
from analyzer_node.foreign.fields import FieldReader, expand
from analyzer_node.foreign.read import AnyBag, TopicSpec
from analyzer_node.loop.identify import IdentificationError, Transitions, TransitionSet, measured_amplifier
from analyzer_node.statistics import bootstrap_ci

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


#: The streams of a generic analysis, in the order they are reported (and their errors raised).
KEYS = ("state", "command", "raw_command")

#: Messages decoded between two passes of the episode assembler: its arrays stay small.
CHUNK = 16384


@dataclass
class _Check:
    """One stream's running checks (what :class:`Episodes` assumes), kept over the whole bag so
    an error names the first bad message and counts them all: a non-finite sample (the metrics
    and the fit would be NaN, or drop it silently), time going backwards (a clock reset:
    episodes would overlap in time and commands could not be aligned to states by time)."""

    topic: str
    key: str
    fields: list[str]
    count: int = 0
    last: int | None = None
    nonfinite: int = 0
    first_nonfinite: tuple[int, int, int, float] | None = None  # message, t, field, value
    backwards: int = 0
    first_backwards: tuple[int, int, int] | None = None  # message, t, the t before

    def update(self, t: np.ndarray, v: np.ndarray | None) -> bool:
        """Check a chunk; True when the stream is still good."""
        if v is not None:
            bad = ~np.isfinite(v)
            rows = np.flatnonzero(bad.any(axis=1))
            if rows.size:
                if self.first_nonfinite is None:
                    i = int(rows[0])
                    j = int(np.flatnonzero(bad[i])[0])
                    self.first_nonfinite = (self.count + i, int(t[i]), j, float(v[i, j]))
                self.nonfinite += rows.size
        prev = np.concatenate([[self.last], t[:-1]]) if self.last is not None else t[:-1]
        back = np.flatnonzero(t[len(t) - len(prev) :] < prev)
        if back.size:
            if self.first_backwards is None:
                i = int(back[0]) + len(t) - len(prev)
                self.first_backwards = (self.count + i, int(t[i]), int(prev[back[0]]))
            self.backwards += back.size
        self.count += len(t)
        if len(t):
            self.last = int(t[-1])
        return self.first_nonfinite is None and self.first_backwards is None

    def error(self, bag: str) -> BagError | None:
        if self.count == 0:
            return BagError(f"{bag!r}: topic {self.topic} ({self.key}) has no messages")
        if self.first_nonfinite is not None:
            i, t, j, val = self.first_nonfinite
            return BagError(
                f"{bag!r}: {self.key} topic {self.topic} has {self.nonfinite} message(s) with non-finite "
                f"values, the first at message {i} (t = {t} ns), field {self.fields[j]} = {val}; "
                "expected finite numbers (drop or repair those messages)"
            )
        if self.first_backwards is not None:
            i, t, before = self.first_backwards
            return BagError(
                f"{bag!r}: time goes backwards on {self.topic} ({self.key}) at message {i}: t = {t} ns after "
                f"{before} ns ({self.backwards} time(s) in all; a clock reset between episodes?); episodes "
                "would overlap in time and commands could not be aligned to states: split the bag there"
            )
        return None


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


def _summary(rows: dict[str, array], n_boot: int, seed: int) -> dict[str, Any]:
    out = {}
    for m, values in rows.items():
        v = np.frombuffer(values, dtype=float) if len(values) else np.zeros(0)
        out[m] = {"mean": float(np.nanmean(v)), "ci95": list(bootstrap_ci(v, n_boot, seed))}
    return out


class _Streams:
    """A bag's messages by stream, read into chunks: each stream's samples checked, fed to the
    episode assembler, every complete episode handed to ``on_episode``."""

    def __init__(self, bag: AnyBag, spec: GenericSpec, on_episode: Callable[..., None]) -> None:
        self.bag, self.on_episode = bag, on_episode
        self.specs = {"state": spec.state, "command": spec.command}
        if spec.raw_command is not None:
            self.specs["raw_command"] = spec.raw_command
        ep_topic = spec.episodes.partition(":")[2] if spec.episodes.startswith("topic:") else None
        self.by_topic: dict[str, list[str]] = {}
        for key, sp in self.specs.items():
            self.by_topic.setdefault(sp.topic, []).append(key)
        if ep_topic:
            self.by_topic.setdefault(ep_topic, []).append("episode")
        self.episodes = Episodes(spec.episodes, "raw_command" in self.specs)
        self.checks: dict[str, _Check] = {}
        self.readers: dict[str, FieldReader] = {}
        self.times: dict[str, list[int]] = {k: [] for k in [*self.specs, "episode"]}
        self.rows: dict[str, list[Any]] = {k: [] for k in self.specs}
        self.good = True  # no stream has failed a check: episodes are still assembled

    def read(self) -> None:
        pending = 0
        for topic, t_ns, msg in self.bag.messages(sorted(self.by_topic)):
            for key in self.by_topic[topic]:
                self.times[key].append(t_ns)
                if key != "episode":
                    get = self.readers.get(key) or self._reader(key, topic, msg)
                    self.rows[key].append(get(msg))
            pending += 1
            if pending >= CHUNK:
                self._flush()
                pending = 0
        self._flush(final=True)
        for key, sp in self.specs.items():
            self.checks.setdefault(key, _Check(sp.topic, key, []))

    def _reader(self, key: str, topic: str, msg: Any) -> FieldReader:
        """The field reader of ``key``'s stream, from its first message."""
        sp = self.specs[key]
        fields = expand(msg, sp.fields)
        if not fields:
            raise BagError(
                f"{str(self.bag.path)!r}: {key} fields {', '.join(sp.fields)} of {topic} hold no number "
                f"in its first message (an empty array?); expected at least one"
            )
        self.readers[key] = FieldReader(fields)
        self.checks[key] = _Check(sp.topic, key, fields)
        return self.readers[key]

    def _flush(self, final: bool = False) -> None:
        for key in self.specs:
            if self.times[key]:
                t = np.asarray(self.times[key], dtype=np.int64)
                v = self.readers[key].array(self.rows[key])
                self.times[key].clear()
                self.rows[key].clear()
                self.good = self.checks[key].update(t, v) and self.good
                if self.good:
                    self.episodes.add(key, t, v)
        if self.times["episode"]:
            if self.good:
                self.episodes.add("episode", np.asarray(self.times["episode"], dtype=np.int64))
            self.times["episode"].clear()
        if self.good:
            for ep in self.episodes.ready(final):
                self.on_episode(*ep)


def analyze_bag(path: str | Path, spec: GenericSpec, n_boot: int = 500, seed: int = 0) -> dict[str, Any]:
    """One bag: its topics, the fields read, the episodes, the metrics (mean and bootstrap CI
    over episodes) and the measured amplifier (or why it cannot be identified). One pass over
    the bag in chunks; what is kept per episode is its metrics and its transitions' R factor."""
    bag = AnyBag(path)
    rows: dict[str, array] = {m: array("d") for m in GENERIC_METRICS}  # 8 bytes a value
    raw_rows: dict[str, array] = {m: array("d") for m in GENERIC_METRICS}
    parts = TransitionSet()
    steps = 0

    def on_episode(x: np.ndarray, u: np.ndarray, r: np.ndarray | None) -> None:
        nonlocal steps
        for m, v in episode_metrics(x, u).items():
            rows[m].append(v)
        if r is not None:
            for m, v in episode_metrics(x, r).items():
                raw_rows[m].append(v)
        parts.add(Transitions.of(x, u))
        steps += len(u)

    streams = _Streams(bag, spec, on_episode)
    streams.read()
    checks, episodes = streams.checks, streams.episodes
    for k in KEYS:
        if k in checks and (err := checks[k].error(str(bag.path))) is not None:
            raise err
    if not episodes.started:
        raise BagError(
            f"no command on {spec.command.topic} arrives before the last state on {spec.state.topic}"
        )
    if not len(parts):
        raise BagError(f"{str(bag.path)!r}: no episode of 3 or more aligned states under {spec.episodes!r}")
    out: dict[str, Any] = {
        "bag": str(bag.path),
        "topics": bag.topics,
        "fields": {k: {"topic": checks[k].topic, "fields": checks[k].fields} for k in KEYS if k in checks},
        "episodes": len(parts),
        "short_episodes_dropped": episodes.short,
        "steps": steps,
        "metrics": _summary(rows, n_boot, seed),
    }
    if raw_rows["action_var"]:
        out["raw_command_metrics"] = _summary(raw_rows, n_boot, seed)
        out["reduction_pct"] = {
            m: float(metrics.reduction_pct(out["raw_command_metrics"][m]["mean"], out["metrics"][m]["mean"]))
            for m in ("action_var", "du_rms", "d2u_rms", "caps_smoothness")
            if out["raw_command_metrics"][m]["mean"]
        }
    try:
        out["amplifier"] = measured_amplifier(parts, n_boot=min(n_boot, 500), seed=seed)
    except IdentificationError as exc:
        out["amplifier"] = {"error": str(exc)}
    if bag.damage:  # read up to the damage, as the graph's own bags are: said, and an error
        out.update(recovered=True, error="; ".join(bag.damage))
    return out
