"""The sweep: the paper's smoother over beta in (0, 1] and the other filter families at
comparable bandwidth, through the graph, over scenarios, white and OU noise and seeds. No rclpy.

    ros2 run planar_quad_eval sweep --out DIR [--quick]      (or run_suite --only sweep)

Every run is a CI-3 graph run (:class:`planar_quad_eval.ci3.CI3Plan` builds its spec), injection
mode by default, so the sweep's beta 0.85 and 0.15 points with white noise are exactly CI-3's
conditions. A family member is a ``filter_chain`` (beta 1 in the labels, the condition label
``chain:<name>``); its bandwidth is the -3 dB frequency of the smoother it stands beside
(:func:`smoother_cutoff_hz`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planar_quad_eval.ci3 import CI3Plan, run_name
from planar_quad_eval.graph_run import GraphRunSpec

#: beta values of the smoother sweep (plus white, beta 1), denser near 0.
BETAS = (0.02, 0.04, 0.07, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.85, 0.95)
#: The smoothers whose -3 dB bandwidth the other families are set to.
FAMILY_BETAS = (0.05, 0.15, 0.4)
FAMILIES = ("butterworth", "critical")
#: Noise kinds of the sweep: white, and OU with this per-step correlation.
OU_CORRELATION = 0.9


#: The unsuppressed condition every filtered point is paired with.
WHITE: dict[str, Any] = {"name": "white", "family": "white", "beta": 1.0, "chain": None}


def condition_label(cond: dict[str, Any]) -> str:
    """The condition label a run records: ``white``, ``filtered`` (the smoother, told apart by
    its beta, as in CI-3) or ``chain:<name>`` (a family member, beta 1)."""
    if cond["family"] == "white":
        return "white"
    return f"chain:{cond['name']}" if cond["chain"] is not None else "filtered"


def smoother_cutoff_hz(beta: float, dt: float) -> float:
    """The -3 dB frequency of ``y = (1 - beta) y_prev + beta x`` at step ``dt``: ``cos w = 1 -
    beta^2 / (2 (1 - beta))``; ValueError when the smoother never falls to -3 dB (beta > 2/3:
    its gain at Nyquist is ``beta / (2 - beta)``)."""
    c = 1.0 - beta**2 / (2.0 * (1.0 - beta)) if beta < 1 else -np.inf
    if c < -1.0:
        raise ValueError(
            f"beta={beta}: the smoother never falls to -3 dB (least gain {beta / (2 - beta):.3f})"
        )
    return float(np.arccos(c) / (2.0 * np.pi * dt))


@dataclass
class SweepPlan:
    """What the sweep runs (defaults: the full sweep)."""

    scenarios: list[str] = field(
        default_factory=lambda: ["nominal_hover", "heavy_payload", "agile_pitch", "payload_mismatch"]
    )
    noise_kinds: list[str] = field(default_factory=lambda: ["white", "ou"])
    noise_std: float = 0.2
    seeds: list[int] = field(default_factory=lambda: [0, 1, 2])
    rollouts: int = 48
    horizon: int = 80
    betas: list[float] = field(default_factory=lambda: list(BETAS))
    family_betas: list[float] = field(default_factory=lambda: list(FAMILY_BETAS))
    families: list[str] = field(default_factory=lambda: list(FAMILIES))
    mode: str = "injection"
    dt: float = 0.02
    jobs: int = 2

    def ci3(self) -> CI3Plan:
        return CI3Plan(
            scenarios=list(self.scenarios),
            noise_levels=[self.noise_std],
            seeds=list(self.seeds),
            rollouts=self.rollouts,
            horizon=self.horizon,
            modes=[self.mode],
            jobs=self.jobs,
        )

    def conditions(self) -> list[dict[str, Any]]:
        """Every filtered condition: ``name``, ``family``, ``beta``, ``chain`` (None: the
        smoother at beta), ``bandwidth_hz`` (None when the smoother has no -3 dB point)."""
        out = []
        for b in self.betas:
            try:
                bw: float | None = smoother_cutoff_hz(b, self.dt)
            except ValueError:
                bw = None
            out.append(
                {
                    "name": f"smoother_b{b:g}",
                    "family": "smoother",
                    "beta": b,
                    "chain": None,
                    "bandwidth_hz": bw,
                }
            )
        for b in self.family_betas:
            fc = smoother_cutoff_hz(b, self.dt)
            for fam in self.families:
                chain = [{"type": "lowpass", "cutoff_hz": round(fc, 6), "kind": fam}]
                name = f"{fam}_{fc:.3g}Hz"
                out.append({"name": name, "family": fam, "beta": 1.0, "chain": chain, "bandwidth_hz": fc})
        return out

    def runs(self) -> list[dict[str, Any]]:
        """Per scenario: a noise-0 run (injection mode at noise 0 is the same for every
        condition), and per noise kind the white run and every condition."""
        out = []
        for sc in self.scenarios:
            out.append(self._run(sc, "white", 0.0, WHITE))
            for nk in self.noise_kinds:
                out.append(
                    self._run(
                        sc,
                        nk,
                        self.noise_std,
                        WHITE,
                    )
                )
                for c in self.conditions():
                    out.append(self._run(sc, nk, self.noise_std, c))
        return out

    def _run(self, sc: str, nk: str, level: float, cond: dict[str, Any]) -> dict[str, Any]:
        white = cond["family"] == "white"
        tag = "white" if white else cond["name"]
        return {
            "scenario": sc,
            "noise_kind": nk,
            "noise_level": level,
            "mode": "injection" if white else self.mode,
            "beta_tag": tag,
            "beta": cond["beta"],
            "condition": cond,
            "policy_set": "nominal",
            "same_as_nominal": False,
        }

    def spec(self, run: dict[str, Any]) -> GraphRunSpec:
        """The CI-3 spec of the run, with the sweep's noise kind and chain."""
        spec = self.ci3().spec(run)
        sup = dict(spec.suppressor or {})
        if run["noise_kind"] == "ou":
            sup.update(noise_kind="ou", noise_correlation=OU_CORRELATION)
        cond = run["condition"]
        if cond["chain"] is not None:
            sup["filter_chain"] = json.dumps(cond["chain"])
        spec.condition = condition_label(cond)
        spec.suppressor = sup
        return spec


def sweep_run_name(run: dict[str, Any]) -> str:
    """``<scen>_<noise kind>_n<level>_<condition>``."""
    base = run_name({**run, "beta_tag": run["condition"]["name"]})
    return base.replace(f"_n{run['noise_level']:.2f}", f"_{run['noise_kind']}_n{run['noise_level']:.2f}", 1)
