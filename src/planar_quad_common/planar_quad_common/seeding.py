"""Seeded random streams per (seed, episode, stream): the project's one seeding convention.

Every random quantity of a rollout (initial state, source noise, ...) is drawn from its own
stream ``SeedSequence([stream, seed, episode])`` so that paired conditions (e.g. white and
filtered input) of one rollout see the same realisation, whichever node draws it.
"""

from __future__ import annotations

import numpy as np

STREAM_INITIAL_STATE = 0
STREAM_NOISE = 1


def episode_rng(seed: int, episode: int, stream: int) -> np.random.Generator:
    """Independent PCG64 generator for one ``(seed, episode, stream)``."""
    for name, value in (("seed", seed), ("episode", episode), ("stream", stream)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
            raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
    return np.random.Generator(
        np.random.PCG64(np.random.SeedSequence([int(stream), int(seed), int(episode)]))
    )
