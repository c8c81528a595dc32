"""The analysis report's rows as typed records; :mod:`analyzer_node.reporting.jsonio` writes them.

One record per thing the report says: a bag read (:class:`BagRecord`), a run condition with
its metrics (:class:`Group`), a filtered-vs-white pairing (:class:`Reduction`). The per-episode
values the pairing needs stay in the analysis (:mod:`analyzer_node.graph_bags.analysis`), not in these.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass
class MetricStats:
    """Mean over episodes and its percentile-bootstrap 95% CI."""

    mean: float
    ci95: list[float]


@dataclass
class BagRecord:
    """What reading one bag gave."""

    bag: str
    episodes: int
    messages: int
    recovered: bool  # read from the raw MCAP stream because the bag was damaged
    error: str
    incomplete_episodes: list[int]


@dataclass
class Group:
    """One run condition: its labels, its episodes' metrics, the surrogate fitted to them."""

    scenario: str
    noise_kind: str
    noise_level: float
    beta: float
    suppressor_mode: str
    condition: str
    policy: str
    seed: int
    n_episodes: int
    aborted_episodes: list[int]
    horizon: int
    bags: list[str]
    metrics: dict[str, MetricStats]
    koopman: dict[str, Any]
    #: The stationary dlyap prediction, when a report adds the linearised structure.
    lyapunov: dict[str, Any] | None = None


@dataclass
class MetricReduction:
    """One metric, filtered against white over the paired episodes."""

    white_mean: float
    filtered_mean: float
    pooled_pct: float  # 100 (mean_white - mean_filtered) / mean_white
    per_episode_pct: float  # mean over episodes of the per-episode reduction
    per_episode_ci95: list[float] = field(default_factory=list)


@dataclass
class Reduction:
    """A filtered group against the white group of the same (scenario, noise, seed, policy)."""

    scenario: str
    noise_kind: str
    noise_level: float
    seed: int
    policy: str
    beta: float
    suppressor_mode: str
    paired_episodes: int
    metrics: dict[str, MetricReduction]


@dataclass
class Analysis:
    """Everything :func:`analyzer_node.graph_bags.analysis.analyze` found in a set of bags."""

    bags: list[BagRecord]
    groups: list[Group]
    reductions: list[Reduction]
