"""The test tiers: which tests the default suite leaves to the integration tier (CI runs both)."""

from __future__ import annotations

#: The integration tier (every graph test but the smoke set; trainings, whole protocols,
#: supervision): out of the default suite, run by ``test.sh -m integration`` and .ci/run.
GRAPH_SMOKE = {"tests/graph/test_lockstep_graph.py", "tests/graph/test_fleet_graph.py"}
INTEGRATION_FILES = {
    "tests/test_workspace.py",
    "tests/test_session.py",
    "tests/planar_quad_eval/test_suite_args.py",
    "tests/policy_training/test_train_on_ray.py",
    "tests/policy_training/test_training_reliability.py",
    "tests/suppressor_node/test_runtime_changes.py",
}
INTEGRATION_TESTS = (
    "test_a_short_field_training",
    "test_the_filter_aware_recipe",
    "test_a_short_arp_training",
    "test_a_short_training_writes_a_policy",
    "test_a_regularised_training_logs",
    "test_each_method_trains_exports_and_runs",
)  # a short training each


def in_integration_tier(nodeid: str) -> bool:
    """Whether a test belongs to the integration tier."""
    path = nodeid.split("::")[0]
    if path.startswith("tests/graph/"):
        return path not in GRAPH_SMOKE
    return path in INTEGRATION_FILES or any(f"::{name}" in nodeid for name in INTEGRATION_TESTS)
