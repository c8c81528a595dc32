"""A recorded bag as complete episodes, streamed; no rclpy.

Records are read straight from the MCAP stream (:func:`analyzer_node.bag.scan_raw`) and
decoded by :mod:`planar_quad_common.cdr`. An episode's records are held only until the
episode is complete (two episodes, or two fleet batches, later), then handed on as a
:class:`Block` of stacked arrays, so memory does not grow with the number of bags or episodes.

Conditions. A run's condition comes from its EpisodeInfo: ``condition`` when set (``white``
or ``filtered``), else ``white`` for beta = 1 and ``filtered`` otherwise.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from analyzer_node.bag import BagError, RawScan, read_config, scan_raw
from analyzer_node.metrics import block_metrics
from planar_quad_common import cdr, fleet_cdr, protocol
from planar_quad_common.protocol import bag_topic

STATE_TOPIC, APPLIED_TOPIC, RAW_TOPIC, EPISODE_TOPIC = (
    bag_topic(t) for t in (protocol.STATE, protocol.COMMAND, protocol.RAW_COMMAND, protocol.EPISODE)
)
FLEET_STATE, FLEET_APPLIED, FLEET_RAW = (
    bag_topic(t) for t in (protocol.FLEET_STATE, protocol.FLEET_COMMAND, protocol.FLEET_RAW_COMMAND)
)
FLEET_TOPICS = (FLEET_STATE, FLEET_APPLIED, FLEET_RAW)
#: Every topic the analysis reads from a bag.
READ_TOPICS = (STATE_TOPIC, APPLIED_TOPIC, RAW_TOPIC, EPISODE_TOPIC, *FLEET_TOPICS)
#: The fields that identify a run condition; episodes are grouped and paired by them.
RUN_FIELDS = (
    "scenario",
    "noise_kind",
    "noise_level",
    "beta",
    "suppressor_mode",
    "condition",
    "policy",
    "seed",
)


@dataclass
class Episode:
    """One complete episode of one run: arrays and the run's description."""

    run: dict[str, Any]
    episode: int
    status: str
    states: np.ndarray  # (n+1, 6)
    u_app: np.ndarray  # (n, 2)
    u_pi: np.ndarray | None  # (n, 2) when the raw command was recorded

    def metrics(self) -> dict[str, float]:
        """The paper's per-rollout metrics (:mod:`analyzer_node.metrics`)."""
        m = block_metrics(self.states[None], self.u_app[None], None if self.u_pi is None else self.u_pi[None])
        return {k: float(v[0]) for k, v in m.items()}


@dataclass
class Block:
    """Episodes of one run condition with equal length, as stacked arrays (a fleet batch's
    rollouts of one seed, or one single-vehicle episode)."""

    run: dict[str, Any]
    episodes: list[int]
    status: list[str]
    states: np.ndarray  # (E, n+1, 6)
    u_app: np.ndarray  # (E, n, 2)
    u_pi: np.ndarray | None  # (E, n, 2)

    def split(self) -> Iterator[Episode]:
        for i, e in enumerate(self.episodes):
            yield Episode(
                self.run,
                e,
                self.status[i],
                self.states[i],
                self.u_app[i],
                None if self.u_pi is None else self.u_pi[i],
            )


@dataclass
class BagScan:
    """What reading one bag gave: episodes are yielded; this keeps the bookkeeping."""

    path: str
    recovered: bool = False
    error: str = ""
    messages: int = 0
    incomplete_episodes: list[int] = field(default_factory=list)


def _condition(info: Any) -> str:
    if info.condition:
        return str(info.condition)
    return "white" if float(info.beta) == 1.0 else "filtered"


def _status_name(status: int) -> str:
    return "completed" if status == protocol.STATUS_COMPLETED else "aborted"


class _Started:
    """What a reader needs of a STARTED EpisodeInfo: which rollout began."""

    __slots__ = ("seed", "episode")
    status = protocol.STATUS_STARTED

    def __init__(self, seed: int, episode: int) -> None:
        self.seed, self.episode = seed, episode


def _prefix(table: dict[int, Any]) -> int:
    """Length of the run of steps 0, 1, 2, ... present in ``table``."""
    k = 0
    while k in table:
        k += 1
    return k


class _Steps:
    """Per-step values of one stream (states, applied or raw commands), first record wins:
    what the plant applied (later repeats are watchdog traffic)."""

    __slots__ = ("values",)

    def __init__(self) -> None:
        self.values: dict[int, Any] = {}

    def put(self, step: int, value: Any) -> None:
        self.values.setdefault(step, value)

    def prefix(self) -> int:
        return _prefix(self.values)

    def stack(self, n: int) -> np.ndarray:
        """Steps 0..n-1 as one array (the caller checked :meth:`prefix`)."""
        return np.array([self.values[k] for k in range(n)])


