"""The two-share fit: one filter ratio explains the paper's CI-3 reductions at every level."""

import numpy as np
import pytest

from planar_quad_eval import paper
from planar_quad_eval.protocols.ci3.two_share import (
    fit,
    measured_shares,
    noise_independent_share,
    reduction_model,
)


def test_the_papers_action_variance_reductions_fit_one_ratio_within_005_points():
    levels = sorted(paper.CI3_REDUCTIONS)
    f = fit(levels, [paper.CI3_REDUCTIONS[s][0] for s in levels])
    assert f["r"] == pytest.approx(0.076, abs=0.001) and f["beta_equivalent"] == pytest.approx(
        0.14, abs=0.005
    )
    assert f["max_abs_residual_pct"] < 0.05
    c = fit(levels, [paper.CI3_REDUCTIONS[s][1] for s in levels])
    assert c["r"] == pytest.approx(0.24, abs=0.01) and c["max_abs_residual_pct"] < 0.05


def test_the_fit_recovers_the_parameters_it_was_made_from_and_refuses_one_level():
    s = [0.05, 0.1, 0.2, 0.3]
    f = fit(s, list(reduction_model(np.array(s), 0.3, 50.0)))
    assert (f["r"], f["k"]) == pytest.approx((0.3, 50.0), rel=1e-6)
    assert noise_independent_share(0.0, 50.0) == 1.0
    assert fit([0.0, 0.2], [0.0, 80.0]) == {
        "error": "needs reductions at two or more noise levels > 0, got 1"
    }


def test_measured_share_is_the_noise_0_variance_over_the_noisy_one():
    def row(sc, seed, nl, v):
        return {
            "scenario": sc,
            "seed": seed,
            "noise_level": nl,
            "mode": "injection",
            "beta_tag": "stated",
            "white": {"action_var": v},
        }

    rows = [
        row("a", 0, 0.0, 1.0),
        row("a", 0, 0.2, 4.0),
        row("b", 0, 0.0, 1.0),
        row("b", 0, 0.2, 2.0),
        row("a", 1, 0.0, 1.0),
        row("a", 1, 0.2, 4.0),
        row("b", 1, 0.0, 1.0),
        row("b", 1, 0.2, 4.0),
    ]
    out = measured_shares(rows, "injection", "stated")
    assert out["0.2"]["mean"] == pytest.approx((0.375 + 0.25) / 2)
    assert out["0.2"]["std"] == pytest.approx(np.std([0.375, 0.25], ddof=1))


def test_reductions_the_form_cannot_reach_are_said_not_to_fit():
    f = fit([0.05, 0.1, 0.2], [-1141.75, -692.81, -261.55])  # command mode at beta 0.15
    assert not f["describes_data"]
    levels = sorted(paper.CI3_REDUCTIONS)
    assert fit(levels, [paper.CI3_REDUCTIONS[s][0] for s in levels])["describes_data"]
