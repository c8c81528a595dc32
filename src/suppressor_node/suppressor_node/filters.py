"""The suppressor's filter chain: an ordered list of stages, each a causal per-axis filter on
command vectors (one ``(dim,)`` vector or a fleet's ``(n, dim)`` batch). No rclpy.

Configured as a list of mappings (YAML), in the spirit of ros/filters' FilterChain::

    [{type: smoother, beta: 0.85}, {type: rate_limit, max_increase: 2.0, max_decrease: 4.0}]

Stages (per-axis values are a number or a list of ``dim`` numbers; ``dt`` is the step period):

- ``smoother``: the paper's ``y_t = (1 - beta) y_{t-1} + beta x_t``, ``y_0 = x_0``; ``beta`` or a
  time constant ``tau`` (s), mapped by the exact zero-order-hold discretisation of a first-order
  lag, ``beta = 1 - exp(-dt / tau)``;
- ``lowpass``: a second-order biquad with its -3 dB point at ``cutoff_hz``: ``kind:
  butterworth`` (Q = 1/sqrt 2) or ``critical`` (two equal real poles), both by the bilinear
  transform with the cutoff prewarped; it starts at rest on the first input (``y_0 = x_0``);
- ``rate_limit``: ``-max_decrease dt <= y_t - y_{t-1} <= max_increase dt`` (units per second,
  each >= 0: 0 locks that direction of an axis), optionally ``|du_t - du_{t-1}| <= max_jerk dt^2``
  with braking in time, so the output never passes a target it approaches (``brake_cap``); the
  first input passes;
- ``deadband``: ``|x| < width`` becomes 0 (per axis; width >= 0, 0 is no deadband);
- ``clamp``: ``min <= y <= max`` (per axis).

Each linear stage (smoother, lowpass) gives its state-space form ``z+ = A z + B x``,
``y = C z + D x`` (:meth:`Stage.state_space`), and ``suppressor_node.chain.FilterChain``
composes the linear stages in series, so the analysis can linearise the loop with any chain.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from planar_quad_common.excerpt import excerpt

STAGE_TYPES = ("smoother", "lowpass", "rate_limit", "deadband", "clamp")
LINEAR_TYPES = ("smoother", "lowpass")


@dataclass(frozen=True)
class StateSpace:
    """A discrete linear filter ``z+ = A z + B x``, ``y = C z + D x``."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray

    def then(self, nxt: StateSpace) -> StateSpace:
        """This filter followed by ``nxt`` (state ``[z_self; z_next]``)."""
        n1, n2 = self.a.shape[0], nxt.a.shape[0]
        a = np.block([[self.a, np.zeros((n1, n2))], [nxt.b @ self.c, nxt.a]])
        b = np.vstack([self.b, nxt.b @ self.d])
        c = np.hstack([nxt.d @ self.c, nxt.c])
        return StateSpace(a, b, c, nxt.d @ self.d)

    @staticmethod
    def identity(dim: int) -> StateSpace:
        return StateSpace(np.zeros((0, 0)), np.zeros((0, dim)), np.zeros((dim, 0)), np.eye(dim))


class StageError(ValueError):
    """A chain stage refused: names the stage, the value and what was expected."""


def _axis(stage: str, key: str, v: Any, dim: int, sign: str = "positive") -> np.ndarray:
    """A per-axis value (a number or ``dim`` of them): ``sign`` is ``positive`` (> 0),
    ``nonnegative`` (>= 0: 0 locks a rate limit's axis, switches a deadband's off) or ``any``."""
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        a = np.full(dim + 1, np.nan)  # refused below, naming the value
    if a.ndim == 0:
        a = np.full(dim, float(a))
    bad_sign = (sign == "positive" and np.any(a <= 0)) or (sign == "nonnegative" and np.any(a < 0))
    if a.shape != (dim,) or not np.all(np.isfinite(a)) or bad_sign:
        want = {"positive": "a positive number", "nonnegative": "a number >= 0"}.get(sign, "a finite number")
        raise StageError(f"{stage}: {key}={excerpt(v)}: expected {want} or a list of {dim} of them")
    return a


def brake_cap(d: np.ndarray, j: np.ndarray) -> np.ndarray:
    """The largest step ``v`` toward a target ``d >= 0`` away from which the output can still
    stop without passing it when a step may shrink by at most ``j`` per step: the travel
    ``v + (v - j) + (v - 2j) + ...`` (its positive terms) is at most ``d``. On
    ``v in (m j, (m + 1) j]`` that travel is ``(m + 1) v - j m (m + 1) / 2``, reaching
    ``j (m + 1)(m + 2) / 2`` at the piece's end: ``m`` is the first piece that reaches ``d``."""
    d = np.maximum(np.asarray(d, dtype=float), 0.0)
    m = np.maximum(np.ceil(np.sqrt(2.0 * d / j + 0.25) - 1.5), 0.0)
    # sqrt's rounding may land one piece off: step to the piece whose end first reaches d
    m = np.where(j * (m + 1) * (m + 2) / 2 < d, m + 1, m)
    m = np.where((m > 0) & (j * m * (m + 1) / 2 >= d), m - 1, m)
    return (d + j * m * (m + 1) / 2) / (m + 1)