class _EpisodeBuffer:
    """The records of one single-vehicle episode until it is complete."""

    __slots__ = ("states", "applied", "raw", "start", "end")

    def __init__(self) -> None:
        self.states, self.applied, self.raw = _Steps(), _Steps(), _Steps()
        self.start: Any = None
        self.end: Any = None

    def block(self, episode: int, run_of: Any) -> Block | None:
        """The episode as a one-row Block, or None when it is incomplete."""
        if self.end is None:
            return None
        n = int(self.end.steps_completed)
        if self.states.prefix() < n + 1 or self.applied.prefix() < n:
            return None
        u_pi = self.raw.stack(n).reshape(1, n, 2) if n and self.raw.prefix() >= n else None
        return Block(
            run_of(self.end),
            [episode],
            [_status_name(self.end.status)],
            self.states.stack(n + 1)[None],
            self.applied.stack(n).reshape(1, n, 2),
            u_pi,
        )


class _BatchBuffer:
    """The records of one fleet batch until it is complete: every slot's rows per step."""

    __slots__ = ("slots", "streams", "_key")

    def __init__(self, rollouts: bytes) -> None:
        ids = np.frombuffer(rollouts, dtype="<u4")  # n, seeds..., n, episodes... (fleet_cdr.split_fleet_*)
        n = int(ids[0])
        self.slots = list(zip(ids[1 : 1 + n].tolist(), ids[2 + n :].tolist(), strict=True))
        self.streams = {"x": _Steps(), "app": _Steps(), "pi": _Steps()}
        self._key = rollouts

    def lists(self, rollouts: bytes) -> bool:
        """True when a message lists the same rollouts as the batch's first one (its serialized
        seed and episode arrays: equal exactly when the arrays are)."""
        return rollouts == self._key

    def _stack(self, key: str, width: int) -> tuple[np.ndarray, int]:
        """Steps 0..n-1 of a stream as ``(slots, n, width)``, n the complete prefix."""
        s = self.streams[key]
        n = s.prefix()
        if not n:
            return np.zeros((len(self.slots), 0, width)), 0
        return np.stack([s.values[k] for k in range(n)], axis=1), n

    def blocks(
        self, infos: dict[tuple[int, int], Any], run_of: Any, incomplete: list[int]
    ) -> Iterator[Block]:
        """The batch's complete rollouts, one Block per (run condition, length, status)."""
        big_x, px = self._stack("x", 6)
        big_a, pa = self._stack("app", 2)
        big_p, pp = self._stack("pi", 2)
        groups: dict[tuple, list[int]] = defaultdict(list)
        runs: dict[tuple, dict[str, Any]] = {}
        for i, slot in enumerate(self.slots):
            info = infos.pop(slot, None)
            n = int(info.steps_completed) if info is not None else -1
            if n < 0 or px < n + 1 or pa < n:
                incomplete.append(slot[1])
                continue
            run = run_of(info)
            key = (*(run[f] for f in RUN_FIELDS), n, int(info.status), pp > 0 and pp >= n and n > 0)
            runs[key] = run
            groups[key].append(i)
        for key, idx in groups.items():
            n, status, has_pi = key[-3], key[-2], key[-1]
            yield Block(
                runs[key],
                [self.slots[i][1] for i in idx],
                [_status_name(status)] * len(idx),
                big_x[idx, : n + 1],
                big_a[idx, :n],
                big_p[idx, :n] if has_pi else None,
            )


