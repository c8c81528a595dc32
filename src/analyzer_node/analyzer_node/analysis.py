"""Offline analysis of recorded runs, no rclpy: per-episode metrics, aggregates with bootstrap
CIs, paired white-vs-filtered reductions, linearised structure, Koopman/ALE surrogate.

Bags are streamed: an episode's records are held only until the episode is complete, then
reduced to a few numbers, so memory does not grow with the number of bags or episodes.

Conditions. A run's condition comes from its EpisodeInfo: ``condition`` when set (``white``
or ``filtered``), else ``white`` for beta = 1 and ``filtered`` otherwise. Reductions pair each
filtered episode with the white episode of the same (scenario, noise kind, noise level, seed,
policy, episode); both pooled and per-episode forms are reported (see :func:`reductions`).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from analyzer_node import metrics
from analyzer_node.bag_io import BagError, RawScan, read_config, read_metadata, scan_raw
from analyzer_node.cdr import (
    decode_command_tuple,
    decode_episode_ids,
    decode_episode_info,
    decode_fleet_command,
    decode_fleet_state,
    decode_state_tuple,
    episode_info_status,
)
from analyzer_node.records import HANDSHAKE_EPISODE
from analyzer_node.structure import lyapunov_covariance, peak_gain, spectral_radius

STATE_TOPIC, APPLIED_TOPIC, RAW_TOPIC, EPISODE_TOPIC = "/quad/state", "/quad/cmd", "/quad/cmd_raw", "/quad/episode"
FLEET_STATE, FLEET_APPLIED, FLEET_RAW = "/quad/fleet/state", "/quad/fleet/cmd", "/quad/fleet/cmd_raw"
FLEET_TOPICS = (FLEET_STATE, FLEET_APPLIED, FLEET_RAW)
HANDSHAKE_BATCH = 2**32 - 1
METRICS = ("trace_sigma_x", "peak_state_norm", "action_var", "perturbation_var")
RUN_FIELDS = ("scenario", "noise_kind", "noise_level", "beta", "suppressor_mode", "condition", "policy", "seed")


def block_metrics(states: np.ndarray, u_app: np.ndarray, u_pi: np.ndarray | None) -> dict[str, np.ndarray]:
    """The paper's per-rollout metrics (``analyzer_node.metrics``) for ``E`` rollouts of equal
    length at once: states ``(E, n+1, 6)``, commands ``(E, n, 2)``; each value is ``(E,)``."""
    out = {
        "trace_sigma_x": metrics.trace_state_covariance(states),
        "peak_state_norm": metrics.peak_state_norm(states),
        "action_var": metrics.action_variance(u_app),
        "perturbation_var": np.full(len(states), np.nan),
    }
    if u_pi is not None and u_pi.shape == u_app.shape:
        out["perturbation_var"] = metrics.action_variance(u_app - u_pi)
    return out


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
        """The paper's per-rollout metrics (``analyzer_node.metrics``)."""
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
            yield Episode(self.run, e, self.status[i], self.states[i], self.u_app[i],
                          None if self.u_pi is None else self.u_pi[i])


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


class _Started:
    """What a reader needs of a STARTED EpisodeInfo: which rollout began."""

    __slots__ = ("seed", "episode")
    status = 0

    def __init__(self, seed: int, episode: int) -> None:
        self.seed, self.episode = seed, episode


def _raw_messages(bag: Path, scan: BagScan) -> Iterator[tuple[str, bytes, Any]]:
    """``(topic, raw, episode_info_or_None)`` straight from the MCAP stream (``bag_io.scan_raw``,
    the mcap library's reader: 2.4x rosbags' raw reader on the CI-3 bags), in file order, which
    is the recorder's receive order. A bag without metadata.yaml, or whose stream ends early, is
    read up to the damage and marked ``recovered``. No type store: the graph's messages are
    decoded by :mod:`analyzer_node.cdr`."""
    wanted = {STATE_TOPIC, APPLIED_TOPIC, RAW_TOPIC, EPISODE_TOPIC, *FLEET_TOPICS}
    if not (bag / "metadata.yaml").exists():
        scan.recovered = True
    raw_scan = RawScan()
    for topic, _msgtype, _msgdef, _, raw in scan_raw(bag, raw_scan):
        if topic not in wanted:
            continue
        scan.messages += 1
        if topic != EPISODE_TOPIC:
            yield topic, raw, None
        elif episode_info_status(raw) == 0:
            yield topic, raw, _Started(*decode_episode_ids(raw))
        else:
            yield topic, raw, decode_episode_info(raw)
    if not raw_scan.complete:
        scan.recovered = True
        scan.error = (scan.error + "; " if scan.error else "") + raw_scan.error


