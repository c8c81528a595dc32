"""Linearisation hook: the policy's Jacobian at an operating point and the closed loop
``A_cl = A_d + B_d dpi/dx`` of plant and policy for each scenario (the paper's
``transient_raw`` operator). No rclpy; used by the analyzer.

``A_d, B_d`` are the exact Jacobians of the simulated RK4 map of the scenario's *plant*
(in payload mismatch the plant differs from the model the controller was built for).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quad_sim.controllers import Policy
from quad_sim.model import ACTION_DIM, STATE_DIM, jacobians_rk4
from quad_sim.scenarios import Scenario
from suppressor_node.filters import StateSpace


def policy_jacobian(policy: Policy, x: np.ndarray) -> np.ndarray:
    """du/dx (2x6) at ``x``: the gain for linear feedback, autograd for a TorchScript policy."""
    jac = getattr(policy, "jacobian", None)
    if jac is None:
        raise TypeError(f"policy {type(policy).__name__} has no jacobian(x); expected LQR or TorchPolicy")
    out = np.asarray(jac(np.asarray(x, dtype=float)), dtype=float)
    if out.shape != (ACTION_DIM, STATE_DIM):
        raise ValueError(f"policy Jacobian has shape {out.shape}, expected ({ACTION_DIM}, {STATE_DIM})")
    return out


@dataclass(frozen=True)
class ClosedLoop:
    """Linearised closed loop of one scenario at its operating point."""

    scenario: str
    a: np.ndarray  # plant A_d (6x6)
    b: np.ndarray  # plant B_d (6x2)
    policy_jac: np.ndarray  # dpi/dx (2x6)
    a_cl: np.ndarray  # A_d + B_d dpi/dx
    u_pi_op: np.ndarray  # pi(x_op): the policy's command at the operating point

    @property
    def rho(self) -> float:
        return float(max(abs(np.linalg.eigvals(self.a_cl))))


def closed_loop(scenario: Scenario, policy: Policy) -> ClosedLoop:
    """``A_cl`` of the scenario's plant under ``policy``, linearised at the operating point."""
    x_op = np.asarray(scenario.x_op, dtype=float)
    u_op = np.asarray(scenario.u_op, dtype=float)
    a, b = jacobians_rk4(x_op, u_op, scenario.plant, scenario.dt)
    j = policy_jacobian(policy, x_op)
    return ClosedLoop(scenario.key, a, b, j, a + b @ j, np.asarray(policy(x_op), dtype=float))


def command_mode_closed_loop(loop: ClosedLoop, beta: float) -> np.ndarray:
    """Augmented loop with the suppressor in ``command`` mode, state ``[x_t; u_app_{t-1}]``.

    ``u_t = (1 - beta) u_{t-1} + beta J x_t``, ``x_{t+1} = A x_t + B u_t``, so
    ``[[A + beta B J, (1 - beta) B], [beta J, (1 - beta) I]]`` (8x8); ``beta = 1`` gives
    ``A_cl`` plus two modes at 0. The filter state is inside the loop: its structure differs.
    """
    n, m = loop.b.shape
    top = np.hstack([loop.a + beta * loop.b @ loop.policy_jac, (1 - beta) * loop.b])
    bottom = np.hstack([beta * loop.policy_jac, (1 - beta) * np.eye(m)])
    return np.vstack([top, bottom])


def chain_command_closed_loop(loop: ClosedLoop, f: StateSpace) -> tuple[np.ndarray, np.ndarray]:
    """``command`` mode with any linear filter ``f = (A_f, B_f, C_f, D_f)`` on ``r = J x + eta``
    (``u = C_f z + D_f r``, ``z+ = A_f z + B_f r``), state ``[x; z]``: the loop
    ``[[A + B D_f J, B C_f], [B_f J, A_f]]`` and its noise input ``[B D_f; B_f]``. The paper's
    smoother as ``f`` gives :func:`command_mode_closed_loop`."""
    af, bf, cf, df = _blocks(f)
    a, b, j = loop.a, loop.b, loop.policy_jac
    if af.shape[0] == 0:
        return a + b @ df @ j, b @ df
    top = np.hstack([a + b @ df @ j, b @ cf])
    bottom = np.hstack([bf @ j, af])
    return np.vstack([top, bottom]), np.vstack([b @ df, bf])


def memory_fixed_point(policy, x_op: np.ndarray, iterations: int = 500) -> np.ndarray:
    """The memory ``y`` of a :class:`policy_node.memory.CommandMemoryPolicy` held at ``x_op``:
    ``y = clip(net(x_op, y))`` (iterated from hover; the smoother's own fixed point)."""
    y = np.zeros(ACTION_DIM)
    for _ in range(iterations):
        y_next = np.clip(policy.net(x_op, y), policy.low, policy.high)
        if np.max(np.abs(y_next - y)) < 1e-15:
            break
        y = y_next
    return y_next


def _blocks(f: StateSpace) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    a, b, c, d = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (f.a, f.b, f.c, f.d))
    return a, b, c, d


def deployed_closed_loop(scenario: Scenario, policy: Policy, f: StateSpace) -> tuple[np.ndarray, np.ndarray]:
    """The loop of plant, policy and a linear deployment filter ``f`` in ``command`` mode (e.g.
    a :class:`~suppressor_node.conditions.DeploymentCondition`'s ``state_space``), and
    its noise input (noise added to the policy command before the filter), for any policy: a
    policy with a command memory (``ppo_filtered``) adds its memory ``y`` to the state,
    ``[x; y; z]``, ``u = J_x x + J_y y``, ``y+ = (1 - b) y + b u``, linearised at ``x_op`` and
    the memory's fixed point there (clip inactive)."""
    from policy_node.memory import CommandMemoryPolicy

    if not isinstance(policy, CommandMemoryPolicy):
        return chain_command_closed_loop(closed_loop(scenario, policy), f)
    x_op = np.asarray(scenario.x_op, dtype=float)
    a, b = jacobians_rk4(x_op, np.asarray(scenario.u_op, dtype=float), scenario.plant, scenario.dt)
    jx, jy = policy.jacobians(x_op, memory_fixed_point(policy, x_op))
    af, bf, cf, df = _blocks(f)
    nf, m, bm = af.shape[0], ACTION_DIM, policy.beta
    eye = np.eye(m)
    rows = [
        [a + b @ df @ jx, b @ df @ jy, b @ cf],
        [bm * jx, (1 - bm) * eye + bm * jy, np.zeros((m, nf))],
        [bf @ jx, bf @ jy, af],
    ]
    if nf == 0:
        rows = [r[:2] for r in rows[:2]]
        return np.block(rows), np.vstack([b @ df, np.zeros((m, m))])
    return np.block(rows), np.vstack([b @ df, np.zeros((m, m)), bf])
