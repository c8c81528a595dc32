"""CI-1/CI-2 on the synthetic families: what is held fixed is fixed, the conventions do what the
docs say, and the reproducing family reproduces Table II within Monte Carlo error."""

import numpy as np
import pytest

from planar_quad_eval import paper
from planar_quad_eval.protocols.synthetic.family import FAMILIES, SHEAR3D, TABLE2, get_family
from planar_quad_eval.protocols.synthetic.plan import (
    beta_filter,
    expected_ensemble_covariance,
    filtered_input_variance,
    run_ci1,
    run_ci2,
    run_ci2_conventions,
    simulate,
    stationary_trace,
)
from planar_quad_eval.protocols.synthetic.summary import ci1_reproduction, ci2_reproduction
from suppressor_node.core import BetaSmoother, beta_for_variance_ratio, stationary_variance_ratio


@pytest.mark.parametrize("key", list(FAMILIES))
def test_ci1_holds_eigenvalues_and_rho_fixed_while_non_normality_grows(key):
    fam = FAMILIES[key]
    r = run_ci1(fam, rollouts=64, n_boot=200)
    assert np.allclose(r.eigenvalues, np.sort(fam.eigenvalues)[None, :].repeat(21, 0), atol=1e-9)
    assert np.allclose(r.rho, 0.93, atol=1e-12)
    assert r.kappa_v[0] == pytest.approx(1.0) and np.all(np.diff(r.kappa_v) > 0)
    assert np.all(np.diff(r.g_peak) >= 0) and r.g_peak[0] == 1.0
    assert r.corr_trace_ci[0] <= r.corr_trace <= r.corr_trace_ci[1]


def test_the_3d_family_keeps_every_metric_name_and_value():
    """Pinned from the implementation before the families (commit bba4249): same seed, same
    draws, same numbers, to the last digit."""
    r = run_ci1(SHEAR3D, rollouts=64, n_boot=200)
    assert r.corr_trace == pytest.approx(0.959770432938602, rel=1e-12)
    assert r.corr_gpeak == pytest.approx(0.9994311545905517, rel=1e-12)
    assert r.trace_sigma[-1] == pytest.approx(67.02205687753691, rel=1e-12)
    assert r.corr_trace_ci == pytest.approx((0.9382241485222776, 0.980651497526939), rel=1e-12)
    o = run_ci2(SHEAR3D, 0.85, "raw", rollouts=128, n_boot=200)
    w, f = o["white"], o["filtered"]
    assert (w["action_var"], f["action_var"]) == pytest.approx(
        (0.03924513875146443, 0.029022220417171327), rel=1e-12
    )
    assert (w["trace_sigma_x"], f["trace_sigma_x"]) == pytest.approx(
        (72.26300954221738, 71.93583010096813), rel=1e-12
    )
    assert w["trace_sigma_x_ci95"] == pytest.approx((63.44998226080578, 81.05576389178526), rel=1e-12)
    assert (w["j_peak"], f["j_peak"]) == pytest.approx((20.461429311223494, 20.36745917565125), rel=1e-12)
    assert f["j_peak_ci95"] == pytest.approx((19.32992052977726, 21.394376890933362), rel=1e-12)
    assert w["g_peak"] == f["g_peak"] == pytest.approx(14.613375012083875, rel=1e-12)
    assert (w["lyapunov_trace_sigma_x"], f["lyapunov_trace_sigma_x"]) == pytest.approx(
        (130.3504754266531, 129.86562365676906), rel=1e-12
    )
    assert o["action_var_reduction_pct"] == pytest.approx(26.04887805094494, rel=1e-12)


def test_ci2_changes_only_the_input_not_the_structure():
    out = run_ci2(TABLE2, beta=0.85, rollouts=128, n_boot=200)
    assert out["white"]["g_peak"] == out["filtered"]["g_peak"]
    assert out["rho"] == pytest.approx(0.93)
    # the action-variance reduction is the filter's white-noise ratio (within sampling error)
    assert out["action_var_reduction_pct"] == pytest.approx(
        100 * (1 - stationary_variance_ratio(0.85)), abs=3.0
    )


def test_batched_filter_is_the_suppressor_recursion_and_the_zero_start_lags_by_the_documented_term():
    w = np.random.default_rng(0).normal(size=(3, 40))
    f = beta_filter(w, 0.3)
    for row in range(3):
        s = BetaSmoother(0.3)
        assert np.array_equal(f[row], [s(np.array([v]))[0] for v in w[row]])
    z = beta_filter(w, 0.3, "zero")
    t = np.arange(40)
    assert np.allclose(f - z, (0.7 ** (t + 1))[None, :] * w[:, :1], rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="filter start 'ones' unknown"):
        beta_filter(w, 0.3, "ones")
    assert beta_for_variance_ratio(stationary_variance_ratio(0.4)) == pytest.approx(0.4)


