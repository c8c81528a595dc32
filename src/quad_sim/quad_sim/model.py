"""Planar-quadrotor model: parameters, nonlinear dynamics, RK4 step and analytic Jacobians.

State order is ``[x, z, theta, vx, vz, omega]`` (SI units); the input is the pair of
normalised rotor commands ``u in [-1, 1]^2`` with ``u = 0`` the plant's exact hover
thrust. Every function broadcasts over leading axes, so a fleet of vehicles is a
``(..., 6)`` state array with a ``(..., 2)`` input array.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STATE_DIM = 6
ACTION_DIM = 2
STATE_NAMES = ("x", "z", "theta", "vx", "vz", "omega")
#: The quadratic tracking cost per step, ``x' diag(STATE_COST) x + ACTION_COST u'u``: the
#: training reward is ``1 - dt`` times it, and the analysis reports its mean as tracking cost.
STATE_COST = (10.0, 10.0, 1.0, 1.0, 1.0, 0.1)
ACTION_COST = 1.0


@dataclass(frozen=True)
class QuadParams:
    """Physical parameters of one planar quadrotor.

    Rotor 0 sits at ``-arm_length`` and rotor 1 at ``+arm_length`` along the body x axis.
    Thrust per rotor is ``T_i = hover_thrust + clip(u_i, -1, 1) * thrust_gain``, so the
    thrust limits are ``[min_thrust, max_thrust]`` with ``min_thrust = 2 hover - max``.
    """

    mass: float = 1.0  # kg
    arm_length: float = 0.2  # m, rotor axis to centre of mass
    inertia: float = 0.01  # kg m^2, about the pitch axis
    gravity: float = 9.81  # m/s^2
    max_thrust: float = 9.0  # N per rotor, reached at u = +1

    def __post_init__(self) -> None:
        for name in ("mass", "arm_length", "inertia", "gravity", "max_thrust"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ValueError(f"QuadParams.{name} must be a finite number > 0, got {value!r}")
        if not self.hover_thrust < self.max_thrust <= 2.0 * self.hover_thrust:
            raise ValueError(
                f"QuadParams.max_thrust={self.max_thrust!r} N must lie in "
                f"(hover_thrust, 2*hover_thrust] = ({self.hover_thrust:.4g}, "
                f"{2 * self.hover_thrust:.4g}] N so that u=0 hovers and u=-1 is a "
                "non-negative thrust"
            )

    @property
    def weight(self) -> float:
        """m g [N]; computed once so that hover is an exact floating-point equilibrium."""
        return self.mass * self.gravity

    @property
    def hover_thrust(self) -> float:
        """Per-rotor thrust at u = 0 [N]."""
        return 0.5 * self.weight

    @property
    def thrust_gain(self) -> float:
        """dT_i/du_i [N per normalised unit]."""
        return self.max_thrust - self.hover_thrust

    @property
    def min_thrust(self) -> float:
        """Per-rotor thrust at u = -1 [N]."""
        return self.hover_thrust - self.thrust_gain


def rotor_thrusts(u: np.ndarray, p: QuadParams) -> np.ndarray:
    """Physical rotor thrusts [N] for normalised commands (saturated to [-1, 1])."""
    return p.hover_thrust + np.clip(u, -1.0, 1.0) * p.thrust_gain


def dynamics_thrust(x: np.ndarray, thrust: np.ndarray, p: QuadParams) -> np.ndarray:
    """State derivative for physical rotor thrusts ``thrust = [T_0, T_1]`` [N]."""
    x = np.asarray(x, dtype=float)
    thrust = np.asarray(thrust, dtype=float)
    theta = x[..., 2]
    total = thrust[..., 0] + thrust[..., 1]
    s, c = np.sin(theta), np.cos(theta)
    ax = -(total * s) / p.mass
    # (total*c - m g)/m rather than total*c/m - g: zero exactly at hover.
    az = (total * c - p.weight) / p.mass
    alpha = p.arm_length * (thrust[..., 1] - thrust[..., 0]) / p.inertia
    return np.stack([x[..., 3], x[..., 4], x[..., 5], ax, az, alpha], axis=-1)


def dynamics(x: np.ndarray, u: np.ndarray, p: QuadParams) -> np.ndarray:
    """State derivative for normalised commands ``u``."""
    return dynamics_thrust(x, rotor_thrusts(u, p), p)


def rk4_step(x: np.ndarray, u: np.ndarray, p: QuadParams, dt: float) -> np.ndarray:
    """One classical Runge-Kutta 4 step of length ``dt`` with ``u`` held (zero-order hold)."""
    return rk4_step_thrust(x, rotor_thrusts(np.asarray(u, dtype=float), p), p, dt)


def rk4_step_thrust(x: np.ndarray, thrust: np.ndarray, p: QuadParams, dt: float) -> np.ndarray:
    """RK4 step for physical rotor thrusts [N] held over the step (no saturation applied)."""
    x = np.asarray(x, dtype=float)
    thrust = np.asarray(thrust, dtype=float)
    k1 = dynamics_thrust(x, thrust, p)
    k2 = dynamics_thrust(x + (0.5 * dt) * k1, thrust, p)
    k3 = dynamics_thrust(x + (0.5 * dt) * k2, thrust, p)
    k4 = dynamics_thrust(x + dt * k3, thrust, p)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def rk4_step_single(x: np.ndarray, u: np.ndarray, p: QuadParams, dt: float) -> np.ndarray:
    """:func:`rk4_step` for one vehicle, in Python floats: the same operations in the same
    order (bit-identical, tested), several times faster than numpy on a 6-vector, which is
    what the single-vehicle simulator and reference runner do once per step."""
    x0, x1, x2, x3, x4, x5 = (float(v) for v in x)
    hover, gain = p.hover_thrust, p.thrust_gain
    t0 = hover + min(max(float(u[0]), -1.0), 1.0) * gain
    t1 = hover + min(max(float(u[1]), -1.0), 1.0) * gain
    total, m, weight = t0 + t1, p.mass, p.weight
    alpha = p.arm_length * (t1 - t0) / p.inertia

    def accel(theta: float) -> tuple[float, float]:
        s, c = float(np.sin(theta)), float(np.cos(theta))  # numpy's sin/cos, as in dynamics_thrust
        return -(total * s) / m, (total * c - weight) / m

    h = 0.5 * dt
    a1x, a1z = accel(x2)  # k1 = (x3, x4, x5, a1x, a1z, alpha)
    y2, y3, y4, y5 = x2 + h * x5, x3 + h * a1x, x4 + h * a1z, x5 + h * alpha
    a2x, a2z = accel(y2)  # k2 = (y3, y4, y5, a2x, a2z, alpha)
    z2, z3, z4, z5 = x2 + h * y5, x3 + h * a2x, x4 + h * a2z, x5 + h * alpha
    a3x, a3z = accel(z2)  # k3 = (z3, z4, z5, a3x, a3z, alpha)
    w2, w3, w4, w5 = x2 + dt * z5, x3 + dt * a3x, x4 + dt * a3z, x5 + dt * alpha
    a4x, a4z = accel(w2)  # k4 = (w3, w4, w5, a4x, a4z, alpha)
    g = dt / 6.0
    return np.array(
        [
            x0 + g * (x3 + 2.0 * y3 + 2.0 * z3 + w3),
            x1 + g * (x4 + 2.0 * y4 + 2.0 * z4 + w4),
            x2 + g * (x5 + 2.0 * y5 + 2.0 * z5 + w5),
            x3 + g * (a1x + 2.0 * a2x + 2.0 * a3x + a4x),
            x4 + g * (a1z + 2.0 * a2z + 2.0 * a3z + a4z),
            x5 + g * (alpha + 2.0 * alpha + 2.0 * alpha + alpha),
        ]
    )


def _thrust_slope(u: np.ndarray, p: QuadParams) -> np.ndarray:
    """dT_i/du_i: the thrust gain inside the limits, 0 where the command saturates."""
    u = np.asarray(u, dtype=float)
    return np.where(np.abs(u) < 1.0, p.thrust_gain, 0.0)


def _jac_thrust(x: np.ndarray, thrust: np.ndarray, p: QuadParams) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians of :func:`dynamics_thrust` w.r.t. state and w.r.t. the two thrusts."""
    theta = x[2]
    total = thrust[0] + thrust[1]
    s, c = np.sin(theta), np.cos(theta)
    a = np.zeros((STATE_DIM, STATE_DIM))
    a[0, 3] = a[1, 4] = a[2, 5] = 1.0
    a[3, 2] = -total * c / p.mass
    a[4, 2] = -total * s / p.mass
    bt = np.zeros((STATE_DIM, ACTION_DIM))
    bt[3, :] = -s / p.mass
    bt[4, :] = c / p.mass
    bt[5, 0] = -p.arm_length / p.inertia
    bt[5, 1] = p.arm_length / p.inertia
    return a, bt


