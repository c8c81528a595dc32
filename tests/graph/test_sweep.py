"""The sweep through the graph: its beta 0.85 and 0.15 points are CI-3's conditions to the last
digit, every run equals the reference, and the report carries every figure it promises."""

import numpy as np
import pytest
from local_runs import execute_locally

from planar_quad_eval.graph.backends import LocalBackend
from planar_quad_eval.protocols.ci3 import summary as ci3_summary
from planar_quad_eval.protocols.ci3.plan import CI3Plan
from planar_quad_eval.protocols.sweep.cli import run_sweep
from planar_quad_eval.protocols.sweep.plan import SweepPlan
from suppressor_node.filters import smoother_cutoff_hz

pytestmark = pytest.mark.graph


def test_the_sweeps_ci3_points_equal_ci3_and_the_report_is_complete(tmp_path):
    kw = dict(scenarios=["nominal_hover"], seeds=[0, 1], rollouts=6, horizon=40)
    plan = SweepPlan(
        **kw, noise_kinds=["white"], betas=[0.15, 0.85], family_betas=[0.15], families=["critical"]
    )
    backend = LocalBackend(2, tmp_path / "workers")
    try:
        rep, status = run_sweep(plan, tmp_path / "sweep", quick=True, backend=backend)
    finally:
        backend.close()
    assert status == 0 and all(r["max_abs_diff_vs_reference"] == 0 for r in rep["runs"])
    c3plan = CI3Plan(**kw, noise_levels=[0.2], modes=["injection"], betas=["stated", "retention"])
    c3 = ci3_summary.summarise(c3plan, execute_locally(c3plan, tmp_path / "ci3"), n_boot=50)
    # the same specs (CI-3's and the sweep's) through separate graph runs: the same numbers
    for r in c3plan.runs():
        twin = next(
            s
            for s in plan.runs()
            if s.noise_level == 0.2 and s.filter.condition.beta == r.beta and not s.filter.condition.chain
        )
        assert plan.spec(twin) == c3plan.spec(r)
    key = lambda g: (g.scenario, g.noise_level, g.condition, round(g.beta, 12), g.seed)  # noqa: E731
    sweep_groups = {key(g): g for g in rep["groups"]}
    compared = 0
    for g in c3["groups"]:
        if g.noise_level == 0.2:
            s = sweep_groups[key(g)]
            for m, stats in g.metrics.items():
                assert s.metrics[m].mean == stats.mean or (
                    np.isnan(stats.mean) and np.isnan(s.metrics[m].mean)
                ), m
                compared += 1
    assert compared >= 3 * 2 * 10
    # every point carries its figures, the prediction and the phase; the Pareto sets are named
    names = {p["name"] for p in rep["points"]}
    assert names == {
        "white",
        "smoother_b0.15",
        "smoother_b0.85",
        f"critical_{smoother_cutoff_hz(0.15, 0.02):.3g}Hz",
    }
    for p in rep["points"]:
        assert set(p["metrics"]) >= {"tracking_cost", "caps_smoothness", "du_rms", "d2u_rms", "control_rms"}
        assert p["prediction"]["trace_sigma_x_noise_part"] > 0 and p["measured_trace_sigma_x_noise_part"] > 0
    lag = {p["name"]: p["phase"]["phase_deg_at_1hz"] for p in rep["points"]}
    assert lag["white"] == 0 and lag["smoother_b0.85"] > lag["smoother_b0.15"]  # stronger smoothing, more lag
    assert rep["pareto"]["nominal_hover/white"]["covariance_vs_tracking"]
    assert (tmp_path / "sweep" / "sweep_pareto_nominal_hover.png").stat().st_size > 0
    assert "smoother_b0.15" in (tmp_path / "sweep" / "sweep.md").read_text()


def test_the_smoother_bandwidth_mapping():
    assert smoother_cutoff_hz(0.15, 0.02) == pytest.approx(1.296, abs=1e-3)
    with pytest.raises(ValueError, match="never falls to -3 dB"):
        smoother_cutoff_hz(0.85, 0.02)
    from scipy import signal

    w, h = signal.freqz([0.4], [1, -0.6], worN=[smoother_cutoff_hz(0.4, 0.02)], fs=50)
    assert 20 * np.log10(abs(h[0])) == pytest.approx(-3.0103, abs=1e-3)
