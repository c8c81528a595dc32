"""The sweep: the paper's smoother over beta in (0, 1] and the other filter families at
comparable bandwidth, through the graph, over scenarios, white and OU noise and seeds. No rclpy.

    ros2 run planar_quad_eval sweep --out DIR [--quick]      (or run_suite --only sweep)

Every run is a CI-3-style graph run (the nominal policy, fleet mode, the same seeds), injection
mode by default, so the sweep's beta 0.85 and 0.15 points with white noise are exactly CI-3's
conditions. A family member is a ``filter_chain`` (beta 1 in the labels, the condition label
``chain:<name>``); its bandwidth is the -3 dB frequency of the smoother it stands beside
(:func:`suppressor_node.filters.smoother_cutoff_hz`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from planar_quad_eval.graph.spec import GraphRunSpec
from planar_quad_eval.protocols.ci3.plan import run_name
from quad_sim.scenarios import SCENARIO_KEYS
from suppressor_node.conditions import DeploymentCondition
from suppressor_node.filters import smoother_cutoff_hz

#: beta values of the smoother sweep (plus white, beta 1), denser near 0.
BETAS = (0.02, 0.04, 0.07, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.85, 0.95)
#: The smoothers whose -3 dB bandwidth the other families are set to.
FAMILY_BETAS = (0.05, 0.15, 0.4)
FAMILIES = ("butterworth", "critical")
#: Noise kinds of the sweep: white, and OU with this per-step correlation.
OU_CORRELATION = 0.9


@dataclass(frozen=True)
class SweepCondition:
    """A filter of the sweep and its bandwidth: the -3 dB frequency of the smoother it is (or
    stands beside); None for the unsuppressed path and a smoother that never falls to -3 dB."""

    condition: DeploymentCondition
    bandwidth_hz: float | None = None

    @property
    def white(self) -> bool:
        return self.condition.family == "white"

    @property
    def label(self) -> str:
        """The condition label a run records: ``white``, ``filtered`` (the smoother, told apart
        by its beta, as in CI-3) or ``chain:<name>`` (a family member, beta 1)."""
        if self.white:
            return "white"
        return f"chain:{self.condition.name}" if self.condition.chain else "filtered"

    def to_json(self) -> dict[str, Any]:
        c = self.condition
        out = {"name": c.name, "family": c.family, "beta": c.beta, "chain": c.stages()}
        return out if self.white else out | {"bandwidth_hz": self.bandwidth_hz}


#: The unsuppressed condition every filtered point is paired with.
WHITE = SweepCondition(DeploymentCondition.unfiltered("white", "white"))


@dataclass(frozen=True)
class SweepRun:
    """One sweep graph run: the plant, the noise (kind and level), the mode and the filter."""

    scenario: str
    noise_kind: str
    noise_level: float
    mode: str
    filter: SweepCondition

    def to_json(self) -> dict[str, Any]:
        c = self.filter.condition
        return {
            "scenario": self.scenario,
            "noise_kind": self.noise_kind,
            "noise_level": self.noise_level,
            "mode": self.mode,
            "beta_tag": "white" if self.filter.white else c.name,
            "beta": c.beta,
            "condition": self.filter.to_json(),
            "policy_set": "nominal",
            "same_as_nominal": False,
        }


@dataclass
class SweepPlan:
    """What the sweep runs (defaults: the full sweep)."""

    scenarios: list[str] = field(default_factory=lambda: list(SCENARIO_KEYS))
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

    def load_policy(self, scenario: str):
        """The raw controller of every run (the nominal policy, as in CI-3)."""
        from policy_node.policies import load_policy
        from quad_sim.scenarios import get_scenario

        return load_policy("torchscript", get_scenario(scenario), None)

    def conditions(self) -> list[SweepCondition]:
        """Every filtered condition: the smoother at each beta, then each family at the -3 dB
        bandwidth of each family beta's smoother."""
        out = []
        for b in self.betas:
            try:
                bw: float | None = smoother_cutoff_hz(b, self.dt)
            except ValueError:
                bw = None
            out.append(SweepCondition(DeploymentCondition.smoother(b, f"smoother_b{b:g}"), bw))
        for b in self.family_betas:
            fc = smoother_cutoff_hz(b, self.dt)
            for fam in self.families:
                out.append(
                    SweepCondition(DeploymentCondition.lowpass(fam, round(fc, 6), f"{fam}_{fc:.3g}Hz"), fc)
                )
        return out

    def runs(self) -> list[SweepRun]:
        """Per scenario: a noise-0 run (injection mode at noise 0 is the same for every
        condition), and per noise kind the white run and every condition."""
        out = []
        for sc in self.scenarios:
            out.append(self._run(sc, "white", 0.0, WHITE))
            for nk in self.noise_kinds:
                out.append(self._run(sc, nk, self.noise_std, WHITE))
                for c in self.conditions():
                    out.append(self._run(sc, nk, self.noise_std, c))
        return out

    def _run(self, sc: str, nk: str, level: float, cond: SweepCondition) -> SweepRun:
        return SweepRun(sc, nk, level, "injection" if cond.white else self.mode, cond)

    def spec(self, run: SweepRun) -> GraphRunSpec:
        """The run's fleet spec: the nominal policy, the sweep's noise kind and filter."""
        sup = run.filter.condition.run_params(run.mode, run.noise_kind, run.noise_level)
        if run.noise_kind == "ou":
            sup["noise_correlation"] = OU_CORRELATION
        return GraphRunSpec.fleet_run(
            run.scenario,
            self.seeds,
            self.rollouts,
            self.horizon,
            policy_params={"policy": "torchscript"},
            suppressor=sup,
            condition=run.filter.label,
        )

    def name(self, run: SweepRun) -> str:
        """``<scen>_<noise kind>_n<level>_<condition>``."""
        base = run_name(run.scenario, run.noise_level, run.mode, run.filter.condition.name)
        level = f"_n{run.noise_level:.2f}"
        return base.replace(level, f"_{run.noise_kind}{level}", 1)
