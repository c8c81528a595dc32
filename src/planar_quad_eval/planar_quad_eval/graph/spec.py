"""What one graph run is: its spec, the nodes it starts (with their parameters and the topics
the recorder takes) and its result, with the problems a result shows. No rclpy; shared by
:func:`planar_quad_eval.graph.run.run_graph` (a graph per run) and the graph workers."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from analyzer_node.graph_bags.records import RunRecord, load_run
from planar_quad_common import protocol
from planar_quad_common.protocol import bag_topic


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
    #: A Gymnasium plant (gym_sim) instead of the quadrotor: its env id and ``gymnasium.make``
    #: keyword arguments; ``horizon`` 0 is then the env's own time limit.
    env_id: str = ""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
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


#: A plant's chain topics, relative: (state, command, raw command) of the vehicle and the fleet
#: form, the episode records, the suppressor's status.
PLANT_TOPICS = {
    "quad": (
        (protocol.STATE, protocol.COMMAND, protocol.RAW_COMMAND),
        (protocol.FLEET_STATE, protocol.FLEET_COMMAND, protocol.FLEET_RAW_COMMAND),
        protocol.EPISODE,
        protocol.SUPPRESSOR_STATUS,
    ),
    "gym": (
        (protocol.GYM_OBS, protocol.GYM_COMMAND, protocol.GYM_RAW_COMMAND),
        (protocol.GYM_FLEET_OBS, protocol.GYM_FLEET_COMMAND, protocol.GYM_FLEET_RAW_COMMAND),
        protocol.GYM_EPISODE,
        protocol.GYM_SUPPRESSOR_STATUS,
    ),
}


def _chain_topics(spec: GraphRunSpec) -> tuple[tuple[str, str, str], list[str]]:
    """The chain's (state, command, raw command) topics, relative, and what the recorder records."""
    fleet = spec.fleet_size > 0
    one, many, episode, status = PLANT_TOPICS["gym" if spec.env_id else "quad"]
    vehicle = many if fleet else one
    state, cmd, cmd_raw = (bag_topic(t) for t in vehicle)
    topics = [state, cmd, bag_topic(episode)] + ([protocol.CLOCK] if spec.record_all else [])
    if spec.suppressor is not None:
        topics += [cmd_raw] + ([] if fleet or not spec.record_all else [bag_topic(status)])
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
            {**_plant_of_policy(spec), **({"fleet": True} if fleet else {}), **spec.policy_params},
            None if spec.suppressor is not None else {vehicle[2]: vehicle[1]},
        ),
    ]
    if spec.suppressor is not None:
        nodes.append(NodeSpec("suppressor", "suppressor_node", "suppressor", _suppressor_params(spec)))
    fleet_params = {"fleet_size": spec.fleet_size, "seeds": list(spec.seeds or [spec.seed])} if fleet else {}
    chain_topics = tuple(bag_topic(t) for t in vehicle)
    plant = (
        {"env_id": spec.env_id, "env_kwargs": json.dumps(spec.env_kwargs)}
        if spec.env_id
        else {"scenario": spec.scenario}
    )
    sim_params = {
        **plant,
        "seed": spec.seed,
        "n_episodes": spec.n_episodes,
        "horizon": spec.horizon,
        "timing_mode": spec.timing_mode,
        "cmd_timeout": spec.cmd_timeout,
        "wait_for_subscribers": 2,
        "wait_for_topics": _expected_subscriptions(topics, spec.suppressor is not None, chain_topics, spec),
        "wait_for_ready": [protocol.RECORDER_READY],
        **fleet_params,
        **spec.labels(),
        **spec.sim_params,
    }
    # the plant's role keeps the name quad_sim (logs, exit codes, the workers' roles) whatever it runs
    nodes.append(NodeSpec("quad_sim", "gym_sim" if spec.env_id else "quad_sim", "sim", sim_params))
    return nodes


def _plant_of_policy(spec: GraphRunSpec) -> dict[str, Any]:
    """What the policy node is told of the plant: the scenario, or the Gymnasium env."""
    if spec.env_id:
        return {"env_id": spec.env_id, "env_kwargs": json.dumps(spec.env_kwargs)}
    return {"scenario": spec.scenario}


def _suppressor_params(spec: GraphRunSpec) -> dict[str, Any]:
    """The suppressor's parameters with the message type of the plant and the timing form."""
    assert spec.suppressor is not None
    fleet = spec.fleet_size > 0
    if not spec.env_id:
        return {**spec.suppressor, **({"message_type": "fleet_command"} if fleet else {})}
    from gym_sim.envs import describe, make_plant_env

    env = make_plant_env(spec.env_id, spec.env_kwargs)
    dim = describe(env, spec.env_id).act_dim
    env.close()
    kind = "gym_fleet_command" if fleet else "action_command"
    return {**spec.suppressor, "message_type": kind, "action_dim": dim}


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
    from analyzer_node.bag.metadata import read_config

    if read_config(bag).get("spec", {}).get("env_id"):
        return _gym_bag_problems(bag)
    from analyzer_node.graph_bags.episodes import BagScan, iter_episodes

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


def _gym_bag_problems(bag: Path) -> list[str]:
    """:func:`_bag_problems` of a Gymnasium plant's bag."""
    from analyzer_node.gym_bags import read_gym_bag

    try:
        episodes, scan = read_gym_bag(bag)
    except Exception as exc:  # a damaged bag is a problem of its own, said as such
        return [f"the bag could not be read: {exc}"]
    aborted = [(e.seed, e.episode) for e in episodes if e.status != "completed"]
    out = [f"{len(aborted)} episode(s) aborted or without an end record: {aborted[:10]}"] if aborted else []
    return out + ([f"bag: {scan.error}"] if scan.error else [])


def _expected_subscriptions(
    recorded: list[str], suppressed: bool, chain: tuple[str, str, str], spec: GraphRunSpec
) -> list[str]:
    """'topic=N' for the simulator's start-up check: the chain's own subscriber plus the recorder;
    ``chain`` is the (state, command, raw command) topics as recorded."""
    state, cmd, cmd_raw = chain
    _, _, episode, status = PLANT_TOPICS["gym" if spec.env_id else "quad"]
    regular = {
        state: 1,
        cmd: 1,
        cmd_raw: 1 if suppressed else 0,
        bag_topic(status): 0,
        bag_topic(episode): 1 if suppressed else 0,
        protocol.CLOCK: 0,
    }
    return [f"{t}={regular.get(t, 0) + 1}" for t in recorded]
