"""One network as a TorchScript actor, an ONNX model and a stable-baselines3 save, each driving the
graph (fleet mode, noise injected and smoothed): each run equals the in-process reference
runner with that format exactly, the formats agree to 1e-6, and the ONNX policy process has no
torch library mapped (the TorchScript one, the positive control, has)."""

import threading
import time

import numpy as np
import pytest
from conftest import export_three

from analyzer_node.graph_bags.episodes import iter_episodes
from planar_quad_eval.graph.run import run_graph
from planar_quad_eval.graph.spec import GraphRunSpec
from planar_quad_eval.graph.tasks import beyond_stop_kills, reference_check

pytestmark = pytest.mark.graph


def _torch_mapped(nodes: dict, seen: dict) -> None:
    """Once the policy node has loaded its policy (its start-up line), whether libtorch is mapped."""
    node = nodes["policy"]

    def look() -> None:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and node.proc.poll() is None:
            if "policy=" in node.log():
                seen["torch"] = "libtorch" in open(f"/proc/{node.pid}/maps").read()
                return
            time.sleep(0.05)

    threading.Thread(target=look, daemon=True).start()


def test_one_network_in_three_formats_drives_the_graph_equal_to_its_reference(tmp_path):
    files = export_three(tmp_path / "policies")
    states, mapped = {}, {}
    for fmt, path in files.items():
        spec = GraphRunSpec(
            scenario="nominal_hover",
            seed=4,
            n_episodes=6,
            horizon=30,
            fleet_size=6,
            policy_params={"policy": fmt, "policy_file": str(path)},
            suppressor={"mode": "injection", "beta": 0.3, "noise_kind": "white", "noise_std": 0.1, "seed": 4},
        )
        seen: dict = {}
        result = run_graph(
            spec, tmp_path / fmt, on_started=lambda nodes, _d, seen=seen: _torch_mapped(nodes, seen)
        )
        # a node hung in rclpy's teardown after the run (rare; docs/RELIABILITY.md row 17) is
        # SIGKILLed on stop: the run's data still stand, and the reference check below judges them
        late, others = beyond_stop_kills(result)
        assert result.ok or (late and not others), (
            fmt,
            result.problems,
            result.logs.get("policy", "")[-2000:],
        )
        assert reference_check(spec, result.bag) == 0.0, fmt
        states[fmt] = np.stack(
            [ep.states for ep in sorted(iter_episodes(result.bag), key=lambda e: e.episode)]
        )
        mapped[fmt] = seen.get("torch")
    assert mapped == {"sb3": True, "torchscript": True, "onnx": False}, mapped
    assert np.abs(states["onnx"] - states["torchscript"]).max() < 1e-12
    assert np.abs(states["sb3"] - states["torchscript"]).max() < 1e-6
