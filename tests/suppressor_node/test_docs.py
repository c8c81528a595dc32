"""docs/suppressor.md lists every parameter of the node as the code declares it."""

from pathlib import Path

from planar_quad_common.param_rules import Unset
from suppressor_node.node import PARAMS

DOC = Path(__file__).resolve().parents[2] / "docs" / "suppressor.md"


def test_the_parameter_table_matches_the_declared_parameters():
    rows = {
        line.split("|")[1].strip().strip("`"): line
        for line in DOC.read_text().splitlines()
        if line.startswith("| `")
    }
    for p in PARAMS:
        assert p.name in rows, f"docs/suppressor.md has no row for {p.name}"
        row = rows[p.name]
        default = (
            "unset"
            if hasattr(p.default, "name")
            else str(p.default).lower()
            if isinstance(p.default, bool)
            else str(p.default)
        )
        assert f"`{default}`" in row and p.description in row, f"row of {p.name} differs from the code: {row}"
        assert ("start-up" if p.read_only else "runtime") in row
        span = getattr(p.check, "span", None)
        assert span is None or f"| {span} |" in row, f"row of {p.name} does not give its range {span}: {row}"


def test_every_numeric_parameter_of_every_node_has_a_finite_documented_range():
    """Unbounded parameters stalled or exhausted a node (max_step_skip 2^32, diagnostics_period
    1e-9, action_dim 1e8, qos_depth 2^31): every number a node takes is bounded, and its
    descriptor says the range (``ros2 param describe``)."""
    import importlib

    from rclpy.parameter import Parameter

    from planar_quad_common.params import span_text

    for module in (
        "suppressor_node.node",
        "quad_sim.sim_node",
        "gym_sim.sim_node",
        "policy_node.node",
        "analyzer_node.nodes.recorder",
    ):
        for p in importlib.import_module(module).PARAMS:
            if isinstance(p.default, (bool, str, list, Parameter.Type, Unset)):
                continue
            huge = 2**70 if isinstance(p.default, int) else 1e300
            assert p.check is not None and p.check(huge) and p.check(-huge), f"{module} {p.name} is unbounded"
            assert p.check(p.default) is None, (module, p.name)
            assert span_text(p.check).startswith("range "), f"{module} {p.name} documents no range"
