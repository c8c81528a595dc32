"""A Gymnasium env as a plant: made once, checked once, described once. No rclpy.

:func:`make_plant_env` is what the simulator node, the reference runner and the trainer call:
an unknown id, a space that is not a ``Box`` and a missing extra (MuJoCo, Box2D) are each a
ValueError naming the value and what to install. :class:`EnvSpec` holds the facts the graph
needs of an env (sizes, action bounds, control period, its own time limit).

>>> spec = describe(make_plant_env("Pendulum-v1"), "Pendulum-v1")
>>> spec.obs_dim, spec.act_dim, spec.dt, spec.action_high
(3, 1, 0.05, (2.0,))
"""

from __future__ import annotations

import difflib
import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

#: The Gymnasium extra each family of entry points needs (``pip install "gymnasium[EXTRA]"``).
EXTRAS = {"mujoco": "mujoco", "box2d": "box2d"}


def parse_env_kwargs(text: str) -> dict[str, Any]:
    """The ``env_kwargs`` parameter (a JSON object, '' for none) as keyword arguments."""
    if not text.strip():
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(
            f"env_kwargs {text!r} is not JSON ({exc}); expected an object like '{{\"continuous\": true}}'"
        ) from None
    if not isinstance(value, dict):
        raise ValueError(f"env_kwargs {text!r}: expected a JSON object of gymnasium.make keyword arguments")
    return value


def _unknown(env_id: str) -> ValueError:
    import gymnasium as gym

    close = difflib.get_close_matches(env_id, list(gym.registry), n=3, cutoff=0.6)
    hint = f"; close: {', '.join(close)}" if close else ""
    return ValueError(f"env_id {env_id!r} is not a registered Gymnasium env{hint}")


def _missing_extra(env_id: str, exc: BaseException) -> ValueError:
    import gymnasium as gym

    entry = str(gym.registry[env_id].entry_point) if env_id in gym.registry else ""
    extra = next((e for key, e in EXTRAS.items() if key in entry), None)
    install = f'pip install "gymnasium[{extra}]"' if extra else "the package it names"
    return ValueError(
        f"env_id {env_id!r} needs a package that is not installed ({exc}); install it with "
        f"ros2_ws/setup.sh (which pins gymnasium[mujoco,box2d]) or {install}"
    )


def make_plant_env(
    env_id: str, env_kwargs: dict[str, Any] | None = None, max_episode_steps: int | None = None
):
    """``gymnasium.make(env_id, **env_kwargs)`` without the passive checker (the graph checks
    what it uses itself), refused unless both spaces are 1-D ``Box`` spaces."""
    import gymnasium as gym

    if not isinstance(env_id, str) or not env_id:
        raise ValueError(f"env_id {env_id!r}: expected a registered Gymnasium id such as 'Pendulum-v1'")
    kwargs = dict(env_kwargs or {})
    if max_episode_steps:
        kwargs["max_episode_steps"] = int(max_episode_steps)
    try:
        env = gym.make(env_id, disable_env_checker=True, **kwargs)
    except gym.error.UnregisteredEnv:
        raise _unknown(env_id) from None
    except (gym.error.DependencyNotInstalled, ImportError) as exc:
        raise _missing_extra(env_id, exc) from None
    except TypeError as exc:
        raise ValueError(f"env_kwargs {json.dumps(env_kwargs)} refused by {env_id}: {exc}") from None
    for what, space in (("observation", env.observation_space), ("action", env.action_space)):
        if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
            env.close()
            raise ValueError(
                f"env_id {env_id!r}: its {what} space is {space}; the graph's plants need 1-D Box "
                "observation and action spaces (float arrays)"
            )
    return env


@dataclass(frozen=True)
class EnvSpec:
    """What the graph needs to know of one env."""

    env_id: str
    obs_dim: int
    act_dim: int
    action_low: tuple[float, ...]
    action_high: tuple[float, ...]
    #: Control period [s]: the env's ``dt`` (MuJoCo, Pendulum) or 1 / its ``render_fps``.
    dt: float
    #: Steps of the env's own time limit (0: none).
    max_episode_steps: int

    def clip(self, u: np.ndarray) -> np.ndarray:
        """``u`` clipped to the action space, as the env applies it."""
        return np.clip(u, self.action_low, self.action_high)


def describe(env, env_id: str) -> EnvSpec:
    """The :class:`EnvSpec` of a made env."""
    dt = getattr(env.unwrapped, "dt", None)
    if dt is None:
        fps = env.metadata.get("render_fps")
        dt = 1.0 / fps if fps else 1.0
    limit = env.spec.max_episode_steps if env.spec is not None else None
    space = env.action_space
    return EnvSpec(
        env_id=env_id,
        obs_dim=int(env.observation_space.shape[0]),
        act_dim=int(space.shape[0]),
        action_low=tuple(float(v) for v in np.asarray(space.low, dtype=float)),
        action_high=tuple(float(v) for v in np.asarray(space.high, dtype=float)),
        dt=float(dt) if math.isfinite(float(dt)) and float(dt) > 0 else 1.0,
        max_episode_steps=int(limit or 0),
    )
