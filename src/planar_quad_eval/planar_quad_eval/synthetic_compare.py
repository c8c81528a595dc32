"""Which convention reproduces which Table II figure: every CI-1/CI-2 figure of the paper beside
ours under each beta reading, filter start and definition, with the Monte Carlo tolerance. No
rclpy.

Tolerance of a CI-2 figure: the paper's value and ours are two independent estimates by the same
protocol (same T, rollouts, sigma), so their difference has standard error ``sqrt(2) SE`` (SE of
ours, from the rollouts); a figure is reproduced when ``|ours - paper| <= 1.96 sqrt(2) SE`` plus
half a unit of the paper's last printed digit. An exact value (the stationary dlyap trace,
G_peak) has no error of its own: its tolerance is ``1.96 SE`` of the estimate the paper's figure
would be (the ensemble one) plus the rounding. A CI-1 correlation is reproduced when the paper's
value lies inside our 95 % bootstrap CI over the 21 alphas.
"""

from __future__ import annotations

from itertools import product
from typing import Any

import numpy as np

from planar_quad_eval import paper

#: (figure, paper value, decimals printed, side, the definitions that could have produced it).
CI2_FIGURES: tuple[tuple[str, float, int, str, tuple[str, ...]], ...] = (
    ("action var, white", paper.CI2_ACTION_VAR[0], 4, "white", ("action_var", "action_var_ensemble")),
    ("action var, filtered", paper.CI2_ACTION_VAR[1], 5, "filtered", ("action_var", "action_var_ensemble")),
    (
        "tr Sigma_x, white",
        paper.CI2_TRACE_SIGMA_X[0],
        2,
        "white",
        ("trace_sigma_x", "trace_sigma_x_ensemble", "trace_sigma_x_stationary"),
    ),
    (
        "tr Sigma_x, filtered",
        paper.CI2_TRACE_SIGMA_X[1],
        2,
        "filtered",
        ("trace_sigma_x", "trace_sigma_x_ensemble", "trace_sigma_x_stationary"),
    ),
    ("J_peak, white", paper.CI2_J_PEAK[0], 2, "white", ("j_peak",)),
    ("J_peak, filtered", paper.CI2_J_PEAK[1], 2, "filtered", ("j_peak",)),
    ("G_peak", paper.CI2_G_PEAK[0], 2, "white", ("g_peak",)),
)
#: What each definition key means, for the report.
DEFINITIONS = {
    "action_var": "per-rollout variance over time, mean over rollouts",
    "action_var_ensemble": "variance across rollouts at each step, mean over steps",
    "trace_sigma_x": "paper's formula: per-rollout time average, mean over rollouts",
    "trace_sigma_x_ensemble": "covariance across rollouts at the horizon t = T",
    "trace_sigma_x_stationary": "stationary dlyap value",
    "j_peak": "mean over rollouts of max_t ||x_t||",
    "g_peak": "sup_k ||A_cl^k||_2",
}


def _check(ours: dict[str, Any], key: str, value: float, decimals: int) -> dict[str, Any]:
    """One figure against one of our values, with the tolerance of the module docstring."""
    half = 0.5 * 10.0**-decimals
    if key == "g_peak":
        se, paper_only = 0.0, True
    elif key == "trace_sigma_x_stationary":
        se, paper_only = ours["trace_sigma_x_ensemble_se"], True
    else:
        se, paper_only = ours[f"{key}_se"], False
    tol = 1.96 * se * (1.0 if paper_only else np.sqrt(2.0)) + half
    diff = ours[key] - value
    return {
        "definition": key,
        "ours": ours[key],
        "se": se,
        "tolerance": float(tol),
        "z": float(diff / (se * (1.0 if paper_only else np.sqrt(2.0)))) if se > 0 else None,
        "reproduces": bool(abs(diff) <= tol),
    }


def ci2_reproduction(conventions: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Every CI-2 figure under every convention and definition; and the combinations (beta
    reading/start, action-variance definition, tr Sigma definition) that reproduce all of them."""
    rows = []
    for name, value, decimals, side, keys in CI2_FIGURES:
        for conv, res in conventions.items():
            if side == "white" and conv != next(iter(conventions)):
                continue  # the white input is the same under every convention
            for key in keys:
                rows.append(
                    {
                        "figure": name,
                        "paper": value,
                        "convention": "any" if side == "white" else conv,
                        **_check(res[side], key, value, decimals),
                    }
                )
    ok = {(r["figure"], r["convention"], r["definition"]) for r in rows if r["reproduces"]}
    combos = []
    for conv, av, tr in product(conventions, CI2_FIGURES[0][4], CI2_FIGURES[2][4]):
        need = [
            ("action var, white", "any", av),
            ("action var, filtered", conv, av),
            ("tr Sigma_x, white", "any", tr),
            ("tr Sigma_x, filtered", conv, tr),
            ("J_peak, white", "any", "j_peak"),
            ("J_peak, filtered", conv, "j_peak"),
            ("G_peak", "any", "g_peak"),
        ]
        combos.append(
            {
                "convention": conv,
                "action_var": av,
                "trace_sigma_x": tr,
                "figures_reproduced": sum(n in ok for n in need),
                "missed": [n[0] for n in need if n not in ok],
            }
        )
    combos.sort(key=lambda c: -c["figures_reproduced"])
    return {"figures": rows, "combinations": combos, "of": len(CI2_FIGURES), "definitions": DEFINITIONS}


def ci1_reproduction(d1: dict[str, Any]) -> list[dict[str, Any]]:
    """CI-1's two correlations, each tr Sigma definition, against the paper's."""
    out = []
    for key, pkey in (
        ("corr_trace", paper.CI1_CORR_TRACE),
        ("corr_trace_ensemble", paper.CI1_CORR_TRACE),
        ("corr_trace_stationary", paper.CI1_CORR_TRACE),
        ("corr_gpeak", paper.CI1_CORR_GPEAK),
    ):
        lo, hi = d1[f"{key}_ci"]
        out.append(
            {
                "figure": "corr(kappa, G_peak)" if key == "corr_gpeak" else "corr(kappa, tr Sigma_x)",
                "definition": key,
                "paper": pkey,
                "ours": d1[key],
                "ci95": (lo, hi),
                "reproduces": bool(lo <= pkey <= hi),
            }
        )
    return out