class Stage:
    """One stage: ``__call__`` filters, ``reset`` forgets the state (the next input starts it),
    ``hold(y, dy)`` continues from an output ``y`` sent last (reached by a last change ``dy``,
    None: at rest); ``hits`` counts limit actions."""

    kind = "stage"
    linear = False

    def __init__(self, label: str) -> None:
        self.label = label
        self.hits = 0

    def reset(self) -> None:
        pass

    def hold(self, y: np.ndarray, dy: np.ndarray | None = None) -> None:
        pass

    def __call__(self, x: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def state_space(self, dim: int) -> StateSpace | None:
        return None

    def describe(self) -> dict[str, Any]:
        return {"type": self.kind}


class Smoother(Stage):
    """The paper's first-order smoother (``core.BetaSmoother`` is this stage on its own)."""

    kind, linear = "smoother", True

    def __init__(self, label: str, beta: float) -> None:
        super().__init__(label)
        if not (0.0 < float(beta) <= 1.0):
            raise StageError(
                f"{label}: beta={excerpt(beta)} is outside (0, 1]: 1 passes the input, smaller smooths more"
            )
        self.beta = float(beta)
        self.state: np.ndarray | None = None

    def reset(self) -> None:
        self.state = None

    def hold(self, y: np.ndarray, dy: np.ndarray | None = None) -> None:
        self.state = np.array(y, dtype=float)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if self.state is None:
            self.state = x.copy()
        else:
            self.state = (1.0 - self.beta) * self.state + self.beta * x
        return self.state.copy()

    def state_space(self, dim: int) -> StateSpace:
        """``(1 - beta) I, beta I, (1 - beta) I, beta I``; at beta 1 the identity, with no state
        (``y = x``: a state that never matters would only add modes at 0 to a loop)."""
        if self.beta == 1.0:
            return StateSpace.identity(dim)
        b, i = self.beta, np.eye(dim)
        return StateSpace((1 - b) * i, b * i, (1 - b) * i, b * i)

    def cutoff_hz(self, dt: float) -> float:
        """The -3 dB frequency at step ``dt`` (:func:`smoother_cutoff_hz`)."""
        return smoother_cutoff_hz(self.beta, dt)

    def describe(self) -> dict[str, Any]:
        return {"type": self.kind, "beta": self.beta}


def smoother_cutoff_hz(beta: float, dt: float) -> float:
    """The -3 dB frequency of ``y = (1 - beta) y_prev + beta x`` at step ``dt``: ``cos w = 1 -
    beta^2 / (2 (1 - beta))``; ValueError when the smoother never falls to -3 dB (beta > 2/3:
    its gain at Nyquist is ``beta / (2 - beta)``).

    >>> round(smoother_cutoff_hz(0.3, 0.02), 4)
    2.8689
    """
    c = 1.0 - beta**2 / (2.0 * (1.0 - beta)) if beta < 1 else -np.inf
    if c < -1.0:
        raise ValueError(
            f"beta={beta}: the smoother never falls to -3 dB (least gain {beta / (2 - beta):.3f})"
        )
    return float(np.arccos(c) / (2.0 * np.pi * dt))


class LowPass(Stage):
    """Second-order biquad (transposed direct form II), unity DC gain."""

    kind, linear = "lowpass", True

    def __init__(self, label: str, cutoff_hz: float, dt: float, kind: str = "butterworth") -> None:
        super().__init__(label)
        from scipy import signal

        nyq = 0.5 / dt
        if not (0.0 < float(cutoff_hz) < nyq):
            raise StageError(
                f"{label}: cutoff_hz={excerpt(cutoff_hz)}: expected a frequency in (0, {nyq:g}) Hz "
                f"(the Nyquist frequency at step_period {dt})"
            )
        if kind not in ("butterworth", "critical"):
            raise StageError(f"{label}: kind={excerpt(kind)}: expected butterworth or critical")
        fc, fs = float(cutoff_hz), 1.0 / dt
        w = 2.0 * fs * np.tan(np.pi * fc / fs)  # prewarped analog cutoff, rad/s
        if kind == "butterworth":
            num, den = [w**2], [1.0, np.sqrt(2.0) * w, w**2]
        else:  # (w0 / (s + w0))^2 is 3 dB down at w0 sqrt(sqrt(2) - 1): put that at fc
            w0 = w / np.sqrt(np.sqrt(2.0) - 1.0)
            num, den = [w0**2], [1.0, 2.0 * w0, w0**2]
        bz, az = signal.bilinear(num, den, fs)
        self.b, self.a = bz / az[0], az / az[0]
        self.cutoff_hz, self.filter_kind = fc, kind
        self._zi = signal.lfilter_zi(self.b, self.a)
        self.z: np.ndarray | None = None  # (2, *shape)

    def reset(self) -> None:
        self.z = None

    def hold(self, y: np.ndarray, dy: np.ndarray | None = None) -> None:
        y = np.asarray(y, dtype=float)
        self.z = self._zi.reshape(2, *([1] * y.ndim)) * y[None]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if self.z is None:
            self.hold(x)
        assert self.z is not None
        b, a, z = self.b, self.a, self.z
        y = b[0] * x + z[0]
        self.z = np.stack([b[1] * x - a[1] * y + z[1], b[2] * x - a[2] * y])
        return y

    def state_space(self, dim: int) -> StateSpace:
        from scipy import signal

        a, b, c, d = signal.tf2ss(self.b, self.a)
        i = np.eye(dim)
        return StateSpace(np.kron(i, a), np.kron(i, b), np.kron(i, c), np.kron(i, d))

    def describe(self) -> dict[str, Any]:
        return {"type": self.kind, "cutoff_hz": self.cutoff_hz, "kind": self.filter_kind}


class RateLimit(Stage):
    """Per-axis rate (and optional jerk) limits on the output's step-to-step change. With a jerk
    limit the output brakes in time (:func:`brake_cap`): a step or a ramp toward a target that
    does not turn back is never passed."""

    kind = "rate_limit"

    def __init__(
        self, label: str, dim: int, dt: float, max_increase: Any, max_decrease: Any, max_jerk: Any = None
    ) -> None:
        super().__init__(label)
        self.dt = dt
        self.up = _axis(label, "max_increase", max_increase, dim, "nonnegative") * dt
        self.down = _axis(label, "max_decrease", max_decrease, dim, "nonnegative") * dt
        self.jerk = None if max_jerk is None else _axis(label, "max_jerk", max_jerk, dim) * dt * dt
        self.raw = {"max_increase": max_increase, "max_decrease": max_decrease, "max_jerk": max_jerk}
        self.prev: np.ndarray | None = None
        self.du: np.ndarray | None = None

    def reset(self) -> None:
        self.prev, self.du = None, None

    def hold(self, y: np.ndarray, dy: np.ndarray | None = None) -> None:
        """Continue from ``y``, moving by ``dy`` (None: at rest), which the rate bounds clip: a
        new limit below the current rate wins over the jerk limit."""
        self.prev = np.array(y, dtype=float)
        du = np.zeros_like(self.prev) if dy is None else np.asarray(dy, dtype=float)
        self.du = np.clip(du, -self.down, self.up)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if self.prev is None:
            self.hold(x)
            return x.copy()
        assert self.du is not None
        want = x - self.prev
        lo, hi = -self.down, self.up
        if self.jerk is not None:
            j, du = self.jerk, self.du
            # toward the target no faster than it can still be stopped at (braking at most by
            # the jerk limit per step), never away from it faster than braking needs
            hi = np.minimum(np.minimum(hi, du + j), np.maximum(brake_cap(want, j), du - j))
            lo = np.maximum(np.maximum(lo, du - j), np.minimum(-brake_cap(-want, j), du + j))
            lo = np.minimum(lo, hi)  # a jerk bound tighter than the rate bound: the rate wins
            du = np.clip(want, lo, hi)
            # arrived with a last step a rounding error above j: stop there, not an ulp past it
            du = np.where(np.abs(du - want) <= 1e-9 * j, want, du)
        else:
            du = np.clip(want, lo, hi)
        self.hits += int(np.count_nonzero(du != want))
        # a step within the way to the target never passes it (prev + du may round past x)
        nxt = self.prev + du
        nxt = np.where((want >= 0) & (du <= want), np.minimum(nxt, x), nxt)
        nxt = np.where((want < 0) & (du >= want), np.maximum(nxt, x), nxt)
        self.prev, self.du = nxt, du
        return self.prev.copy()

    def describe(self) -> dict[str, Any]:
        return {"type": self.kind, **{k: v for k, v in self.raw.items() if v is not None}}


class Deadband(Stage):
    """Values whose magnitude is below ``width`` become 0."""

    kind = "deadband"

    def __init__(self, label: str, dim: int, width: Any) -> None:
        super().__init__(label)
        self.width = _axis(label, "width", width, dim, "nonnegative")

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        inside = np.abs(x) < self.width
        self.hits += int(np.count_nonzero(inside & (x != 0)))
        return np.where(inside, 0.0, x)

    def describe(self) -> dict[str, Any]:
        return {"type": self.kind, "width": self.width.tolist()}


class Clamp(Stage):
    """``min <= y <= max`` per axis."""

    kind = "clamp"

    def __init__(self, label: str, dim: int, min: Any, max: Any) -> None:  # noqa: A002 - YAML keys
        super().__init__(label)
        self.lo = _axis(label, "min", min, dim, "any")
        self.hi = _axis(label, "max", max, dim, "any")
        if np.any(self.lo > self.hi):
            raise StageError(f"{label}: min={excerpt(min)} exceeds max={excerpt(max)} on some axis")

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        y = np.clip(x, self.lo, self.hi)
        self.hits += int(np.count_nonzero(y != x))
        return y

    def describe(self) -> dict[str, Any]:
        return {"type": self.kind, "min": self.lo.tolist(), "max": self.hi.tolist()}
