"""A deployment condition: a named filter in front of the plant, as the suppressor runs it. No
rclpy.

The one mapping from "which filter does this condition mean" to the suppressor's parameters
(what a graph run gives the suppressor node) and to the filter's linear form (what the
linearised loop uses), both through the suppressor's own :class:`~suppressor_node.core.SuppressorConfig`:

>>> c = DeploymentCondition.lowpass("butterworth", 3.0)
>>> c.suppressor_params()
{'beta': 1.0, 'filter_chain': '[{"type": "lowpass", "cutoff_hz": 3.0, "kind": "butterworth"}]'}
>>> c.state_space(dim=2, dt=0.02).a.shape
(4, 4)
>>> round(DeploymentCondition.smoother(0.3).cutoff_hz(0.02), 4)
2.8689
>>> DeploymentCondition.unfiltered().state_space(2, 0.02).a.shape
(0, 0)
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from suppressor_node.chain import FilterChain
from suppressor_node.core import SuppressorConfig
from suppressor_node.filters import StateSpace, smoother_cutoff_hz

#: The smoother's betas of the protocols' deployment conditions, and the one their low-pass matches.
SMOOTHER_BETAS = (0.85, 0.5, 0.3, 0.15)
LOWPASS_BETA = 0.3


@dataclass(frozen=True)
class DeploymentCondition:
    """``name``; ``family`` (``none``/``white``: unfiltered, ``smoother``, or a chain's family,
    e.g. ``butterworth``); ``beta`` (the smoother's, 1 with a chain); ``chain``: the
    ``filter_chain`` stages as JSON text, empty for the smoother at ``beta``."""

    name: str
    family: str
    beta: float = 1.0
    chain: str = ""

    @classmethod
    def unfiltered(cls, name: str = "none", family: str = "none") -> DeploymentCondition:
        """The noise (or the command) passes unfiltered: beta 1, no chain."""
        return cls(name, family)

    @classmethod
    def smoother(cls, beta: float, name: str | None = None) -> DeploymentCondition:
        """The paper's smoother at ``beta`` (the suppressor's default path)."""
        return cls(name or f"smoother_{beta:g}", "smoother", float(beta))

    @classmethod
    def lowpass(cls, kind: str, cutoff_hz: float, name: str | None = None) -> DeploymentCondition:
        """A second-order low-pass (``butterworth`` or ``critical``) at ``cutoff_hz``."""
        stages = [{"type": "lowpass", "cutoff_hz": cutoff_hz, "kind": kind}]
        return cls(name or kind, kind, 1.0, json.dumps(stages))

    @property
    def filtered(self) -> bool:
        return bool(self.chain) or self.beta < 1.0

    def stages(self) -> list[dict[str, Any]] | None:
        """The chain's stages (None: the smoother at ``beta``, no chain)."""
        return json.loads(self.chain) if self.chain else None

    def suppressor_params(self) -> dict[str, Any]:
        """The suppressor node's parameters for this filter (``beta``, and ``filter_chain``)."""
        return {"beta": float(self.beta)} | ({"filter_chain": self.chain} if self.chain else {})

    def run_params(self, mode: str, noise_kind: str, noise_std: float) -> dict[str, Any]:
        """The suppressor node's parameters of a run under this filter: its mode, the filter and
        the injected noise."""
        return {
            "mode": mode,
            **self.suppressor_params(),
            "noise_kind": noise_kind,
            "noise_std": float(noise_std),
        }

    def config(self, dim: int, dt: float) -> SuppressorConfig:
        """The suppressor's configuration of this filter for ``dim`` axes at step ``dt``."""
        return SuppressorConfig(beta=float(self.beta), dim=dim, chain=self.chain, step_period=dt)

    def filter_chain(self, dim: int, dt: float) -> FilterChain:
        """A fresh chain, as the suppressor builds it (:meth:`SuppressorConfig.make_chain`)."""
        return self.config(dim, dt).make_chain()

    def state_space(self, dim: int, dt: float) -> StateSpace:
        """The filter's linear stages in series (the identity, with no state, when unfiltered)."""
        return self.filter_chain(dim, dt).state_space()

    def cutoff_hz(self, dt: float) -> float | None:
        """The -3 dB frequency: a low-pass's own, the smoother's at ``beta`` (None when it never
        falls to -3 dB, or unfiltered)."""
        for s in self.stages() or []:
            if s.get("type") == "lowpass":
                return float(s["cutoff_hz"])
        if self.chain or self.beta >= 1.0:
            return None
        try:
            return smoother_cutoff_hz(self.beta, dt)
        except ValueError:
            return None


def standard_conditions(
    dt: float, betas: tuple[float, ...] = SMOOTHER_BETAS, lowpass_beta: float = LOWPASS_BETA
) -> dict[str, DeploymentCondition]:
    """The protocols' deployment conditions by name, at control period ``dt``: unfiltered
    (``none``), the smoother at each of ``betas``, and a second-order Butterworth low-pass at the
    -3 dB bandwidth of the smoother at ``lowpass_beta`` (``butterworth``)."""
    out = {"none": DeploymentCondition.unfiltered()}
    for b in betas:
        c = DeploymentCondition.smoother(b)
        out[c.name] = c
    out["butterworth"] = DeploymentCondition.lowpass(
        "butterworth", round(smoother_cutoff_hz(lowpass_beta, dt), 6)
    )
    return out
