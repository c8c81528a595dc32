"""The two-share reading of CI-3's reductions: one filter, every noise level. No rclpy.

The applied-input variance of a rollout at noise std s is a noise-independent share ``V0`` (the
policy's answer to the initial state, low-frequency, passed by the smoother almost untouched)
plus a noise-driven share ``c s^2`` that the smoother scales by one ratio r. The reduction is then

    R(s) = (1 - r) k s^2 / (1 + k s^2),   k = c / V0,

and the noise-independent share of the white run's variance is ``1 / (1 + k s^2)``, which the
noise-0 runs measure directly: ``V_white(0) / V_white(s)``. For white injected noise r would
be the filter's ratio ``beta / (2 - beta)``; the fitted r is read back as that beta
(``beta_equivalent``), which is how one fixed beta explains every noise level.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def reduction_model(s: np.ndarray | float, r: float, k: float) -> np.ndarray:
    """``R(s)`` in percent."""
    s2 = np.asarray(s, dtype=float) ** 2
    return 100.0 * (1.0 - r) * k * s2 / (1.0 + k * s2)


def noise_independent_share(s: np.ndarray | float, k: float) -> np.ndarray:
    """The share ``1 / (1 + k s^2)`` of the white run's variance that noise does not drive."""
    return 1.0 / (1.0 + k * np.asarray(s, dtype=float) ** 2)


def fit(levels: list[float], reductions_pct: list[float]) -> dict[str, Any]:
    """Least-squares (r, k) of :func:`reduction_model` to reductions at noise levels > 0; an
    ``error`` instead when fewer than two levels are given (two parameters)."""
    from scipy.optimize import least_squares

    pts = [
        (float(s), float(v)) for s, v in zip(levels, reductions_pct, strict=True) if s > 0 and np.isfinite(v)
    ]
    if len(pts) < 2:
        return {"error": f"needs reductions at two or more noise levels > 0, got {len(pts)}"}
    s = np.array([p[0] for p in pts])
    y = np.array([p[1] for p in pts])

    def resid(p: np.ndarray) -> np.ndarray:
        return reduction_model(s, p[0], np.exp(p[1])) - y

    best = min(
        (
            least_squares(resid, [r0, np.log(k0)], bounds=([0.0, -20.0], [1.0, 20.0]))
            for r0 in (0.1, 0.5)
            for k0 in (10.0, 300.0)
        ),
        key=lambda res: res.cost,
    )
    r, k = float(best.x[0]), float(np.exp(best.x[1]))
    res = reduction_model(s, r, k) - y
    return {
        "r": r,
        "k": k,
        "beta_equivalent": 2 * r / (1 + r),
        "levels": s.tolist(),
        "reductions_pct": y.tolist(),
        "fitted_pct": reduction_model(s, r, k).tolist(),
        "residuals_pct": res.tolist(),
        "max_abs_residual_pct": float(np.max(np.abs(res))),
        # the form only describes reductions it can reach (0 <= R < 100): more than a point of
        # residual says the data are not a two-share pattern (e.g. a filter that destabilises)
        "describes_data": bool(np.max(np.abs(res)) <= 1.0),
        "noise_independent_share": noise_independent_share(s, k).tolist(),
    }


def measured_shares(rows: list[dict[str, Any]], mode: str, tag: str) -> dict[str, Any]:
    """``V_white(0) / V_white(s)`` of the action variance from the white runs, per seed the mean
    over scenarios, then mean +- std over seeds, at each noise level > 0 (one mode and beta tag's
    rows, each carrying its white run's means)."""
    white = {
        (r["scenario"], r["seed"], r["noise_level"]): r["white"]["action_var"]
        for r in rows
        if r["mode"] == mode and r["beta_tag"] == tag
    }
    out: dict[str, Any] = {}
    for s in sorted({k[2] for k in white if k[2] > 0}):
        per_seed = []
        for seed in sorted({k[1] for k in white}):
            v = [
                white[(sc, seed, 0.0)] / white[(sc, seed, s)]
                for (sc, sd, lv) in white
                if sd == seed and lv == s and (sc, seed, 0.0) in white
            ]
            if v:
                per_seed.append(float(np.mean(v)))
        if per_seed:
            a = np.asarray(per_seed)
            out[f"{s:g}"] = {"mean": float(a.mean()), "std": float(a.std(ddof=1)) if a.size > 1 else 0.0}
    return out
