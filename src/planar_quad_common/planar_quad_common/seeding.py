"""Seeded random streams per (seed, episode, stream): the project's one seeding convention.

Every random quantity of a rollout (initial state, source noise, ...) is drawn from its own
stream ``SeedSequence([stream, seed, episode])`` so that paired conditions (e.g. white and
filtered input) of one rollout see the same realisation, whichever node draws it.
"""

from __future__ import annotations

import numpy as np

STREAM_INITIAL_STATE = 0
STREAM_NOISE = 1
#: A Gymnasium plant's sensor noise on the observation it publishes (gym_sim).
STREAM_SENSOR_NOISE = 2
#: The seed a Gymnasium plant passes to ``env.reset`` for one episode (gym_sim).
STREAM_ENV_RESET = 3


def episode_rng(seed: int, episode: int, stream: int) -> np.random.Generator:
    """Independent PCG64 generator for one ``(seed, episode, stream)``."""
    for name, value in (("seed", seed), ("episode", episode), ("stream", stream)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
            raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
    return np.random.Generator(
        np.random.PCG64(np.random.SeedSequence([int(stream), int(seed), int(episode)]))
    )


def reset_seed(seed: int, episode: int) -> int:
    """The ``env.reset(seed=...)`` of episode ``episode`` of run ``seed`` on a Gymnasium plant:
    a uint32 drawn from its own stream, so every (seed, episode) starts from its own state."""
    return int(episode_rng(seed, episode, STREAM_ENV_RESET).integers(0, 2**32, dtype=np.uint64))
