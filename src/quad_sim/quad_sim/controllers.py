"""Controller cores with no ROS: the policy interface and the LQR baseline (python-control dlqr).

The LQR gain is designed on the discrete plant the simulator runs (exact RK4-map Jacobians
of the scenario's *design* model at hover), so ``A_d - B_d K`` is the raw closed loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from quad_sim.model import ACTION_DIM, STATE_DIM, jacobians_rk4
from quad_sim.scenarios import Scenario

#: State weights of the LQR baseline, order [x, z, theta, vx, vz, omega].
DEFAULT_LQR_Q = (10.0, 10.0, 1.0, 1.0, 1.0, 0.1)
#: Input weights of the LQR baseline (normalised rotor commands).
DEFAULT_LQR_R = (1.0, 1.0)


class Policy(Protocol):
    """A deterministic state-feedback policy: ``u = policy(x)`` for one state ``x`` (6,)."""

    def __call__(self, x: np.ndarray) -> np.ndarray: ...


def policy_command(policy: Policy, x: np.ndarray, step: int, episode: int | None = None) -> np.ndarray:
    """One vehicle's command ``(2,)`` for its state ``(6,)`` at ``step`` (see :func:`policy_batch`)."""
    if getattr(policy, "batch_at", None) is not None:
        return policy_batch(policy, np.asarray(x, dtype=float).reshape(1, -1), step, episode)[0]
    return np.asarray(policy(x), dtype=float)


def policy_batch(
    policy: Policy, xs: np.ndarray, step: int | None = None, episode: int | None = None
) -> np.ndarray:
    """Commands ``(N, 2)`` for states ``(N, 6)`` of ``step``: a policy with memory answers by its
    ``batch_at(xs, step)`` (it needs the step: step 0 restarts it, and so does a new ``episode``
    when one is given: a node knows it, so a lost step 0 does not cost the episode), else the
    policy's own ``batch`` when it has one (one evaluation for a fleet), else one call per row."""
    xs = np.asarray(xs, dtype=float)
    batch_at = getattr(policy, "batch_at", None)
    if batch_at is not None:
        if step is None:
            raise ValueError(
                f"policy {type(policy).__name__} keeps a memory: it needs the step of each state"
            )
        answer = batch_at(xs, int(step)) if episode is None else batch_at(xs, int(step), episode=int(episode))
        return np.asarray(answer, dtype=float).reshape(len(xs), -1)
    batch = getattr(policy, "batch", None)
    if batch is not None:
        return np.asarray(batch(xs), dtype=float).reshape(len(xs), -1)
    return np.stack([np.asarray(policy(x), dtype=float) for x in xs])


@dataclass(frozen=True)
class LinearFeedbackPolicy:
    """``u = u_op - K (x - x_op)``; the plant saturates, the policy does not clip."""

    gain: np.ndarray
    x_op: np.ndarray
    u_op: np.ndarray

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.u_op - self.gain @ (np.asarray(x, dtype=float) - self.x_op)

    def batch(self, xs: np.ndarray) -> np.ndarray:
        """Commands for a batch of states ``(N, 6)`` -> ``(N, 2)``."""
        return self.u_op - (np.asarray(xs, dtype=float) - self.x_op) @ self.gain.T

    def jacobian(self, x: np.ndarray | None = None) -> np.ndarray:
        """du/dx, the same everywhere: ``-K``."""
        return -self.gain


def _diag(values: tuple[float, ...] | list[float] | np.ndarray, n: int, name: str) -> np.ndarray:
    v = np.asarray(values, dtype=float).reshape(-1)
    if v.shape != (n,) or not np.all(np.isfinite(v)) or np.any(v < 0):
        raise ValueError(f"LQR {name} must be {n} finite non-negative weights, got {list(v)!r}")
    return np.diag(v)


def lqr_gain(
    scenario: Scenario,
    q: tuple[float, ...] | list[float] | np.ndarray = DEFAULT_LQR_Q,
    r: tuple[float, ...] | list[float] | np.ndarray = DEFAULT_LQR_R,
) -> np.ndarray:
    """Discrete LQR gain K (2x6) for the scenario's design model at its operating point."""
    qm = _diag(q, STATE_DIM, "Q")
    rm = _diag(r, ACTION_DIM, "R")
    if np.any(np.diag(rm) <= 0):
        raise ValueError(f"LQR R weights must be > 0, got {list(np.diag(rm))!r}")
    a, b = jacobians_rk4(np.asarray(scenario.x_op), np.asarray(scenario.u_op), scenario.design, scenario.dt)
    import control  # here, not at the top: 2.7 s of a node's start-up, needed by the LQR baseline only

    k, _, _ = control.dlqr(a, b, qm, rm)
    return np.asarray(k, dtype=float)


def lqr_policy(
    scenario: Scenario,
    q: tuple[float, ...] | list[float] | np.ndarray = DEFAULT_LQR_Q,
    r: tuple[float, ...] | list[float] | np.ndarray = DEFAULT_LQR_R,
) -> LinearFeedbackPolicy:
    """The LQR baseline policy of a scenario."""
    return LinearFeedbackPolicy(
        gain=lqr_gain(scenario, q, r),
        x_op=np.asarray(scenario.x_op, dtype=float),
        u_op=np.asarray(scenario.u_op, dtype=float),
    )
