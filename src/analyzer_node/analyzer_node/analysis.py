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
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from analyzer_node import metrics
from analyzer_node.bag_io import BagError, RawScan, read_config, read_metadata, scan_raw
from analyzer_node.cdr import decode_command_tuple, decode_fleet_command, decode_fleet_state, decode_state_tuple
from analyzer_node.records import HANDSHAKE_EPISODE
from analyzer_node.structure import lyapunov_covariance, peak_gain, spectral_radius

STATE_TOPIC, APPLIED_TOPIC, RAW_TOPIC, EPISODE_TOPIC = "/quad/state", "/quad/cmd", "/quad/cmd_raw", "/quad/episode"
FLEET_STATE, FLEET_APPLIED, FLEET_RAW = "/quad/fleet/state", "/quad/fleet/cmd", "/quad/fleet/cmd_raw"
FLEET_TOPICS = (FLEET_STATE, FLEET_APPLIED, FLEET_RAW)
HANDSHAKE_BATCH = 2**32 - 1
METRICS = ("trace_sigma_x", "peak_state_norm", "action_var", "perturbation_var")
RUN_FIELDS = ("scenario", "noise_kind", "noise_level", "beta", "suppressor_mode", "condition", "policy", "seed")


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
        s = self.states[None]
        out = {
            "trace_sigma_x": float(metrics.trace_state_covariance(s)[0]),
            "peak_state_norm": float(metrics.peak_state_norm(s)[0]),
            "action_var": float(metrics.action_variance(self.u_app[None])[0]),
            "perturbation_var": float("nan"),
        }
        if self.u_pi is not None and self.u_pi.shape == self.u_app.shape:
            out["perturbation_var"] = float(metrics.action_variance((self.u_app - self.u_pi)[None])[0])
        return out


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


def _raw_messages(bag: Path, scan: BagScan) -> Iterator[tuple[str, bytes, Any]]:
    """``(topic, raw, episode_info_or_None)``: rosbags when the bag is whole, else the MCAP
    stream up to the damage (marked ``recovered``)."""
    wanted = {STATE_TOPIC, APPLIED_TOPIC, RAW_TOPIC, EPISODE_TOPIC, *FLEET_TOPICS}
    if (bag / "metadata.yaml").exists():
        try:
            reader = AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_KILTED))
            reader.open()
        except Exception as exc:  # damaged bag: fall back to the raw stream below
            scan.error = f"rosbags could not open the bag ({exc}); read the MCAP stream instead"
        else:
            try:
                conns = [c for c in reader.connections if c.topic in wanted]
                for conn, _, raw in reader.messages(connections=conns):
                    scan.messages += 1
                    info = reader.deserialize(raw, conn.msgtype) if conn.topic == EPISODE_TOPIC else None
                    yield conn.topic, raw, info
                return
            except Exception as exc:
                scan.error = f"reading stopped after {scan.messages} messages: {exc}"
                scan.recovered = True
                return
            finally:
                reader.close()
    scan.recovered = True
    store = get_typestore(Stores.ROS2_KILTED)
    raw_scan = RawScan()
    for topic, msgtype, msgdef, _, raw in scan_raw(bag, raw_scan):
        if topic not in wanted:
            continue
        scan.messages += 1
        info = None
        if topic == EPISODE_TOPIC:
            if msgtype not in store.types:
                store.register(get_types_from_msg(msgdef, msgtype))
            info = store.deserialize_cdr(raw, msgtype)
        yield topic, raw, info
    if not raw_scan.complete:
        scan.error = (scan.error + "; " if scan.error else "") + raw_scan.error


def _run_dict(info: Any, policy: str, path: Path) -> dict[str, Any]:
    return {"scenario": info.scenario, "noise_kind": info.noise_kind, "noise_level": float(info.noise_level),
            "beta": float(info.beta), "suppressor_mode": info.suppressor_mode, "condition": _condition(info),
            "policy": policy, "seed": int(info.seed), "horizon": int(info.horizon), "bag": str(path)}


