"""The linearised step of a Gymnasium plant, no rclpy: ``x+ = f(x, u)``, ``o = h(x)`` about a state
by central differences of the env's own step (``mujoco.mjd_transitionFD`` refuses Hopper's RK4
integrator; differences of the step work for any integrator), for the envs whose state can be
set: MuJoCo envs (``set_state(qpos, qvel)``) and classic-control envs with a ``state`` array
(Pendulum). Others (Box2D) are said not to be linearisable, never guessed. Contacts active at
the point are reported: a linearisation through a contact holds only while the contact set
does not change.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

#: Central-difference step on the state and the action.
STEP = 1e-6


@dataclass(frozen=True)
class PlantJacobians:
    """``A = df/dx``, ``B = df/du``, ``H = dh/dx`` at the point, and what qualifies them."""

    a: np.ndarray
    b: np.ndarray
    h: np.ndarray
    x: np.ndarray
    u: np.ndarray
    contacts: int
    note: str


class _Access:
    """Get and set an env's state, and its observation of it."""

    def __init__(self, env: Any) -> None:
        self.env = env.unwrapped
        e = self.env
        if hasattr(e, "set_state") and hasattr(e, "data"):
            self.kind = "mujoco"
            self.nq = int(e.model.nq)
        elif isinstance(getattr(e, "state", None), np.ndarray):
            self.kind = "state"
        else:
            raise ValueError(
                f"{type(e).__name__} exposes no settable state (MuJoCo's set_state or a state array): its "
                "step cannot be differentiated here"
            )

    def get(self) -> np.ndarray:
        e = self.env
        if self.kind == "mujoco":
            return np.concatenate([e.data.qpos, e.data.qvel]).astype(float)
        return np.array(e.state, dtype=float)

    def set(self, x: np.ndarray) -> None:
        e = self.env
        if self.kind == "mujoco":
            e.set_state(x[: self.nq], x[self.nq :])
        else:
            e.state = np.array(x, dtype=float)

    def observe(self) -> np.ndarray:
        return np.asarray(self.env._get_obs(), dtype=float)

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        self.set(x)
        self.env.step(np.asarray(u, dtype=float))
        return self.get()

    def contacts(self) -> int:
        return int(self.env.data.ncon) if self.kind == "mujoco" else 0


def plant_jacobians(env: Any, x: np.ndarray, u: np.ndarray, step: float = STEP) -> PlantJacobians:
    """``A, B, H`` of ``env`` about state ``x`` and action ``u`` (its internal state: MuJoCo's
    ``[qpos, qvel]``, Pendulum's ``[theta, theta_dot]``); ValueError when the env's state
    cannot be set."""
    acc = _Access(env)
    x, u = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
    n, m = x.size, u.size
    a, b = np.zeros((n, n)), np.zeros((n, m))
    for i in range(n):
        d = np.zeros(n)
        d[i] = step
        a[:, i] = (acc.step(x + d, u) - acc.step(x - d, u)) / (2 * step)
    for j in range(m):
        d = np.zeros(m)
        d[j] = step
        b[:, j] = (acc.step(x, u + d) - acc.step(x, u - d)) / (2 * step)
    h = np.zeros((acc.observe().size, n))
    for i in range(n):
        d = np.zeros(n)
        d[i] = step
        acc.set(x + d)
        hi = acc.observe()
        acc.set(x - d)
        h[:, i] = (hi - acc.observe()) / (2 * step)
    acc.set(x)
    contacts = acc.contacts()
    note = (
        f"{contacts} contact(s) active at the point: the linear loop holds only while the contact set "
        "does not change"
        if contacts
        else ""
    )
    return PlantJacobians(a, b, h, x, u, contacts, note)


def state_of(env: Any) -> np.ndarray:
    """The env's current internal state (after a reset: the episode's initial state)."""
    return _Access(env).get()


def observe_state(env: Any, x: np.ndarray) -> np.ndarray:
    """What the env observes of state ``x`` (without sensor noise)."""
    acc = _Access(env)
    acc.set(np.asarray(x, dtype=float))
    return acc.observe()