class _Assembler:
    """Feeds a bag's records, in file order, into episode and batch buffers and hands out
    each as soon as it is complete."""

    def __init__(self, path: Path, scan: BagScan, policy: str) -> None:
        self.path, self.scan, self.policy = path, scan, policy
        self.episodes: dict[int, _EpisodeBuffer] = defaultdict(_EpisodeBuffer)
        self.finished: set[int] = set()  # single-vehicle episodes already yielded or reported incomplete
        self.infos: dict[tuple[int, int], Any] = {}  # fleet: (seed, episode) -> ended EpisodeInfo
        self.batches: dict[int, _BatchBuffer] = {}
        self.newest = -1
        self.fleet_seen = self.vehicle_seen = False

    def run_of(self, info: Any) -> dict[str, Any]:
        return {
            "scenario": info.scenario,
            "noise_kind": info.noise_kind,
            "noise_level": float(info.noise_level),
            "beta": float(info.beta),
            "suppressor_mode": info.suppressor_mode,
            "condition": _condition(info),
            "policy": self.policy,
            "seed": int(info.seed),
            "horizon": int(info.horizon),
            "bag": str(self.path),
        }

    def _finish(self, e: int) -> Block | None:
        buf = self.episodes.pop(e)
        self.finished.add(e)
        blk = buf.block(e, self.run_of)
        if blk is None:
            self.scan.incomplete_episodes.append(e)
        return blk

    def _finish_older(self, newest: int) -> Iterator[Block]:
        for old in [o for o in self.episodes if o < newest - 1]:  # two episodes back are complete
            blk = self._finish(old)
            if blk is not None:
                yield blk

    def episode_record(self, raw: bytes) -> None:
        """A serialized EpisodeInfo: decoded in full when it ends a rollout; for a start only
        its ids, and not at all in a fleet recording (the batches list their own rollouts)."""
        if cdr.episode_info_status(raw) != protocol.STATUS_STARTED:
            self.episode_info(cdr.decode_episode_info(raw))
        elif not self.fleet_seen or self.vehicle_seen:
            self.episode_info(_Started(*cdr.decode_episode_ids(raw)))

    def episode_info(self, info: Any) -> None:
        e = int(info.episode)
        if info.status != protocol.STATUS_STARTED:
            self.infos[(int(info.seed), e)] = info
        if e not in self.finished:  # a late record of a finished episode must not open it again
            if info.status == protocol.STATUS_STARTED:
                self.episodes[e].start = info
            else:
                self.episodes[e].end = info

    def vehicle(self, topic: str, raw: bytes) -> Iterator[Block]:
        self.vehicle_seen = True
        if topic == STATE_TOPIC:
            e, k, _, x = cdr.decode_state_tuple(raw)
        else:
            e, k, x = cdr.decode_command_tuple(raw)
        if e == protocol.HANDSHAKE_EPISODE or e in self.finished:
            return
        buf = self.episodes[e]
        (buf.states if topic == STATE_TOPIC else buf.applied if topic == APPLIED_TOPIC else buf.raw).put(k, x)
        if e > self.newest:
            self.newest = e
            yield from self._finish_older(e)

    def fleet(self, topic: str, raw: bytes) -> Iterator[Block]:
        self.fleet_seen = True
        if topic == FLEET_STATE:
            batch, k, rollouts, vals = fleet_cdr.split_fleet_state(raw)
            key = "x"
        else:
            batch, k, rollouts, vals = fleet_cdr.split_fleet_command(raw)
            key = "app" if topic == FLEET_APPLIED else "pi"
        if batch == protocol.HANDSHAKE_BATCH:
            return
        if batch not in self.batches:
            for old in [o for o in self.batches if o < batch - 1]:  # two batches back are complete
                yield from self.batches.pop(old).blocks(
                    self.infos, self.run_of, self.scan.incomplete_episodes
                )
            self.batches[batch] = _BatchBuffer(rollouts)
        buf = self.batches[batch]
        if not buf.lists(rollouts):
            self.scan.error = (
                f"batch {batch} step {k} on {key} lists other rollouts than the batch's first message"
            )
            return
        buf.streams[key].put(k, vals)

    def flush(self) -> Iterator[Block]:
        """Whatever is still held at the end of the bag."""
        for batch in sorted(self.batches):
            yield from self.batches.pop(batch).blocks(self.infos, self.run_of, self.scan.incomplete_episodes)
        for old in sorted(self.episodes):
            buf = self.episodes[old]
            if self.fleet_seen and not (buf.states.values or buf.applied.values):
                continue  # the episode info of a fleet rollout: read above
            blk = self._finish(old)
            if blk is not None:
                yield blk


def _raw_messages(bag: Path, scan: BagScan) -> Iterator[tuple[str, bytes]]:
    """``(topic, raw)`` of the graph's topics straight from the MCAP stream, in file order,
    which is the recorder's receive order. A bag without metadata.yaml, or whose stream ends
    early, is read up to the damage and marked ``recovered``."""
    wanted = set(READ_TOPICS)
    if not (bag / "metadata.yaml").exists():
        scan.recovered = True
    raw_scan = RawScan()
    for topic, _msgtype, _msgdef, _, raw in scan_raw(bag, raw_scan):
        if topic not in wanted:
            continue
        scan.messages += 1
        yield topic, raw
    if not raw_scan.complete:
        scan.recovered = True
        scan.error = (scan.error + "; " if scan.error else "") + raw_scan.error


def _policy_of(path: Path, scan: BagScan) -> str:
    """The policy the run's stored configuration names (``lqr`` when it says none)."""
    config = {}
    if (path / "metadata.yaml").exists():
        try:
            config = read_config(path)
        except (BagError, ValueError) as exc:
            scan.error = f"metadata unreadable: {exc}"
    spec = config.get("spec")
    params = spec.get("policy_params") if isinstance(spec, dict) else None
    policy = params.get("policy") if isinstance(params, dict) else None
    return str(policy) if policy else "lqr"


def iter_blocks(bag: str | Path, scan: BagScan | None = None) -> Iterator[Block]:
    """Complete episodes of one bag in order as :class:`Block` s, streamed: at most a few
    episodes, or a few fleet batches, are held. Single-vehicle and fleet recordings are read."""
    path = Path(bag)
    scan = scan if scan is not None else BagScan(str(path))
    if not path.exists():
        raise BagError(f"bag {str(path)!r} does not exist")
    asm = _Assembler(path, scan, _policy_of(path, scan))
    for topic, raw in _raw_messages(path, scan):
        if topic == EPISODE_TOPIC:
            asm.episode_record(raw)
        elif topic in FLEET_TOPICS:
            yield from asm.fleet(topic, raw)
        else:
            yield from asm.vehicle(topic, raw)
    yield from asm.flush()


def iter_episodes(bag: str | Path, scan: BagScan | None = None) -> Iterator[Episode]:
    """Complete episodes of one bag in order, one :class:`Episode` each (see :func:`iter_blocks`)."""
    for block in iter_blocks(bag, scan):
        yield from block.split()