def iter_episodes(bag: str | Path, scan: BagScan | None = None) -> Iterator[Episode]:
    """Complete episodes of one bag in order, streamed (at most a few episodes, or a few fleet
    batches, in memory). Single-vehicle and fleet recordings are both read."""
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

    def finish(e: int) -> Episode | None:
        b = buf.pop(e)
        info = b["end"] or b["start"]
        if info is None or b["end"] is None:
            scan.incomplete_episodes.append(e)
            return None
        n = int(b["end"].steps_completed)
        if any(k not in b["x"] for k in range(n + 1)) or any(k not in b["app"] for k in range(n)):
            scan.incomplete_episodes.append(e)
            return None
        u_pi = np.array([b["pi"][k] for k in range(n)]).reshape(n, 2) if len(b["pi"]) >= n and n else None
        return Episode(_run_dict(info, policy, path), e, "completed" if info.status == 1 else "aborted",
                       np.array([b["x"][k] for k in range(n + 1)]),
                       np.array([b["app"][k] for k in range(n)]).reshape(n, 2), u_pi)

    def finish_batch(batch: int) -> Iterator[Episode]:
        b = fbuf.pop(batch)
        xs, app, pi = b["x"], b["app"], b["pi"]
        for i, (seed, e) in enumerate(b["slots"]):
            info = infos.pop((seed, e), None)
            n = int(info.steps_completed) if info is not None else -1
            if n < 0 or any(k not in xs for k in range(n + 1)) or any(k not in app for k in range(n)):
                scan.incomplete_episodes.append(e)
                continue
            u_pi = np.array([pi[k][i] for k in range(n)]).reshape(n, 2) if all(k in pi for k in range(n)) and n else None
            yield Episode(_run_dict(info, policy, path), e, "completed" if info.status == 1 else "aborted",
                          np.array([xs[k][i] for k in range(n + 1)]),
                          np.array([app[k][i] for k in range(n)]).reshape(n, 2), u_pi)

    def fleet_put(batch: int, step: int, seed: np.ndarray, episode: np.ndarray, key: str, values: np.ndarray):
        slots = list(zip(seed.tolist(), episode.tolist(), strict=True))
        if batch not in fbuf:
            for old in [o for o in fbuf if o < batch - 1]:  # two batches back are complete
                yield from finish_batch(old)
            fbuf[batch] = {"slots": slots, "x": {}, "app": {}, "pi": {}}
        b = fbuf[batch]
        if slots != b["slots"]:
            scan.error = f"batch {batch} step {step} on {key} lists other rollouts than the batch's first message"
            return
        b[key].setdefault(step, values)  # first wins: what the simulator applied (later repeats are watchdog traffic)

    newest = -1
    fleet_seen = False
    for topic, raw, info in _raw_messages(path, scan):
        if topic == EPISODE_TOPIC:
            e = int(info.episode)
            buf[e]["start" if info.status == 0 else "end"] = info
            if info.status != 0:
                infos[(int(info.seed), e)] = info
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
            if e == HANDSHAKE_EPISODE:
                continue
            buf[e]["x"].setdefault(k, x)
        else:
            e, k, u = decode_command_tuple(raw)
            if e == HANDSHAKE_EPISODE:
                continue
            buf[e]["app" if topic == APPLIED_TOPIC else "pi"].setdefault(k, u)  # first wins, as the plant
        if e > newest:
            newest = e
            for old in [o for o in buf if o < newest - 1]:  # two episodes back are complete
                ep = finish(old)
                if ep is not None:
                    yield ep
    for batch in sorted(fbuf):
        yield from finish_batch(batch)
    for old in sorted(buf):
        if fleet_seen and not (buf[old]["x"] or buf[old]["app"]):
            continue  # the episode info of a fleet rollout: read above
        ep = finish(old)
        if ep is not None:
            yield ep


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
    return float(np.quantile(means, a)), float(np.quantile(means, 1 - a))


class KoopmanAccumulator:
    """Streaming least squares for the linear surrogate ``x_{t+1} = K x_t + r_t`` (DMD with the
    state as observables): accumulates ``sum x x'``, ``sum y x'``, ``sum y y'``."""

    def __init__(self, n: int = 6) -> None:
        self.sxx = np.zeros((n, n))
        self.syx = np.zeros((n, n))
        self.syy = np.zeros((n, n))
        self.count = 0

    def add(self, states: np.ndarray) -> None:
        x, y = states[:-1], states[1:]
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
            for ep in iter_episodes(bag, scan):
                n_ep += 1
                g = per_group.setdefault(_run_key(ep.run), {"run": {f: ep.run[f] for f in RUN_FIELDS},
                                                            "episodes": {}, "aborted": [], "bags": set(),
                                                            "koopman": KoopmanAccumulator(), "horizon": ep.run["horizon"]})
                g["bags"].add(str(bag))
                if ep.status != "completed":
                    g["aborted"].append(ep.episode)
                    continue
                g["episodes"][ep.episode] = ep.metrics()
                g["koopman"].add(ep.states)
        except BagError as exc:
            scan.error = str(exc)
        scans.append({"bag": scan.path, "episodes": n_ep, "messages": scan.messages, "recovered": scan.recovered,
                      "error": scan.error, "incomplete_episodes": scan.incomplete_episodes})
    groups = []
    for _, g in sorted(per_group.items(), key=lambda kv: tuple(str(v) for v in kv[0])):
        eps = g["episodes"]
        vals = {m: np.array([eps[e][m] for e in sorted(eps)]) for m in METRICS}
        stats = {}
        for m, v in vals.items():
            lo, hi = bootstrap_ci(v, n_boot, seed)
            stats[m] = {"mean": float(np.nanmean(v)) if np.isfinite(v).any() else float("nan"), "ci95": [lo, hi]}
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
        for m in METRICS:
            wv = np.array([w["_per_episode"][e][m] for e in common])
            fv = np.array([f["_per_episode"][e][m] for e in common])
            if not len(common) or not np.all(np.isfinite(wv)) or not np.all(np.isfinite(fv)):
                continue
            pooled = float(metrics.reduction_pct(wv.mean(), fv.mean())) if wv.mean() != 0 else 0.0
            with np.errstate(divide="ignore", invalid="ignore"):
                per = np.where(wv != 0, metrics.reduction_pct(wv, fv), 0.0)
            lo, hi = bootstrap_ci(per, n_boot, seed)
            row["metrics"][m] = {"white_mean": float(wv.mean()), "filtered_mean": float(fv.mean()),
                                 "pooled_pct": pooled, "per_episode_pct": float(per.mean()), "per_episode_ci95": [lo, hi]}
        out.append(row)
    return out


def bag_summary(bag: str | Path) -> dict[str, Any]:
    """metadata.yaml essentials of a whole bag (message counts per topic)."""
    meta = read_metadata(bag)
    return {"message_count": meta.get("message_count"),
            "topics": {t["topic_metadata"]["name"]: t["message_count"] for t in meta.get("topics_with_message_count", [])}}
