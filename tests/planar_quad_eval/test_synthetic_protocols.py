"""CI-1/CI-2 synthetic family: what is held fixed really is fixed."""

import numpy as np
import pytest

from planar_quad_eval.synthetic_protocols import (
    ALPHAS,
    LAMBDA,
    beta_filter,
    beta_for_variance_ratio,
    family,
    run_ci1,
    run_ci2,
)
from suppressor_node.core import BetaSmoother, stationary_variance_ratio


def test_ci1_holds_eigenvalues_and_rho_fixed_while_non_normality_grows():
    r = run_ci1(rollouts=64, n_boot=200)
    assert np.allclose(r.eigenvalues, np.sort(LAMBDA)[None, :].repeat(len(ALPHAS), 0), atol=1e-9)
    assert np.allclose(r.rho, 0.93, atol=1e-12)
    assert r.kappa_v[0] == pytest.approx(1.0) and np.all(np.diff(r.kappa_v) > 0)
    assert np.all(np.diff(r.g_peak) >= 0) and r.g_peak[0] == 1.0
    assert r.corr_gpeak > 0.9 and r.corr_trace_ci[0] <= r.corr_trace <= r.corr_trace_ci[1]


def test_ci2_changes_only_the_input_not_the_structure():
    out = run_ci2(beta=0.85, rollouts=128, n_boot=200)
    assert out["white"]["g_peak"] == out["filtered"]["g_peak"]
    assert out["rho"] == pytest.approx(0.93)
    # the action-variance reduction is the filter's white-noise ratio (within sampling error)
    assert out["action_var_reduction_pct"] == pytest.approx(
        100 * (1 - stationary_variance_ratio(0.85)), abs=3.0
    )


def test_batched_filter_is_the_suppressor_recursion():
    w = np.random.default_rng(0).normal(size=(3, 40))
    f = beta_filter(w, 0.3)
    for row in range(3):
        s = BetaSmoother(0.3)
        assert np.array_equal(f[row], [s(np.array([v]))[0] for v in w[row]])
    assert beta_for_variance_ratio(stationary_variance_ratio(0.4)) == pytest.approx(0.4)
    a = family(3.0)
    assert max(abs(np.linalg.eigvals(a))) == pytest.approx(0.93)


def test_synthetic_command_writes_both_protocols(tmp_path):
    import json

    from planar_quad_eval.synthetic_cli import main

    assert main(["--out", str(tmp_path), "--quick"]) == 0
    ci1 = json.loads((tmp_path / "ci1.json").read_text())
    assert len(ci1["alphas"]) == 21 and max(ci1["rho"]) - min(ci1["rho"]) < 1e-12
    ci2 = json.loads((tmp_path / "ci2.json").read_text())
    assert set(ci2) == {"0.8500", f"{beta_for_variance_ratio(0.00317 / 0.0399):.4f}"}
    for r in ci2.values():
        assert r["white"]["g_peak"] == r["filtered"]["g_peak"]
    assert (tmp_path / "ci1.png").stat().st_size > 0 and (tmp_path / "ci2.png").stat().st_size > 0
