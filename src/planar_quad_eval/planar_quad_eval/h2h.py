"""The head-to-head: the suppressor against training-time smoothing, through the node graph.
No rclpy.

    ros2 run planar_quad_eval h2h --out DIR [--quick]          (or run_suite --only h2h)

Every training method (``policy_node.train.METHODS``) x training seed x deployment condition x
scenario x injected noise level is one fleet graph run with the CI-3 rollout protocol (3 seeds x
48 rollouts x 80 steps): the suppressor in ``command`` mode (the deployable layer) adds white
noise to the policy command and applies the condition's filter. Common random numbers: every
(seed, episode) has the same initial state and the same noise realisation under every method
and condition. Conditions: ``none`` (beta 1, the noise passes unfiltered), the smoother at beta
0.85, 0.5, 0.3, 0.15, and a second-order Butterworth low-pass at the -3 dB bandwidth of beta
0.3 (:func:`planar_quad_eval.sweep.smoother_cutoff_hz`). Policies are the shipped
``policy_node/policies/<method>_s<seed>/`` (``train_methods``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from planar_quad_eval.graph_run import GraphRunSpec
from planar_quad_eval.sweep import smoother_cutoff_hz

#: The smoother's betas of the deployment conditions, and the one the low-pass matches.
SMOOTHER_BETAS = (0.85, 0.5, 0.3, 0.15)
LOWPASS_BETA = 0.3
DT = 0.02


def conditions(dt: float = DT) -> dict[str, dict[str, Any]]:
    """The deployment conditions by name: ``beta`` (1 with a chain) and ``chain`` (None: the
    smoother at beta, the suppressor's default path)."""
    out: dict[str, dict[str, Any]] = {"none": {"beta": 1.0, "chain": None, "family": "none"}}
    for b in SMOOTHER_BETAS:
        out[f"smoother_{b:g}"] = {"beta": b, "chain": None, "family": "smoother"}
    fc = round(smoother_cutoff_hz(LOWPASS_BETA, dt), 6)
    out["butterworth"] = {
        "beta": 1.0,
        "chain": [{"type": "lowpass", "cutoff_hz": fc, "kind": "butterworth"}],
        "family": "butterworth",
        "cutoff_hz": fc,
    }
    return out


CONDITIONS = tuple(conditions())


def policy_root() -> Path:
    """Where the trained policies are: the installed share directory, else the source tree."""
    from policy_node.policies import shipped_policy_path

    return shipped_policy_path().parents[1]


def policy_folder(method: str, train_seed: int, root: Path | None = None) -> Path:
    """The folder of one trained policy (``<method>_s<seed>``)."""
    from policy_node.train_methods import policy_dir_name

    return (root or policy_root()) / policy_dir_name(method, train_seed)


def policy_params(method: str, train_seed: int, root: Path | None = None) -> dict[str, Any]:
    """The policy node's parameters of one trained policy: its TorchScript file and what its
    config.json asks the node for (``obs_command_beta`` of a ``ppo_filtered`` policy)."""
    folder = policy_folder(method, train_seed, root)
    absent = [f for f in ("policy.pt", "config.json") if not (folder / f).is_file()]
    if absent:
        raise FileNotFoundError(
            f"policy {folder.name} is missing ({folder}{'' if len(absent) == 2 else ': no ' + absent[0]}): "
            f"train it with `ros2 run policy_node train_methods --methods {method} --seeds {train_seed}`"
        )
    from policy_node.folders import read_config

    extra = read_config(folder).get("policy_params", {})
    return {"policy": "torchscript", "policy_file": str(folder / "policy.pt"), **extra}


def policy_problems(methods: list[str], train_seeds: list[int], root: Path | None) -> list[str]:
    """Why each trained policy a plan needs cannot run: each one's folder, config and policy file
    loaded now, before the first graph run (a bad one found later cost every run before it)."""
    from policy_node.policies import policy_from_params
    from quad_sim.scenarios import get_scenario

    problems = []
    for m in methods:
        for ts in train_seeds:
            try:
                policy_from_params(policy_params(m, ts, root), get_scenario("nominal_hover"))
            except (OSError, ValueError) as exc:  # missing, unreadable config, refused policy file
                problems.append(str(exc))
    return problems


@dataclass
class H2HPlan:
    """What the head-to-head runs (defaults: the full protocol)."""

    methods: list[str] = field(default_factory=lambda: _all_methods())
    train_seeds: list[int] = field(default_factory=lambda: [0, 1, 2])
    conditions: list[str] = field(default_factory=lambda: list(CONDITIONS))
    scenarios: list[str] = field(
        default_factory=lambda: ["nominal_hover", "heavy_payload", "agile_pitch", "payload_mismatch"]
    )
    noise_levels: list[float] = field(default_factory=lambda: [0.0, 0.1, 0.2])
    seeds: list[int] = field(default_factory=lambda: [0, 1, 2])
    rollouts: int = 48
    horizon: int = 80
    jobs: int = 2
    policy_root: str | None = None

    def __post_init__(self) -> None:
        unknown = [c for c in self.conditions if c not in CONDITIONS]
        if unknown:
            raise ValueError(f"condition(s) {unknown} unknown; expected among {', '.join(CONDITIONS)}")
        bad = [m for m in self.methods if m not in _all_methods()]
        if bad:
            raise ValueError(f"method(s) {bad} unknown; expected among {', '.join(_all_methods())}")

    def runs(self) -> list[dict[str, Any]]:
        """Every graph run, one per (method, training seed, condition, scenario, noise level)."""
        return [
            {
                "method": m,
                "train_seed": ts,
                "condition": c,
                "scenario": sc,
                "noise_level": nl,
                "same_as_nominal": False,
            }
            for m in self.methods
            for ts in self.train_seeds
            for c in self.conditions
            for sc in self.scenarios
            for nl in self.noise_levels
        ]

    def spec(self, run: dict[str, Any]) -> GraphRunSpec:
        cond = conditions()[run["condition"]]
        sup: dict[str, Any] = {
            "mode": "command",
            "beta": cond["beta"],
            "noise_kind": "white",
            "noise_std": float(run["noise_level"]),
        }
        if cond["chain"] is not None:
            sup["filter_chain"] = json.dumps(cond["chain"])
        root = Path(self.policy_root) if self.policy_root else None
        return GraphRunSpec.fleet_run(
            run["scenario"],
            self.seeds,
            self.rollouts,
            self.horizon,
            policy_params=policy_params(run["method"], run["train_seed"], root),
            suppressor=sup,
            condition=f"h2h:{run['method']}_s{run['train_seed']}:{run['condition']}",
        )

    def policy_problems(self) -> list[str]:
        """Why each trained policy the plan needs cannot run (:func:`policy_problems`)."""
        return policy_problems(
            self.methods, self.train_seeds, Path(self.policy_root) if self.policy_root else None
        )

    def missing_policies(self) -> list[str]:
        """The trained policies the plan needs that are not there."""
        root = Path(self.policy_root) if self.policy_root else None
        return [
            policy_folder(m, ts, root).name
            for m in self.methods
            for ts in self.train_seeds
            if not (policy_folder(m, ts, root) / "policy.pt").is_file()
        ]


def _all_methods() -> list[str]:
    from policy_node.methods import METHODS

    return list(METHODS)


def h2h_run_name(run: dict[str, Any]) -> str:
    """``<method>_s<seed>_<scen>_n<level>_<condition>``."""
    from quad_sim.scenarios import get_scenario

    return (
        f"{run['method']}_s{run['train_seed']}_"
        f"{get_scenario(run['scenario']).abbrev}_n{run['noise_level']:.2f}_{run['condition']}"
    )


#: The quick head-to-head (tests, run_suite --quick): two methods, one training seed, three
#: conditions, one plant, noise 0.2, 2 seeds x 4 rollouts x 40 steps: 6 graph runs.
QUICK = dict(
    methods=["ppo", "ppo_filtered"],
    train_seeds=[0],
    conditions=["none", "smoother_0.3", "butterworth"],
    scenarios=["nominal_hover"],
    noise_levels=[0.2],
    seeds=[0, 1],
    rollouts=4,
    horizon=40,
)
