"""The suppressor as a Gymnasium ``ActionWrapper``: the node's own core
(:class:`suppressor_node.core.Suppressor`: noise injection, the beta-smoother or any filter
chain, both modes), between an agent and any env with a ``Box`` action space, without ROS.

>>> import gymnasium as gym
>>> from suppressor_node.gym_wrapper import SuppressorWrapper
>>> env = SuppressorWrapper(gym.make("Pendulum-v1"), beta=0.3)  # the smoother
>>> chain = "[{type: lowpass, cutoff_hz: 2.86}]"  # Pendulum steps 0.05 s: its Nyquist is 10 Hz
>>> env = SuppressorWrapper(gym.make("Pendulum-v1"), filter_chain=chain, step_period=0.05)
>>> env = SuppressorWrapper(gym.make("Pendulum-v1"), beta=0.3, noise_kind="white", noise_std=0.1, seed=0)
>>> obs, info = env.reset(seed=0)
>>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
>>> env.last.u_app.shape
(1,)

It takes the suppressor node's parameters (``docs/suppressor.md``), so a setting tried here is
the one the node runs. Each ``reset`` starts the next episode: a fresh filter state and that
episode's seeded noise stream, as the node does at an episode start. Needs ``gymnasium``
(imported here only, so the node itself does not).
"""

from __future__ import annotations

import logging
from typing import Any

import gymnasium as gym
import numpy as np

from planar_quad_common.param_rules import checked
from suppressor_node.core import StepResult, Suppressor, beta_chain_clash, config_from_params
from suppressor_node.guard import CommandGuard
from suppressor_node.params import PARAMS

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
    "safe_command",
)
_LOG = logging.getLogger(__name__)


class SuppressorWrapper(gym.ActionWrapper):
    """``env.step(a)`` applies ``u_app`` = the suppressor's output for the agent's command ``a``.

    ``last`` holds the last step's :class:`~suppressor_node.core.StepResult` (``u_pi``, ``eta``,
    ``u_raw``, ``u_app``; NaN but ``u_app`` for a refused action), None right after a reset;
    ``episode`` counts resets from 0 (the noise stream's episode index). Parameters are checked by
    the node's own specs and rule (a value the node refuses is a ValueError naming it), and
    actions by the node's boundary (:class:`~suppressor_node.guard.CommandGuard`): a non-finite
    or wrong-length action is refused, counted in ``rejected`` and logged once per burst, and the
    last valid applied command (or ``safe_command``, zeros by default) is applied instead."""

    def __init__(self, env: gym.Env, **params: Any) -> None:
        super().__init__(env)
        space = env.action_space
        if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
            raise ValueError(f"SuppressorWrapper needs a 1-D Box action space, got {space!r}")
        specs = [p for p in PARAMS if p.name in WRAPPER_PARAMS]
        self.params = checked(specs, dict(params), "SuppressorWrapper")
        clash = beta_chain_clash(self.params.get("beta"), self.params.get("filter_chain"))
        if clash is not None:
            raise ValueError(f"SuppressorWrapper: {clash}")
        dim = int(space.shape[0])
        safe = np.asarray(self.params.get("safe_command") or [0.0] * dim, dtype=float)
        if safe.shape != (dim,):
            raise ValueError(
                f"SuppressorWrapper: parameter safe_command={safe.tolist()} refused: expected {dim} values"
            )
        self.suppressor = Suppressor(config_from_params(self.params, dim=dim))
        self.guard = CommandGuard(self.suppressor, safe.copy)
        self.episode = -1
        self.last: StepResult | None = None
        self.rejected = 0
        self.burst = 0

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self.episode += 1
        self.guard.start_episode(self.episode)
        self.last = None
        return self.env.reset(**kwargs)

    def action(self, action: Any) -> np.ndarray:
        vec = np.asarray(action, dtype=float).reshape(-1)
        step = self.suppressor.next_step
        reason = self.guard.bad_vector(vec)
        if reason is not None:
            u_app = self.guard.refuse(step)
            self._refused(f"refused action (episode {self.episode}, step {step}): {reason}")
            nan = np.full(self.suppressor.config.dim, np.nan)
            self.last = StepResult(u_pi=nan, eta=nan, u_raw=nan, u_app=u_app.copy())
            return u_app.copy()
        self.burst = 0
        res, u_app, ok = self.guard.apply(vec, step)
        if not ok:
            self._refused(
                f"non-finite applied command {res.u_app.tolist()} (episode {self.episode}, step {step})"
            )
        self.last = StepResult(u_pi=res.u_pi, eta=res.eta, u_raw=res.u_raw, u_app=u_app)
        return u_app.copy()

    def _refused(self, warning: str) -> None:
        self.rejected += 1
        self.burst += 1
        if self.burst == 1:
            _LOG.warning("%s; applying the last valid command", warning)
