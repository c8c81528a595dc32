"""The suppressor as a Gymnasium ``ActionWrapper``: the node's own core
(:class:`suppressor_node.core.Suppressor`: noise injection, the beta-smoother or any filter
chain, both modes), between an agent and any env with a ``Box`` action space, without ROS.

    from suppressor_node.gym_wrapper import SuppressorWrapper
    env = SuppressorWrapper(gym.make("Pendulum-v1"), beta=0.3)                 # the smoother
    env = SuppressorWrapper(env0, filter_chain="- {lowpass: {cutoff_hz: 2.86}}", step_period=0.05)
    env = SuppressorWrapper(env0, beta=0.3, noise_kind="white", noise_std=0.1, seed=0)

It takes the suppressor node's parameters (``docs/suppressor.md``), so a setting tried here is
the one the node runs. Each ``reset`` starts the next episode: a fresh filter state and that
episode's seeded noise stream, as the node does at an episode start. Needs ``gymnasium``
(imported here only, so the node itself does not).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from suppressor_node.core import StepResult, Suppressor, config_from_params

#: Node parameters the wrapper takes (the others are the node's transport and safety settings).
WRAPPER_PARAMS = (
    "beta",
    "mode",
    "noise_kind",
    "noise_std",
    "noise_correlation",
    "seed",
    "filter_chain",
    "step_period",
)


class SuppressorWrapper(gym.ActionWrapper):
    """``env.step(a)`` applies ``u_app`` = the suppressor's output for the agent's command ``a``.

    ``last`` holds the last step's :class:`~suppressor_node.core.StepResult` (``u_pi``, ``eta``,
    ``u_raw``, ``u_app``), None right after a reset; ``episode`` counts resets from 0 (the noise
    stream's episode index)."""

    def __init__(self, env: gym.Env, **params: Any) -> None:
        super().__init__(env)
        unknown = sorted(set(params) - set(WRAPPER_PARAMS))
        if unknown:
            raise ValueError(
                f"SuppressorWrapper: parameter(s) {', '.join(unknown)} unknown; expected among "
                f"{', '.join(WRAPPER_PARAMS)}"
            )
        space = env.action_space
        if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
            raise ValueError(f"SuppressorWrapper needs a 1-D Box action space, got {space!r}")
        self.params = dict(params)
        self.suppressor = Suppressor(config_from_params(self.params, dim=int(space.shape[0])))
        self.episode = -1
        self.last: StepResult | None = None

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self.episode += 1
        self.suppressor.reset(self.episode)
        self.last = None
        return self.env.reset(**kwargs)

    def action(self, action: Any) -> np.ndarray:
        self.last = self.suppressor.step(np.asarray(action, dtype=float).reshape(-1))
        return self.last.u_app