@pytest.mark.parametrize("start", ["raw", "zero"])
def test_the_exact_filtered_input_variance_matches_monte_carlo(start):
    w = 0.2 * np.random.default_rng(1).standard_normal((20000, 30))
    mc = beta_filter(w, 0.15, start).var(axis=0, ddof=1)
    exact = filtered_input_variance(0.15, 0.2, 30, start)
    se = exact * np.sqrt(2 / 20000)  # Gaussian variance estimate
    assert np.all(np.abs(mc - exact) <= 4 * se)
    # raw starts at the input's variance, zero at beta^2 of it; both tend to the stationary value
    assert exact[0] == pytest.approx(0.04 if start == "raw" else 0.15**2 * 0.04)
    assert filtered_input_variance(0.15, 0.2, 400, start)[-1] == pytest.approx(0.04 * 0.15 / 1.85)


def test_the_dlyap_prediction_lies_inside_the_monte_carlo_ci_of_the_ensemble_covariance():
    for conv in run_ci2_conventions(TABLE2, n_boot=400).values():
        for side in ("white", "filtered"):
            r = conv[side]
            lo, hi = r["trace_sigma_x_ensemble_ci95"]
            assert lo <= r["trace_sigma_x_stationary"] <= hi
            assert lo <= r["trace_sigma_x_ensemble_expected"] <= hi
            # T = 80 at rho 0.93: the horizon is stationary to 4 digits
            assert r["trace_sigma_x_ensemble_expected"] == pytest.approx(
                r["trace_sigma_x_stationary"], rel=1e-3
            )


def test_the_exact_ensemble_covariance_is_the_recursion_of_the_simulation():
    fam, rng = TABLE2, np.random.default_rng(2)
    w = fam.sigma * rng.standard_normal((1, 40000, fam.horizon))
    x = simulate(fam.a_cl(3.0), beta_filter(w, 0.4, "zero"), fam.g_vec)[0, :, -1]
    exact = expected_ensemble_covariance(fam, 3.0, 0.4, "zero")
    assert np.allclose(np.cov(x.T), exact, rtol=0.05, atol=0.02 * np.abs(exact).max())
    assert stationary_trace(fam, 3.0, 1.0) > stationary_trace(fam, 3.0, 0.4)


def test_table2_family_reproduces_every_table_ii_figure_under_retention_zero_start_ensemble():
    """The paper's protocol (512 rollouts, T 80, seed 0); tolerance in synthetic_compare."""
    rep = ci2_reproduction(run_ci2_conventions(TABLE2, n_boot=500))
    best = rep["combinations"][0]
    assert (best["convention"], best["action_var"], best["trace_sigma_x"]) == (
        "retention/zero",
        "action_var_ensemble",
        "trace_sigma_x_ensemble",
    )
    assert best["figures_reproduced"] == rep["of"] == 7 and best["missed"] == []
    stated = [c for c in rep["combinations"] if c["convention"].startswith("stated")]
    assert all("action var, filtered" in c["missed"] for c in stated)  # 0.85 on the new value cannot
    from dataclasses import asdict

    c1 = ci1_reproduction(asdict(run_ci1(TABLE2, n_boot=500)))
    assert all(r["reproduces"] for r in c1)
    assert TABLE2.a_cl(10.0)[0, 1] == pytest.approx(10 * (0.68 - 0.93))


def test_the_3d_family_is_labelled_and_does_not_reproduce_the_peak_gain():
    rep = ci2_reproduction(run_ci2_conventions(SHEAR3D, rollouts=64, n_boot=100))
    g = [r for r in rep["figures"] if r["figure"] == "G_peak"]
    assert g and not g[0]["reproduces"] and g[0]["ours"] > 14
    assert "project's own" in SHEAR3D.label


def test_a_family_is_described_in_full_so_anyone_can_recompute_it():
    d = TABLE2.describe()
    for alpha, a in d["a_cl"].items():
        s = np.asarray(d["s_alpha"][alpha])
        assert np.allclose(a, s @ np.diag(d["lambda"]) @ np.linalg.inv(s))
    assert d["g"] == [0.0, 1.0] and d["sigma"] == 0.2 and d["x0"] == [0.0, 0.0]
    assert (d["horizon"], d["rollouts"], d["ci2_alpha"]) == (80, 512, 10.0)
    assert len(d["alphas"]) == paper.CI1_ALPHA_COUNT
    with pytest.raises(ValueError, match="unknown synthetic family 'x'; expected one of table2, shear3d"):
        get_family("x")


def test_synthetic_command_writes_both_protocols(tmp_path):
    import json

    from planar_quad_eval.protocols.synthetic.cli import main

    assert main(["--out", str(tmp_path), "--quick"]) == 0
    ci1 = json.loads((tmp_path / "ci1.json").read_text())
    assert set(ci1["families"]) == {"table2", "shear3d"} and set(ci1["family_specs"]) == set(ci1["families"])
    for fam in ci1["families"].values():
        assert len(fam["alphas"]) == 21 and max(fam["rho"]) - min(fam["rho"]) < 1e-12
    ci2 = json.loads((tmp_path / "ci2.json").read_text())
    for fam in ci2["families"].values():
        assert set(fam["conventions"]) == {"stated/raw", "stated/zero", "retention/raw", "retention/zero"}
        for r in fam["conventions"].values():
            assert r["white"]["g_peak"] == r["filtered"]["g_peak"]
    assert (tmp_path / "ci1.png").stat().st_size > 0 and (tmp_path / "ci2.png").stat().st_size > 0
