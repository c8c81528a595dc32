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
- ``rate_limit``: ``-max_decrease dt <= y_t - y_{t-1} <= max_increase dt`` (units per second),
  optionally ``|du_t - du_{t-1}| <= max_jerk dt^2``; the first input passes;
- ``deadband``: ``|x| < width`` becomes 0 (per axis);
- ``clamp``: ``min <= y <= max`` (per axis).

Each linear stage (smoother, lowpass) gives its state-space form ``z+ = A z + B x``,
``y = C z + D x`` (:meth:`Stage.state_space`), and ``suppressor_node.chain.FilterChain``
composes the linear stages in series, so the analysis can linearise the loop with any chain.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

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


def _axis(stage: str, key: str, v: Any, dim: int, positive: bool = True) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.ndim == 0:
        a = np.full(dim, float(a))
    if a.shape != (dim,) or not np.all(np.isfinite(a)) or (positive and np.any(a <= 0)):
        want = "a positive number" if positive else "a finite number"
        raise StageError(f"{stage}: {key}={v!r}: expected {want} or a list of {dim} of them")
    return a


class Stage:
    """One stage: ``__call__`` filters, ``reset`` forgets the state (the next input starts it),
    ``hold`` continues from an output another command set; ``hits`` counts limit actions."""

    kind = "stage"
    linear = False

    def __init__(self, label: str) -> None:
        self.label = label
        self.hits = 0

    def reset(self) -> None:
        pass

    def hold(self, y: np.ndarray) -> None:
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
                f"{label}: beta={beta!r} is outside (0, 1]: 1 passes the input, smaller smooths more"
            )
        self.beta = float(beta)
        self.state: np.ndarray | None = None

    def reset(self) -> None:
        self.state = None

    def hold(self, y: np.ndarray) -> None:
        self.state = np.array(y, dtype=float)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if self.state is None:
            self.state = x.copy()
        else:
            self.state = (1.0 - self.beta) * self.state + self.beta * x
        return self.state.copy()

    def state_space(self, dim: int) -> StateSpace:
        b, i = self.beta, np.eye(dim)
        return StateSpace((1 - b) * i, b * i, (1 - b) * i, b * i)

    def describe(self) -> dict[str, Any]:
        return {"type": self.kind, "beta": self.beta}


class LowPass(Stage):
    """Second-order biquad (transposed direct form II), unity DC gain."""

    kind, linear = "lowpass", True

    def __init__(self, label: str, cutoff_hz: float, dt: float, kind: str = "butterworth") -> None:
        super().__init__(label)
        from scipy import signal

        nyq = 0.5 / dt
        if not (0.0 < float(cutoff_hz) < nyq):
            raise StageError(
                f"{label}: cutoff_hz={cutoff_hz!r}: expected a frequency in (0, {nyq:g}) Hz "
                f"(the Nyquist frequency at step_period {dt})"
            )
        if kind not in ("butterworth", "critical"):
            raise StageError(f"{label}: kind={kind!r}: expected butterworth or critical")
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

    def hold(self, y: np.ndarray) -> None:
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
    """Per-axis rate (and optional jerk) limits on the output's step-to-step change."""

    kind = "rate_limit"

    def __init__(
        self, label: str, dim: int, dt: float, max_increase: Any, max_decrease: Any, max_jerk: Any = None
    ) -> None:
        super().__init__(label)
        self.dt = dt
        self.up = _axis(label, "max_increase", max_increase, dim) * dt
        self.down = _axis(label, "max_decrease", max_decrease, dim) * dt
        self.jerk = None if max_jerk is None else _axis(label, "max_jerk", max_jerk, dim) * dt * dt
        self.raw = {"max_increase": max_increase, "max_decrease": max_decrease, "max_jerk": max_jerk}
        self.prev: np.ndarray | None = None
        self.du: np.ndarray | None = None

    def reset(self) -> None:
        self.prev, self.du = None, None

    def hold(self, y: np.ndarray) -> None:
        self.prev, self.du = np.array(y, dtype=float), np.zeros_like(np.asarray(y, dtype=float))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if self.prev is None:
            self.hold(x)
            return x.copy()
        assert self.du is not None
        want = x - self.prev
        lo, hi = -self.down, self.up
        if self.jerk is not None:
            lo, hi = np.maximum(lo, self.du - self.jerk), np.minimum(hi, self.du + self.jerk)
            lo = np.minimum(lo, hi)  # a jerk bound tighter than the rate bound: the jerk wins
        du = np.clip(want, lo, hi)
        self.hits += int(np.count_nonzero(du != want))
        self.prev, self.du = self.prev + du, du
        return self.prev.copy()

    def describe(self) -> dict[str, Any]:
        return {"type": self.kind, **{k: v for k, v in self.raw.items() if v is not None}}


class Deadband(Stage):
    """Values whose magnitude is below ``width`` become 0."""

    kind = "deadband"

    def __init__(self, label: str, dim: int, width: Any) -> None:
        super().__init__(label)
        self.width = _axis(label, "width", width, dim)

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
        self.lo = _axis(label, "min", min, dim, positive=False)
        self.hi = _axis(label, "max", max, dim, positive=False)
        if np.any(self.lo > self.hi):
            raise StageError(f"{label}: min={min!r} exceeds max={max!r} on some axis")

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        y = np.clip(x, self.lo, self.hi)
        self.hits += int(np.count_nonzero(y != x))
        return y

    def describe(self) -> dict[str, Any]:
        return {"type": self.kind, "min": self.lo.tolist(), "max": self.hi.tolist()}
