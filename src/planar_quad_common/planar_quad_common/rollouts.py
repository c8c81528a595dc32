"""How a plant's rollouts are laid out in a run, no rclpy: the simulation time of each state
(the stamps), a fleet's batches of ``(seed, episode)`` slots, and what a reference runner puts
between policy and plant. Shared by every plant's node, its cores and its reference runner.
"""

from __future__ import annotations

import math
from typing import Any, Protocol


class InputPath(Protocol):
    """What sits between policy and plant in a reference runner (the suppressor core): maps the
    policy command to the applied command, one rollout at a time."""

    def reset(self, episode: int) -> None: ...

    def __call__(self, u_pi: Any, episode: int, step: int) -> Any: ...


class FleetInputPath(Protocol):
    """The fleet form of :class:`InputPath`: all slots of a batch at once."""

    def reset(self, slots: list[tuple[int, int]]) -> None: ...

    def __call__(self, u_pi: Any, step: int) -> Any: ...


def sim_time(episode: int, step: int, horizon: int, dt: float) -> float:
    """Simulation time [s] of state ``step`` of ``episode``: episodes follow each other, one
    period apart, so every (episode, step) has its own stamp."""
    return (episode * (horizon + 1) + step) * dt


def stamp_parts(t: float) -> tuple[int, int]:
    """``(sec, nanosec)`` of simulation time ``t``."""
    sec = math.floor(t)
    return sec, min(round((t - sec) * 1e9), 999_999_999)


def fleet_slots(seeds: list[int], episodes: range, fleet_size: int) -> list[list[tuple[int, int]]]:
    """The run's rollouts ``(seed, episode)``, seed-major, cut into batches of ``fleet_size``."""
    if fleet_size < 1:
        raise ValueError(f"fleet_size must be >= 1, got {fleet_size!r}")
    slots = [(int(s), int(e)) for s in seeds for e in episodes]
    return [slots[i : i + fleet_size] for i in range(0, len(slots), fleet_size)]
