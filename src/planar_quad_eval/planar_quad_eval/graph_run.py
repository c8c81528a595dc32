"""One lockstep (or realtime) run of the node graph, started with ``ros2 run``. No rclpy.

Starts the recorder, the policy and the simulator as separate processes in a fresh
``ROS_DOMAIN_ID``, waits for the simulator to finish its episodes and the recorder to close
its bag, and always stops what it started. The suppressor joins the chain in later issues.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from analyzer_node.records import RunRecord, load_run
from planar_quad_common import protocol
from planar_quad_common.protocol import bag_topic
from planar_quad_eval.launcher import Graph, domain_lease, stop_all, wait_all


@dataclass
class GraphRunSpec:
    """What to run: scenario, seed, episodes x horizon, timing, and extra node parameters."""

    scenario: str = "nominal_hover"
    seed: int = 0
    n_episodes: int = 10
    horizon: int = 80
    timing_mode: str = "lockstep"
    cmd_timeout: float = 2.0
    sim_params: dict[str, Any] = field(default_factory=dict)
    policy_params: dict[str, Any] = field(default_factory=dict)
    #: Extra recorder parameters (e.g. ``metadata_version``).
    recorder_params: dict[str, Any] = field(default_factory=dict)
    #: Suppressor node parameters; None runs the policy straight into the plant.
    suppressor: dict[str, Any] | None = None
    condition: str = ""
    #: Fleet mode: rollouts per message (0 = one vehicle per message) and the run's seeds
    #: (every (seed, episode) is a rollout; None = [seed]).
    fleet_size: int = 0
    seeds: list[int] | None = None
    #: How many times a chain node (policy, suppressor) that dies mid-run is started again,
    #: so the run carries on with the next episode (0: it is not; the simulator then aborts
    #: the remaining episodes on its command timeout).
    respawn: int = 0
    #: Record ``/clock`` and the suppressor's status too (the analysis needs neither: stamps are
    #: in the states, u_pi and u_app are on the command topics). Off, the recorder takes 3
    #: messages per lockstep cycle instead of 5.
    record_all: bool = True

    @classmethod
    def fleet_run(
        cls, scenario: str, seeds: list[int], rollouts: int, horizon: int, **fields: Any
    ) -> GraphRunSpec:
        """A fleet run of every (seed, episode) of ``seeds`` x ``rollouts`` in one batch per
        message (the protocols' runs); ``fields``: the other spec fields."""
        return cls(
            scenario=scenario,
            seed=seeds[0],
            seeds=list(seeds),
            n_episodes=rollouts,
            horizon=horizon,
            fleet_size=len(seeds) * rollouts,
            **fields,
        )

    def rollouts(self) -> list[tuple[int, int]]:
        """Every (seed, episode) the run records."""
        return [(s, e) for s in (self.seeds or [self.seed]) for e in range(self.n_episodes)]

    def labels(self) -> dict[str, Any]:
        """EpisodeInfo labels the simulator records for this run."""
        if self.suppressor is None:
            return {"condition": self.condition}
        s = self.suppressor
        return {
            "condition": self.condition,
            "beta": float(s.get("beta", 1.0)),
            "noise_kind": s.get("noise_kind", "none"),
            "noise_level": float(s.get("noise_std", 0.0)),
            "suppressor_mode": s.get("mode", "command"),
        }


@dataclass
class GraphRunResult:
    """Where the bag is, how each process ended, and how long the run took."""

    bag: Path
    exit_codes: dict[str, int | None]
    wall_s: float
    domain: int
    logs: dict[str, str]
    #: What went wrong, in words: a node that died (and whether it was restarted), a run that
    #: did not end, aborted episodes. Empty for a clean run.
    problems: list[str] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    #: Peak resident memory (VmHWM, MB) of each node, last seen while it ran.
    peak_rss_mb: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return all(code == 0 for code in self.exit_codes.values()) and not self.events

    def record(self) -> RunRecord:
        return load_run(self.bag)


def _chain_topics(spec: GraphRunSpec) -> tuple[tuple[str, str, str], list[str]]:
    """The chain's (state, command, raw command) topics, relative, and what the recorder records."""
    fleet = spec.fleet_size > 0
    vehicle = (
        (protocol.FLEET_STATE, protocol.FLEET_COMMAND, protocol.FLEET_RAW_COMMAND)
        if fleet
        else (protocol.STATE, protocol.COMMAND, protocol.RAW_COMMAND)
    )
    state, cmd, cmd_raw = (bag_topic(t) for t in vehicle)
    topics = [state, cmd, bag_topic(protocol.EPISODE)] + ([protocol.CLOCK] if spec.record_all else [])
    if spec.suppressor is not None:
        topics += [cmd_raw] + (
            [] if fleet or not spec.record_all else [bag_topic(protocol.SUPPRESSOR_STATUS)]
        )
    return vehicle, topics


@dataclass
class NodeSpec:
    """One node of a run: what ``ros2 run`` starts and the node's own ROS arguments."""

    name: str
    package: str
    executable: str
    params: dict[str, Any]
    remaps: dict[str, str] | None = None


def graph_nodes(spec: GraphRunSpec, bag: Path, domain: int) -> list[NodeSpec]:
    """Recorder, policy, suppressor (when asked for) and simulator of a run, in start order:
    the one description of a run's nodes, for a graph started per run and for a worker."""
    fleet = spec.fleet_size > 0
    vehicle, topics = _chain_topics(spec)
    chain = ["recorder", "policy"] + (["suppressor"] if spec.suppressor is not None else []) + ["quad_sim"]
    config = {"spec": asdict(spec), "domain": domain, "graph": chain}
    nodes = [
        NodeSpec(
            "recorder",
            "analyzer_node",
            "recorder",
            {
                "output": str(bag),
                "stop_on_run_end": True,
                "metadata_json": json.dumps(config),
                "topics": topics,
                "expected_publishers": [f"{t}=1" for t in topics],
                # a probe heard on each chain topic: every chain writer reaches the recorder
                "expected_messages": [bag_topic(t) for t in vehicle if bag_topic(t) in topics],
                **spec.recorder_params,
            },
        ),
        NodeSpec(
            "policy",
            "policy_node",
            "policy",
            {"scenario": spec.scenario, **({"fleet": True} if fleet else {}), **spec.policy_params},
            None if spec.suppressor is not None else {vehicle[2]: vehicle[1]},
        ),
    ]
    if spec.suppressor is not None:
        sup = {**spec.suppressor, **({"message_type": "fleet_command"} if fleet else {})}
        nodes.append(NodeSpec("suppressor", "suppressor_node", "suppressor", sup))
    fleet_params = {"fleet_size": spec.fleet_size, "seeds": list(spec.seeds or [spec.seed])} if fleet else {}
    chain_topics = tuple(bag_topic(t) for t in vehicle)
    sim_params = {
        "scenario": spec.scenario,
        "seed": spec.seed,
        "n_episodes": spec.n_episodes,
        "horizon": spec.horizon,
        "timing_mode": spec.timing_mode,
        "cmd_timeout": spec.cmd_timeout,
        "wait_for_subscribers": 2,
        "wait_for_topics": _expected_subscriptions(topics, spec.suppressor is not None, chain_topics),
        "wait_for_ready": [protocol.RECORDER_READY],
        **fleet_params,
        **spec.labels(),
        **spec.sim_params,
    }
    nodes.append(NodeSpec("quad_sim", "quad_sim", "sim", sim_params))
    return nodes


def _start_nodes(graph: Graph, spec: GraphRunSpec, bag: Path, domain: int) -> tuple[Any, Any, list[Any], Any]:
    """Recorder, policy, suppressor (when asked for) and simulator, in that order."""
    started = [
        graph.start(n.package, n.executable, n.name, n.params, n.remaps)
        for n in graph_nodes(spec, bag, domain)
    ]
    return started[0], started[1], started[2:-1], started[-1]


def run_graph(
    spec: GraphRunSpec,
    out_dir: Path,
    timeout: float = 300.0,
    on_started: Callable[[dict[str, Any], int], None] | None = None,
) -> GraphRunResult:
    """Run the graph for ``spec`` and record it into ``out_dir/bag``. ``on_started(nodes,
    domain)`` is called once every process is started (fault-injection tests use it)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    bag = out_dir / "bag"
    with domain_lease() as domain, Graph(domain, out_dir / "logs") as graph:
        t0 = time.monotonic()
        recorder, policy, others, sim = _start_nodes(graph, spec, bag, domain)
        if on_started is not None:
            on_started({n.name: n for n in graph.nodes}, domain)
        peaks: dict[str, float] = {}
        chain_nodes, events = _supervise(
            graph, sim, recorder, [policy, *others], spec.respawn, timeout, t0, peaks
        )
        codes = {"quad_sim": sim.proc.poll()}
        if codes["quad_sim"] is None:
            events.append({"node": "quad_sim", "event": "timeout", "t": round(time.monotonic() - t0, 3)})
            codes["quad_sim"] = sim.stop()
        # The run is over: the chain has nothing left to answer (and a watchdog's safe commands
        # would only keep the recorder busy). A simulator that finished normally ends the
        # recording itself; otherwise the recorder gets SIGINT now.
        codes.update(stop_all(chain_nodes))
        codes.update(wait_all([recorder], 15.0 if codes["quad_sim"] == 0 else 0.0))
        if codes["recorder"] is None:
            codes["recorder"] = recorder.stop()  # SIGINT: it drains and closes the bag
        wall = time.monotonic() - t0
        logs = {n.name: n.log() for n in graph.nodes}
    result = GraphRunResult(
        bag=bag, exit_codes=codes, wall_s=wall, domain=domain, logs=logs, events=events, peak_rss_mb=peaks
    )
    result.problems = problems_of(result, codes)
    return result


def _peak_rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def _supervise(
    graph: Graph, sim, recorder, chain: list, respawn: int, timeout: float, t0: float, peaks: dict[str, float]
) -> tuple[list, list[dict[str, Any]]]:
    """Wait for the simulator to end; restart chain nodes that die on the way (up to
    ``respawn`` times in all) and note every death; keep each node's peak RSS in ``peaks``.
    Returns the chain and the events."""
    events: list[dict[str, Any]] = []
    dead: set[str] = set()
    restarts = 0
    deadline = time.monotonic() + timeout
    while sim.proc.poll() is None and time.monotonic() < deadline:
        for i, node in enumerate(chain):
            code = node.proc.poll()
            if code is None or node.name in dead:
                continue
            ev = {
                "node": node.name,
                "event": "exited",
                "exit_code": code,
                "t": round(time.monotonic() - t0, 3),
                "restarted": restarts < respawn,
            }
            if ev["restarted"]:
                chain[i] = graph.restart(node)
                restarts += 1
            else:
                dead.add(node.name)
            events.append(ev)
        for node in (sim, recorder, *chain):
            if node.proc.poll() is None and (mb := _peak_rss_mb(node.pid)) is not None:
                peaks[node.name] = max(peaks.get(node.name, 0.0), mb)
        if recorder.proc.poll() not in (None, 0) and "recorder" not in dead:  # 0: it saw the run end
            dead.add("recorder")
            events.append(
                {
                    "node": "recorder",
                    "event": "exited",
                    "exit_code": recorder.proc.returncode,
                    "t": round(time.monotonic() - t0, 3),
                    "restarted": False,
                }
            )
        time.sleep(0.05)
    return chain, events


def _describe_exit(code: int | None) -> str:
    import signal

    if code is None:
        return "did not exit"
    if code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with code {code}"


def problems_of(result: GraphRunResult, codes: dict[str, int | None]) -> list[str]:
    out = []
    for ev in result.events:
        if ev["event"] == "timeout":
            out.append(f"the run did not end within its timeout; quad_sim was stopped at t = {ev['t']} s")
        elif ev["node"] != "quad_sim":
            what = "restarted, the run carried on" if ev.get("restarted") else "not restarted"
            out.append(f"{ev['node']} {_describe_exit(ev['exit_code'])} at t = {ev['t']} s mid-run ({what})")
    if codes.get("quad_sim") not in (0, None) and not any(e["event"] == "timeout" for e in result.events):
        out.append(
            f"quad_sim {_describe_exit(codes['quad_sim'])} before the run ended; the bag holds what was "
            "recorded up to then"
        )
    bad = {n: c for n, c in codes.items() if c not in (0, None) and n != "quad_sim"}
    for n, c in bad.items():
        if not any(ev["node"] == n for ev in result.events):
            out.append(f"{n} {_describe_exit(c)} on stop")
    return out + _bag_problems(result.bag)


def _bag_problems(bag: Path) -> list[str]:
    """What the bag of a run says went wrong: aborted or incomplete episodes, damage."""
    if not bag.joinpath("metadata.yaml").exists():
        return [f"no bag was written at {bag}"]
    from analyzer_node.episodes import BagScan, iter_episodes

    out = []
    try:
        scan = BagScan(str(bag))
        aborted = [
            (ep.run["seed"], ep.episode) for ep in iter_episodes(bag, scan) if ep.status != "completed"
        ]
    except Exception as exc:  # a damaged bag is a problem of its own, said as such
        return [f"the bag could not be read: {exc}"]
    if aborted:
        out.append(
            f"{len(aborted)} episode(s) aborted: (seed, episode) {aborted[:10]}"
            + (" ..." if len(aborted) > 10 else "")
        )
    if scan.incomplete_episodes:
        out.append(
            f"episode(s) {scan.incomplete_episodes[:10]} incomplete in the bag: a message of theirs "
            "never reached the recorder (e.g. sent by a node killed before delivering it)"
        )
    if scan.error:
        out.append(f"bag: {scan.error}")
    return out


def _expected_subscriptions(recorded: list[str], suppressed: bool, chain: tuple[str, str, str]) -> list[str]:
    """'topic=N' for the simulator's start-up check: the chain's own subscriber plus the recorder;
    ``chain`` is the (state, command, raw command) topics as recorded."""
    state, cmd, cmd_raw = chain
    regular = {
        state: 1,
        cmd: 1,
        cmd_raw: 1 if suppressed else 0,
        bag_topic(protocol.SUPPRESSOR_STATUS): 0,
        bag_topic(protocol.EPISODE): 1 if suppressed else 0,
        protocol.CLOCK: 0,
    }
    return [f"{t}={regular.get(t, 0) + 1}" for t in recorded]


def compare_with_reference(record: RunRecord, reference: list) -> dict[str, Any]:
    """Largest |state difference| between a recorded run and reference rollouts, plus
    every (episode, step) missing from or duplicated in the recording."""
    max_abs = 0.0
    missing: list[tuple[int, int]] = []
    for ref in reference:
        for k, x in enumerate(ref.states):
            got = record.states.get((ref.episode, k))
            if got is None:
                missing.append((ref.episode, k))
            else:
                max_abs = max(max_abs, float(np.max(np.abs(got - x))))
    return {"max_abs_state_diff": max_abs, "missing": missing, "duplicates": dict(record.duplicates)}
