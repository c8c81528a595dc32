"""The synthetic families of CI-1/CI-2, ``A_cl(alpha) = S(alpha) Lambda S(alpha)^-1``, each defined
once and reported in full so anyone can recompute it. No rclpy.

The paper prints rho = 0.93, T = 80, 512 rollouts, 21 alphas in [0, 10] and the Table II figures,
but not Lambda's other eigenvalues, S, G, W or x_0. Two families fill that in:

- ``table2`` (reproduces Table II): 2-D, ``Lambda = diag(0.93, l2)``, ``S(alpha) = [[1, alpha],
  [0, 1]]``, ``G = e2``, sigma 0.2, x_0 = 0, CI-2 at alpha = 10. Why each choice: the simplest
  shear (one off-diagonal entry, kappa(V) grows with alpha); G on the coordinate the shear couples
  into the first, so the transient is excited; sigma 0.2 because the paper's white applied-input
  variance is 0.0399 = 0.2^2 within sampling error; x_0 = 0 so the covariance is noise
  propagation alone; alpha = 10, the strongest shear of the CI-1 sweep. l2 is the one free
  number, set so that G_peak(A_cl(10)) is the paper's 5.55 (l2 = 0.67987 solves it; 0.68, the
  two-digit value, gives 5.549). Every other Table II figure is then a prediction, not a fit.
- ``shear3d`` (the project's own, kept for continuity): 3-D, ``Lambda = diag(0.93, 0.80, 0.60)``,
  ``S(alpha) = exp(alpha N)`` (upper shear with alpha^2/2 in the corner), ``G = e3``; its G_peak
  at alpha = 10 is 14.6, not the paper's 5.55.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import factorial
from typing import Any

import numpy as np

from planar_quad_eval import paper


def _alphas() -> tuple[float, ...]:
    return tuple(float(a) for a in np.linspace(0.0, paper.CI1_ALPHA_MAX, paper.CI1_ALPHA_COUNT))


@dataclass(frozen=True)
class Family:
    """One synthetic family: fixed eigenvalues, a shear that changes only eigenvector geometry,
    the disturbance channel and the Monte Carlo protocol."""

    key: str
    label: str
    eigenvalues: tuple[float, ...]
    g: tuple[float, ...]
    why: str
    sigma: float = 0.2
    horizon: int = paper.SYNTHETIC_HORIZON
    rollouts: int = paper.SYNTHETIC_ROLLOUTS
    ci2_alpha: float = paper.CI1_ALPHA_MAX
    alphas: tuple[float, ...] = field(default_factory=_alphas)

    @property
    def n(self) -> int:
        return len(self.eigenvalues)

    @property
    def g_vec(self) -> np.ndarray:
        return np.asarray(self.g, dtype=float)

    @property
    def x0(self) -> np.ndarray:
        """Every rollout starts here (the origin: the covariance is noise propagation alone)."""
        return np.zeros(self.n)

    def shear(self, alpha: float) -> np.ndarray:
        """``S(alpha) = exp(alpha N)``, N the upper shift: [[1, a], [0, 1]] in 2-D,
        [[1, a, a^2/2], [0, 1, a], [0, 0, 1]] in 3-D."""
        s = np.zeros((self.n, self.n))
        for k in range(self.n):
            s += alpha**k / factorial(k) * np.eye(self.n, k=k)
        return s

    def a_cl(self, alpha: float) -> np.ndarray:
        """``A_cl(alpha) = S Lambda S^-1``."""
        s = self.shear(alpha)
        return s @ np.diag(self.eigenvalues) @ np.linalg.inv(s)

    def describe(self) -> dict[str, Any]:
        """Everything needed to recompute the family's CI-1/CI-2, for the report."""
        return {
            "key": self.key,
            "label": self.label,
            "why": self.why,
            "lambda": list(self.eigenvalues),
            "g": list(self.g),
            "sigma": self.sigma,
            "w": self.sigma**2,
            "x0": self.x0.tolist(),
            "horizon": self.horizon,
            "rollouts": self.rollouts,
            "ci2_alpha": self.ci2_alpha,
            "alphas": list(self.alphas),
            "shear": "S(alpha) = exp(alpha N), N the upper shift matrix",
            "s_alpha": {f"{a:g}": self.shear(a).tolist() for a in self.alphas},
            "a_cl": {f"{a:g}": self.a_cl(a).tolist() for a in self.alphas},
        }


#: The second eigenvalue of ``table2``: G_peak(A_cl(10)) = 5.549, the paper's 5.55.
TABLE2_L2 = 0.68

TABLE2 = Family(
    key="table2",
    label="2-D shear fitted to Table II's G_peak (reproduces Table II)",
    eigenvalues=(paper.CI1_RHO, TABLE2_L2),
    g=(0.0, 1.0),
    why="simplest shear; G on the sheared coordinate; sigma^2 = the paper's white action "
    "variance; x0 = 0; l2 = 0.68 sets G_peak(alpha=10) to the paper's 5.55, nothing else is fitted",
)
SHEAR3D = Family(
    key="shear3d",
    label="3-D shear, the project's own (does not reproduce Table II)",
    eigenvalues=(paper.CI1_RHO, 0.80, 0.60),
    g=(0.0, 0.0, 1.0),
    why="the project's first reading of the paper (a 3-D upper shear); kept as a second family",
)
FAMILIES: dict[str, Family] = {f.key: f for f in (TABLE2, SHEAR3D)}


def get_family(key: str) -> Family:
    """A family by key; a clear error for an unknown one."""
    try:
        return FAMILIES[key]
    except KeyError:
        raise ValueError(f"unknown synthetic family {key!r}; expected one of {', '.join(FAMILIES)}") from None