def jacobians_continuous(x: np.ndarray, u: np.ndarray, p: QuadParams) -> tuple[np.ndarray, np.ndarray]:
    """Analytic ``A = df/dx`` (6x6) and ``B = df/du`` (6x2) of the continuous dynamics."""
    x = np.asarray(x, dtype=float).reshape(STATE_DIM)
    u = np.asarray(u, dtype=float).reshape(ACTION_DIM)
    a, bt = _jac_thrust(x, rotor_thrusts(u, p), p)
    return a, bt * _thrust_slope(u, p)


def jacobians_rk4(x: np.ndarray, u: np.ndarray, p: QuadParams, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact Jacobians ``(A_d, B_d)`` of :func:`rk4_step`, the discrete plant the simulator runs.

    Propagated analytically through the four stages (chain rule), so ``A_d - B_d K`` is
    the linearisation of the closed loop that is actually simulated.
    """
    x = np.asarray(x, dtype=float).reshape(STATE_DIM)
    u = np.asarray(u, dtype=float).reshape(ACTION_DIM)
    thrust = rotor_thrusts(u, p)
    slope = _thrust_slope(u, p)
    eye = np.eye(STATE_DIM)
    xs, dxs, dus, ks = x, eye, np.zeros((STATE_DIM, ACTION_DIM)), []
    jx_sum = np.zeros((STATE_DIM, STATE_DIM))
    ju_sum = np.zeros((STATE_DIM, ACTION_DIM))
    for weight, step_to_next in ((1.0, 0.5), (2.0, 0.5), (2.0, 1.0), (1.0, None)):
        k = dynamics_thrust(xs, thrust, p)
        a, bt = _jac_thrust(xs, thrust, p)
        dk_dx = a @ dxs
        dk_du = a @ dus + bt * slope
        jx_sum += weight * dk_dx
        ju_sum += weight * dk_du
        ks.append(k)
        if step_to_next is not None:
            xs = x + (step_to_next * dt) * k
            dxs = eye + (step_to_next * dt) * dk_dx
            dus = (step_to_next * dt) * dk_du
    return eye + (dt / 6.0) * jx_sum, (dt / 6.0) * ju_sum


def discretize_zoh(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of a continuous linear model (matrix exponential)."""
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = a
    block[:n, n:] = b
    import scipy.linalg  # here, not at the top: the simulator node never needs it at run time

    phi = scipy.linalg.expm(block * dt)
    return phi[:n, :n], phi[:n, n:]
