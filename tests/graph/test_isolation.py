"""Two harness runs at once, each in its own domain: no mixing, and no DDS packet off loopback."""

import threading

import numpy as np
import pytest
from netwatch import RtpsCounter, external_interfaces

from planar_quad_eval.graph.run import compare_with_reference, run_graph
from planar_quad_eval.graph.spec import GraphRunSpec
from quad_sim.controllers import lqr_policy
from quad_sim.reference import run_reference
from quad_sim.scenarios import get_scenario
from suppressor_node.core import Suppressor, config_from_params

pytestmark = pytest.mark.graph


def _counter(interfaces):
    try:
        return RtpsCounter(interfaces)
    except PermissionError:
        pytest.skip("counting packets needs CAP_NET_RAW (a raw packet socket)")


def test_two_concurrent_runs_never_see_each_other_and_stay_on_loopback(tmp_path):
    specs = {
        "a": GraphRunSpec(
            scenario="nominal_hover",
            seed=11,
            n_episodes=12,
            horizon=60,
            suppressor={
                "mode": "injection",
                "beta": 0.5,
                "noise_kind": "white",
                "noise_std": 0.1,
                "seed": 11,
            },
        ),
        "b": GraphRunSpec(
            scenario="payload_mismatch",
            seed=12,
            n_episodes=12,
            horizon=60,
            suppressor={"mode": "command", "beta": 0.7, "noise_kind": "white", "noise_std": 0.2, "seed": 12},
        ),
    }
    results = {}

    def go(key):
        results[key] = run_graph(specs[key], tmp_path / key, timeout=120)

    threads = [threading.Thread(target=go, args=(k,)) for k in specs]
    with _counter(external_interfaces()) as outside:
        for t in threads:
            t.start()
        for t in threads:
            t.join(180)
    # Positive control, afterwards (counting every loopback packet in Python is heavy): the
    # same counter on lo sees the RTPS traffic of a small run, so a zero above means something.
    with _counter(["lo"]) as inside:
        small = run_graph(GraphRunSpec(n_episodes=1, horizon=10), tmp_path / "control", timeout=60)
    assert small.ok, small.problems
    assert results["a"].domain != results["b"].domain
    for key, spec in specs.items():
        res = results[key]
        assert res.ok, (res.problems, res.logs)
        rec = res.record()
        episodes = list(range(spec.n_episodes))
        assert all(not v for v in rec.missing_steps(episodes, spec.horizon).values())
        assert not rec.duplicates, rec.duplicates
        assert {info["scenario"] for info in rec.episodes.values()} == {spec.scenario}
        assert {info["seed"] for info in rec.episodes.values()} == {spec.seed}
        assert sorted(rec.states) == [
            (e, k) for e in episodes for k in range(spec.horizon + 1)
        ]  # none foreign
        s = get_scenario(spec.scenario)
        ref = run_reference(
            s,
            spec.seed,
            spec.n_episodes,
            spec.horizon,
            lqr_policy(s),
            Suppressor(config_from_params(spec.suppressor)),
        )
        check = compare_with_reference(rec, ref)
        assert check["max_abs_state_diff"] <= 1e-12 and not check["missing"]
        for r in ref:
            assert np.max(np.abs(rec.episode_commands("/quad/cmd", r.episode) - r.u_app)) <= 1e-12
    assert sum(inside.counts.values()) > 0, "the packet counter saw no RTPS on loopback: it is not working"
    assert outside.counts == {name: 0 for name in outside.counts}, outside.counts


def _udp_sockets(pid: int) -> list[tuple[str, int]]:
    """(address, port) of every UDP socket process ``pid`` holds (/proc: its fds' inodes)."""
    import ipaddress
    import os
    from pathlib import Path

    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    out = []
    for line in Path(f"/proc/{pid}/net/udp").read_text().splitlines()[1:]:
        cols = line.split()
        if cols[9] in inodes:
            hexaddr, hexport = cols[1].split(":")
            addr = str(ipaddress.IPv4Address(bytes.fromhex(hexaddr)[::-1]))
            out.append((addr, int(hexport, 16)))
    return out


def test_with_discovery_on_loopback_no_rtps_port_is_bound_off_loopback(graph, probe):
    """Issue 32 item 17: every node bound its RTPS ports on the wildcard address (0 packets left
    loopback, but the sockets listened there). Now every port outside the kernel's ephemeral range
    (the RTPS ports of the leased domain, and Fast DDS's others) is bound to 127.0.0.1; what remains
    off loopback are Fast DDS's sending sockets on ephemeral ports (docs/RELIABILITY.md)."""
    from pathlib import Path

    lo, hi = map(int, Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split())
    node = graph.start("suppressor_node", "suppressor", "suppressor")
    assert probe.spin_until(lambda: "type=rotor_command" in node.log(), 30), node.log()
    socks = _udp_sockets(node.proc.pid)
    unicast = 7400 + 250 * graph.domain + 10  # the domain's first participant's metatraffic port
    assert any(port >= unicast for _, port in socks), socks  # positive control: RTPS sockets seen
    fixed = [(a, p) for a, p in socks if not lo <= p <= hi]
    assert fixed and all(a == "127.0.0.1" for a, _ in fixed), socks