def _run_dict(info: Any, policy: str, path: Path) -> dict[str, Any]:
    return {"scenario": info.scenario, "noise_kind": info.noise_kind, "noise_level": float(info.noise_level),
            "beta": float(info.beta), "suppressor_mode": info.suppressor_mode, "condition": _condition(info),
            "policy": policy, "seed": int(info.seed), "horizon": int(info.horizon), "bag": str(path)}


def _prefix(table: dict[int, Any]) -> int:
    """Length of the run of steps 0, 1, 2, ... present in ``table``."""
    k = 0
    while k in table:
        k += 1
    return k


def iter_blocks(bag: str | Path, scan: BagScan | None = None) -> Iterator[Block]:
    """Complete episodes of one bag in order as :class:`Block` s, streamed: at most a few
    episodes, or a few fleet batches, are held. Single-vehicle and fleet recordings are read."""
    path = Path(bag)
    scan = scan if scan is not None else BagScan(str(path))
    if not path.exists():
        raise BagError(f"bag {str(path)!r} does not exist")
    config = {}
    if (path / "metadata.yaml").exists():
        try:
            config = read_config(path)
        except (BagError, ValueError) as exc:
            scan.error = f"metadata unreadable: {exc}"
    policy = ((config.get("spec") or {}).get("policy_params") or {}).get("policy", "lqr")
    buf: dict[int, dict[str, Any]] = defaultdict(lambda: {"x": {}, "app": {}, "pi": {}, "end": None, "start": None})
    infos: dict[tuple[int, int], Any] = {}  # fleet: (seed, episode) -> ended EpisodeInfo
    fbuf: dict[int, dict[str, Any]] = {}  # fleet: batch -> {"slots", "x", "app", "pi"}

    finished: set[int] = set()  # single-vehicle episodes already yielded or reported incomplete

    def finish(e: int) -> Block | None:
        b = buf.pop(e)
        finished.add(e)
        info = b["end"] or b["start"]
        if info is None or b["end"] is None:
            scan.incomplete_episodes.append(e)
            return None
        n = int(b["end"].steps_completed)
        if _prefix(b["x"]) < n + 1 or _prefix(b["app"]) < n:
            scan.incomplete_episodes.append(e)
            return None
        u_pi = np.array([b["pi"][k] for k in range(n)]).reshape(1, n, 2) if _prefix(b["pi"]) >= n and n else None
        return Block(_run_dict(info, policy, path), [e], ["completed" if info.status == 1 else "aborted"],
                     np.array([b["x"][k] for k in range(n + 1)])[None],
                     np.array([b["app"][k] for k in range(n)]).reshape(1, n, 2), u_pi)

    def finish_batch(batch: int) -> Iterator[Block]:
        b = fbuf.pop(batch)
        xs, app, pi = b["x"], b["app"], b["pi"]
        px, pa, pp = _prefix(xs), _prefix(app), _prefix(pi)
        n_slots = len(b["slots"])
        big_x = np.stack([xs[k] for k in range(px)], axis=1) if px else np.zeros((n_slots, 0, 6))
        big_a = np.stack([app[k] for k in range(pa)], axis=1) if pa else np.zeros((n_slots, 0, 2))
        big_p = np.stack([pi[k] for k in range(pp)], axis=1) if pp else None
        groups: dict[tuple, list[int]] = defaultdict(list)
        runs: dict[tuple, dict[str, Any]] = {}
        for i, (seed, e) in enumerate(b["slots"]):
            info = infos.pop((seed, e), None)
            n = int(info.steps_completed) if info is not None else -1
            if n < 0 or px < n + 1 or pa < n:
                scan.incomplete_episodes.append(e)
                continue
            run = _run_dict(info, policy, path)
            key = (*(run[f] for f in RUN_FIELDS), n, int(info.status), big_p is not None and pp >= n and n > 0)
            runs[key] = run
            groups[key].append(i)
        for key, idx in groups.items():
            n, status, has_pi = key[-3], key[-2], key[-1]
            eps = [b["slots"][i][1] for i in idx]
            yield Block(runs[key], eps, ["completed" if status == 1 else "aborted"] * len(idx),
                        big_x[idx, : n + 1], big_a[idx, :n], big_p[idx, :n] if has_pi else None)

    def fleet_put(batch: int, step: int, seed: np.ndarray, episode: np.ndarray, key: str, values: np.ndarray):
        if batch not in fbuf:
            for old in [o for o in fbuf if o < batch - 1]:  # two batches back are complete
                yield from finish_batch(old)
            fbuf[batch] = {"slots": list(zip(seed.tolist(), episode.tolist(), strict=True)), "x": {}, "app": {},
                           "pi": {}, "seed": seed, "episode": episode}
        b = fbuf[batch]
        if not (np.array_equal(seed, b["seed"]) and np.array_equal(episode, b["episode"])):
            scan.error = f"batch {batch} step {step} on {key} lists other rollouts than the batch's first message"
            return
        b[key].setdefault(step, values)  # first wins: what the simulator applied (later repeats are watchdog traffic)

    newest = -1
    fleet_seen = False
    for topic, raw, info in _raw_messages(path, scan):
        if topic == EPISODE_TOPIC:
            e = int(info.episode)
            if info.status != 0:
                infos[(int(info.seed), e)] = info
            if e not in finished:  # a late record of a finished episode must not open it again
                buf[e]["start" if info.status == 0 else "end"] = info
            continue
        if topic in FLEET_TOPICS:
            fleet_seen = True
            if topic == FLEET_STATE:
                batch, k, _, seed, episode, _, x = decode_fleet_state(raw)
                key, vals = "x", x
            else:
                batch, k, seed, episode, vals = decode_fleet_command(raw)
                key = "app" if topic == FLEET_APPLIED else "pi"
            if batch != HANDSHAKE_BATCH:
                yield from fleet_put(batch, k, seed, episode, key, vals)
            continue
        if topic == STATE_TOPIC:
            e, k, _, x = decode_state_tuple(raw)
            if e == HANDSHAKE_EPISODE or e in finished:
                continue
            buf[e]["x"].setdefault(k, x)
        else:
            e, k, u = decode_command_tuple(raw)
            if e == HANDSHAKE_EPISODE or e in finished:
                continue
            buf[e]["app" if topic == APPLIED_TOPIC else "pi"].setdefault(k, u)  # first wins, as the plant
        if e > newest:
            newest = e
            for old in [o for o in buf if o < newest - 1]:  # two episodes back are complete
                blk = finish(old)
                if blk is not None:
                    yield blk
    for batch in sorted(fbuf):
        yield from finish_batch(batch)
    for old in sorted(buf):
        if fleet_seen and not (buf[old]["x"] or buf[old]["app"]):
            continue  # the episode info of a fleet rollout: read above
        blk = finish(old)
        if blk is not None:
            yield blk


