"""The head-to-head through the graph: one run per training method equals the in-process
reference; the Gymnasium wrapper gives the suppressor node's output, stage by stage."""

import json
from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from analyzer_node.graph_bags.episodes import iter_episodes
from analyzer_node.metrics import caps_smoothness, tracking_cost
from planar_quad_eval.graph.backends import LocalBackend
from planar_quad_eval.graph.contracts import RunTask
from planar_quad_eval.graph.spec import GraphRunSpec
from planar_quad_eval.protocols.h2h.cli import run_h2h
from planar_quad_eval.protocols.h2h.plan import H2HPlan
from policy_training.method_table import METHODS
from suppressor_node.gym_wrapper import SuppressorWrapper

pytestmark = pytest.mark.graph


@pytest.fixture(scope="module")
def h2h(tmp_path_factory):
    """Every method's seed-0 policy once through the graph (smoother at beta 0.3, noise 0.1)."""
    out = tmp_path_factory.mktemp("h2h")
    plan = H2HPlan(
        methods=list(METHODS),
        train_seeds=[0],
        conditions=["none", "smoother_0.3"],
        scenarios=["nominal_hover"],
        noise_levels=[0.1],
        seeds=[0, 1],
        rollouts=2,
        horizon=30,
    )
    backend = LocalBackend(2, out / "workers")
    try:
        rep, status = run_h2h(plan, out, quick=True, backend=backend)
    finally:
        backend.close()
    return rep, status, out


def test_one_graph_run_per_method_equals_the_in_process_reference(h2h):
    rep, status, _ = h2h
    assert status == 0
    assert sorted({r["method"] for r in rep["runs"]}) == sorted(METHODS) and len(rep["runs"]) == 14
    for r in rep["runs"]:
        assert r["ok"], r
        assert r["max_abs_diff_vs_reference"] <= 1e-12, r["name"]


def test_the_leaderboard_is_what_the_bags_hold(h2h):
    rep, _, _ = h2h
    board = {(r["method"], r["condition"]): r for r in rep["leaderboard"]}
    assert len(board) == 14
    for run in rep["runs"]:
        eps = [ep for ep in iter_episodes(run["bag"]) if ep.status == "completed"]
        x, u = np.stack([e.states for e in eps]), np.stack([e.u_app for e in eps])
        row = board[(run["method"], run["condition"])]
        assert row["rollouts"] + row["aborted"] == 4
        # one training seed: the estimate is the mean over that seed's rollouts
        assert row["tracking_cost"]["mean"] == pytest.approx(tracking_cost(x, u).mean(), rel=1e-12)
        assert row["caps_smoothness"]["mean"] == pytest.approx(caps_smoothness(u).mean(), rel=1e-12)
        lo, hi = row["tracking_cost"]["ci"]
        assert lo <= row["tracking_cost"]["mean"] <= hi
    comp = {r["method"]: r for r in rep["composition"]}
    assert set(comp) == set(METHODS)
    # the structure of every policy with each filter, flagged where unstable
    assert len(rep["structure"]) == 14 and all(
        (s["g_peak"] is None) == (not s["stable"]) for s in rep["structure"]
    )
    assert len(rep["spatial_smoothness"]) == 7 and all(s["value"] > 0 for s in rep["spatial_smoothness"])
    assert (h2h[2] / "report.md").read_text().count("| ppo_filtered | smoother_0.3 |") >= 2


STAGES = {
    "smoother": [{"type": "smoother", "beta": 0.3}],
    "lowpass_butterworth": [{"type": "lowpass", "cutoff_hz": 2.87}],
    "lowpass_critical": [{"type": "lowpass", "cutoff_hz": 4.0, "kind": "critical"}],
    "rate_limit": [{"type": "rate_limit", "max_increase": 2.0, "max_decrease": 3.0, "max_jerk": 300.0}],
    "deadband": [{"type": "deadband", "width": 0.05}],
    "clamp": [{"type": "clamp", "min": -0.2, "max": 0.1}],
}


@dataclass(frozen=True)
class StageRun:
    """A run of one filter stage: its name and the suppressor's parameters."""

    stage: str
    sup: dict[str, Any]

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def test_the_gym_wrapper_gives_the_suppressor_nodes_output_stage_by_stage(tmp_path):
    tasks = []
    for name, chain in STAGES.items():
        sup = {"mode": "command", "beta": 1.0, "noise_kind": "white", "noise_std": 0.15, "seed": 3,
               "filter_chain": json.dumps(chain), "watchdog_timeout": 0.0}  # fmt: skip
        spec = GraphRunSpec(
            scenario="nominal_hover",
            seed=2,
            n_episodes=3,
            horizon=40,
            policy_params={"policy": "lqr"},
            suppressor=sup,
            condition="filtered",
        )
        tasks.append(RunTask(StageRun(name, sup), spec, name, str(tmp_path), check_reference=False))
    backend = LocalBackend(2, tmp_path / "workers")
    try:
        rows = backend.run_all(tasks)
    finally:
        backend.close()
    assert len(rows) == len(STAGES)
    for row in rows:
        assert row.ok, row
        params = {k: v for k, v in row.run.sup.items() if k != "watchdog_timeout"}
        wrapper = SuppressorWrapper(_Echo(), **params)
        episodes = sorted(iter_episodes(row.bag), key=lambda e: e.episode)
        assert [e.episode for e in episodes] == [0, 1, 2]
        hits = 0
        for ep in episodes:  # the node's u_app for the recorded u_pi, episode by episode
            wrapper.reset()
            got, raw = [], []
            for u in ep.u_pi:
                got.append(wrapper.step(u)[0])
                raw.append(wrapper.last.u_raw)
            assert np.array_equal(np.stack(got), ep.u_app), row.run.stage
            hits += int(np.sum(np.stack(got) != np.stack(raw)))  # where the stage changed u_pi + eta
        assert hits > 0, f"{row.run.stage}: the stage never acted, the comparison shows nothing"


class _Echo(gym.Env):
    """An env whose observation is the action it was given (the wrapper's output)."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float64)
    action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)

    def reset(self, *, seed=None, options=None):
        return np.zeros(2), {}

    def step(self, action):
        return np.array(action, dtype=float), 0.0, False, False, {}
