"""CI-1 and CI-2 on every synthetic family (:func:`run_synthetic`), and which convention
reproduces which Table II figure: every CI-1/CI-2 figure of the paper beside ours under each
beta reading, filter start and definition, with the Monte Carlo tolerance. No rclpy.

Tolerance of a CI-2 figure: the paper's value and ours are two independent estimates by the same
protocol (same T, rollouts, sigma), so their difference has standard error ``sqrt(2) SE`` (SE of
ours, from the rollouts); a figure is reproduced when ``|ours - paper| <= 1.96 sqrt(2) SE`` plus
half a unit of the paper's last printed digit. An exact value (the stationary dlyap trace,
G_peak) has no error of its own: its tolerance is ``1.96 SE`` of the estimate the paper's figure
would be (the ensemble one) plus the rounding. A CI-1 correlation is reproduced when the paper's
value lies inside our 95 % bootstrap CI over the 21 alphas.
"""

from __future__ import annotations

import time
from dataclasses import asdict
from itertools import product
from typing import Any

import numpy as np

from planar_quad_eval import paper
from planar_quad_eval.protocols.synthetic.family import FAMILIES, TABLE2
from planar_quad_eval.protocols.synthetic.plan import run_ci1, run_ci2_conventions
from suppressor_node.core import beta_for_variance_ratio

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


def run_synthetic(quick: bool, seed: int) -> dict[str, Any]:
    """CI-1 and CI-2 (every beta reading and filter start) on each family, each compared with
    Table II; quick: 64 rollouts and 200 bootstrap resamples instead of 512 and 2000."""
    rollouts, n_boot = (64, 200) if quick else (None, 2000)
    ci1: dict[str, Any] = {}
    ci2: dict[str, Any] = {}
    for key, fam in FAMILIES.items():
        t0 = time.perf_counter()
        r1 = asdict(run_ci1(fam, seed, rollouts=rollouts, n_boot=n_boot))
        d1 = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in r1.items()}
        ev = np.asarray(r1["eigenvalues"])
        d1.update(
            {
                "rollouts": rollouts or fam.rollouts,
                "horizon": fam.horizon,
                "eigenvalues_spread": float(np.ptp(ev, axis=0).max()),
                "rho_spread": float(np.ptp(r1["rho"])),
            }
        )
        d1["reproduction"] = ci1_reproduction(d1)
        t1 = time.perf_counter()
        conv = run_ci2_conventions(fam, seed, rollouts=rollouts, n_boot=n_boot)
        ci1[key] = {**d1, "wall_s": round(t1 - t0, 3)}
        ci2[key] = {
            "conventions": conv,
            "reproduction": ci2_reproduction(conv),
            "wall_s": round(time.perf_counter() - t1, 3),
        }
    return {
        "families": {k: f.describe() for k, f in FAMILIES.items()},
        "reproducing_family": TABLE2.key,
        "ci1": {
            "families": ci1,
            "paper": {
                "corr_trace": paper.CI1_CORR_TRACE,
                "corr_trace_ci": paper.CI1_CORR_TRACE_CI,
                "corr_gpeak": paper.CI1_CORR_GPEAK,
                "corr_gpeak_ci": paper.CI1_CORR_GPEAK_CI,
            },
        },
        "ci2": {
            "families": ci2,
            "definitions": DEFINITIONS,
            "beta_readings": dict(paper.BETA_READINGS),
            "paper": {
                "beta": paper.BETA,
                "action_var": paper.CI2_ACTION_VAR,
                "trace_sigma_x": paper.CI2_TRACE_SIGMA_X,
                "j_peak": paper.CI2_J_PEAK,
                "g_peak": paper.CI2_G_PEAK,
            },
            # a labelled diagnostic, not a protocol condition: the beta whose white-noise ratio
            # alone would give the paper's action-variance ratio
            "implied_beta_diagnostic": beta_for_variance_ratio(
                paper.CI2_ACTION_VAR[1] / paper.CI2_ACTION_VAR[0]
            ),
        },
    }