def iter_episodes(bag: str | Path, scan: BagScan | None = None) -> Iterator[Episode]:
    """Complete episodes of one bag in order, one :class:`Episode` each (see :func:`iter_blocks`)."""
    for block in iter_blocks(bag, scan):
        yield from block.split()


def bootstrap_ci(values: np.ndarray, n_boot: int = 2000, seed: int = 0, level: float = 0.95) -> tuple[float, float]:
    """Percentile bootstrap CI of the mean (seeded, so reports are reproducible)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan"), float("nan")
    if v.size == 1:
        return float(v[0]), float(v[0])
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, v.size, size=(n_boot, v.size))].mean(axis=1)
    a = (1 - level) / 2
    lo, hi = np.quantile(means, [a, 1 - a])
    return float(lo), float(hi)


def bootstrap_cis(rows: dict[str, np.ndarray], n_boot: int = 2000, seed: int = 0,
                  level: float = 0.95) -> dict[str, tuple[float, float]]:
    """:func:`bootstrap_ci` of several metrics over the same episodes: rows without NaN share
    one resampling (the same indices the single call draws, so the same result), the others
    are done one by one."""
    out: dict[str, tuple[float, float]] = {}
    full = {k: np.asarray(v, dtype=float) for k, v in rows.items()}
    same = [k for k, v in full.items() if v.size > 1 and np.all(np.isfinite(v))]
    if same:
        n = full[same[0]].size
        same = [k for k in same if full[k].size == n]
        idx = np.random.default_rng(seed).integers(0, n, size=(n_boot, n))
        a = (1 - level) / 2
        for k in same:
            lo, hi = np.quantile(full[k][idx].mean(axis=1), [a, 1 - a])
            out[k] = (float(lo), float(hi))
    for k, v in full.items():
        if k not in out:
            out[k] = bootstrap_ci(v, n_boot, seed, level)
    return out


class KoopmanAccumulator:
    """Streaming least squares for the linear surrogate ``x_{t+1} = K x_t + r_t`` (DMD with the
    state as observables): accumulates ``sum x x'``, ``sum y x'``, ``sum y y'``."""

    def __init__(self, n: int = 6) -> None:
        self.sxx = np.zeros((n, n))
        self.syx = np.zeros((n, n))
        self.syy = np.zeros((n, n))
        self.count = 0

    def add(self, states: np.ndarray) -> None:
        """One rollout's transitions, states ``(n+1, 6)``."""
        self.add_many(states[None])

    def add_many(self, states: np.ndarray) -> None:
        """The transitions of ``E`` rollouts of equal length, states ``(E, n+1, 6)``."""
        d = states.shape[-1]
        x, y = states[:, :-1].reshape(-1, d), states[:, 1:].reshape(-1, d)
        self.sxx += x.T @ x
        self.syx += y.T @ x
        self.syy += y.T @ y
        self.count += len(x)

    def fit(self) -> dict[str, Any]:
        if self.count < self.sxx.shape[0] + 1:
            return {"error": f"{self.count} transitions are too few to fit a {self.sxx.shape[0]}-state surrogate"}
        k = self.syx @ np.linalg.pinv(self.sxx)
        res = (self.syy - k @ self.syx.T - self.syx @ k.T + k @ self.sxx @ k.T) / self.count
        res = 0.5 * (res + res.T)
        out: dict[str, Any] = {"transitions": self.count, "K": k.tolist(), "eigenvalues":
                               [[float(z.real), float(z.imag)] for z in np.linalg.eigvals(k)],
                               "rho": spectral_radius(k), "residual_cov_trace": float(np.trace(res))}
        if out["rho"] < 1:
            out["g_peak"] = peak_gain(k).value
            out["lyapunov_trace"] = float(np.trace(lyapunov_covariance(k, np.eye(k.shape[0]), res)))
        u, s, vt = np.linalg.svd(k)
        kp = u @ np.diag(np.minimum(s, 0.999)) @ vt  # projected: nearest matrix with ||K_p||_2 <= 0.999
        out["projected"] = {"max_singular_value_before": float(s[0]), "rho": spectral_radius(kp),
                            "norm": float(np.linalg.norm(kp, 2)),
                            "lyapunov_trace": float(np.trace(lyapunov_covariance(kp, np.eye(k.shape[0]), res)))}
        return out


