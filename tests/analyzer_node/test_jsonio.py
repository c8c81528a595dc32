"""The one JSON encoder: dataclasses without their internal fields, numpy values, strict JSON."""

import json
import math

import numpy as np

from analyzer_node.graph_bags.results import Group, MetricStats
from analyzer_node.reporting.jsonio import to_jsonable, write_json


def _group() -> Group:
    return Group(
        "nominal_hover",
        "white",
        0.1,
        0.85,
        "injection",
        "filtered",
        "lqr",
        np.int64(3),
        4,
        [],
        80,
        ["b"],
        {"action_var": MetricStats(float("nan"), [0.1, np.float64(0.2)])},
        {"rho": np.float32(0.5)},
    )


def test_dataclasses_numpy_and_non_finite_values_become_strict_json(tmp_path):
    out = to_jsonable({"g": _group(), "a": np.array([1.0, math.inf, -math.inf]), "s": {2, 1}})
    assert out["g"]["seed"] == 3 and type(out["g"]["seed"]) is int
    assert out["g"]["metrics"]["action_var"] == {"mean": None, "ci95": [0.1, 0.2]}
    assert out["g"]["koopman"]["rho"] == 0.5 and out["g"]["lyapunov"] is None
    assert out["a"] == [1.0, "inf", "-inf"] and out["s"] == [1, 2]
    write_json(tmp_path / "r.json", {"g": _group()})
    text = (tmp_path / "r.json").read_text()
    assert "NaN" not in text and json.loads(text)["g"]["scenario"] == "nominal_hover"