def _run_key(run: dict[str, Any]) -> tuple:
    return tuple(run[f] for f in RUN_FIELDS)


def analyze(bags: Iterable[str | Path], n_boot: int = 2000, seed: int = 0) -> dict[str, Any]:
    """Stream every bag and return the report's data (see report.py for the schema)."""
    per_group: dict[tuple, dict[str, Any]] = {}
    scans: list[dict[str, Any]] = []
    for bag in bags:
        scan = BagScan(str(bag))
        n_ep = 0
        try:
            for blk in iter_blocks(bag, scan):
                n_ep += len(blk.episodes)
                g = per_group.setdefault(_run_key(blk.run), {"run": {f: blk.run[f] for f in RUN_FIELDS},
                                                             "episodes": {}, "aborted": [], "bags": set(),
                                                             "koopman": KoopmanAccumulator(),
                                                             "horizon": blk.run["horizon"]})
                g["bags"].add(str(bag))
                if blk.status[0] != "completed":
                    g["aborted"].extend(blk.episodes)
                    continue
                m = block_metrics(blk.states, blk.u_app, blk.u_pi)
                for i, e in enumerate(blk.episodes):
                    g["episodes"][e] = {k: float(v[i]) for k, v in m.items()}
                g["koopman"].add_many(blk.states)
        except BagError as exc:
            scan.error = str(exc)
        scans.append({"bag": scan.path, "episodes": n_ep, "messages": scan.messages, "recovered": scan.recovered,
                      "error": scan.error, "incomplete_episodes": scan.incomplete_episodes})
    groups = []
    for _, g in sorted(per_group.items(), key=lambda kv: tuple(str(v) for v in kv[0])):
        eps = g["episodes"]
        vals = {m: np.array([eps[e][m] for e in sorted(eps)]) for m in METRICS}
        stats = {}
        cis = bootstrap_cis(vals, n_boot, seed)
        for m, v in vals.items():
            stats[m] = {"mean": float(np.nanmean(v)) if np.isfinite(v).any() else float("nan"), "ci95": list(cis[m])}
        groups.append({**g["run"], "n_episodes": len(eps), "aborted_episodes": sorted(g["aborted"]),
                       "horizon": g["horizon"], "bags": sorted(g["bags"]), "metrics": stats,
                       "koopman": g["koopman"].fit(), "_per_episode": eps})
    return {"bags": scans, "groups": groups, "reductions": reductions(groups, n_boot, seed)}


def reductions(groups: list[dict[str, Any]], n_boot: int = 2000, seed: int = 0) -> list[dict[str, Any]]:
    """White vs filtered, paired by (scenario, noise kind, noise level, seed, policy, episode).

    ``pooled_pct`` = 100 (mean_white - mean_filtered) / mean_white over the paired episodes
    (each episode has the same number of steps, so this pools over rollouts and steps);
    ``per_episode_pct`` = mean over episodes of the per-episode reduction, with a bootstrap CI.
    """
    def pair_key(g: dict) -> tuple:
        return (g["scenario"], g["noise_kind"], g["noise_level"], g["seed"], g["policy"])

    whites = {pair_key(g): g for g in groups if g["condition"] == "white"}
    out = []
    for f in groups:
        if f["condition"] == "white" or pair_key(f) not in whites:
            continue
        w = whites[pair_key(f)]
        common = sorted(set(w["_per_episode"]) & set(f["_per_episode"]))
        row = {"scenario": f["scenario"], "noise_kind": f["noise_kind"], "noise_level": f["noise_level"],
               "seed": f["seed"], "policy": f["policy"], "beta": f["beta"], "suppressor_mode": f["suppressor_mode"],
               "paired_episodes": len(common), "metrics": {}}
        pers = {}
        for m in METRICS:
            wv = np.array([w["_per_episode"][e][m] for e in common])
            fv = np.array([f["_per_episode"][e][m] for e in common])
            if not len(common) or not np.all(np.isfinite(wv)) or not np.all(np.isfinite(fv)):
                continue
            pooled = float(metrics.reduction_pct(wv.mean(), fv.mean())) if wv.mean() != 0 else 0.0
            with np.errstate(divide="ignore", invalid="ignore"):
                per = np.where(wv != 0, metrics.reduction_pct(wv, fv), 0.0)
            pers[m] = per
            row["metrics"][m] = {"white_mean": float(wv.mean()), "filtered_mean": float(fv.mean()),
                                 "pooled_pct": pooled, "per_episode_pct": float(per.mean())}
        for m, ci in bootstrap_cis(pers, n_boot, seed).items():
            row["metrics"][m]["per_episode_ci95"] = list(ci)
        out.append(row)
    return out


def bag_summary(bag: str | Path) -> dict[str, Any]:
    """metadata.yaml essentials of a whole bag (message counts per topic)."""
    meta = read_metadata(bag)
    return {"message_count": meta.get("message_count"),
            "topics": {t["topic_metadata"]["name"]: t["message_count"] for t in meta.get("topics_with_message_count", [])}}
