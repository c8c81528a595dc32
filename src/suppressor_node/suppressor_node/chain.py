"""The filter chain: the stages of :mod:`suppressor_node.filters` in order, built from their
list of mappings (YAML/JSON text in the ``filter_chain`` parameter), refused by name when bad.
No rclpy."""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from suppressor_node.filters import (
    STAGE_TYPES,
    Clamp,
    Deadband,
    LowPass,
    RateLimit,
    Smoother,
    Stage,
    StageError,
    StateSpace,
)


def _build(i: int, spec: Any, dim: int, dt: float) -> Stage:
    if not isinstance(spec, dict) or "type" not in spec:
        raise StageError(f"stage {i}: {spec!r}: expected a mapping with a 'type' ({', '.join(STAGE_TYPES)})")
    kind, args = spec["type"], {k: v for k, v in spec.items() if k != "type"}
    label = f"stage {i} ({kind})"
    allowed = {
        "smoother": {"beta", "tau"},
        "lowpass": {"cutoff_hz", "kind"},
        "rate_limit": {"max_increase", "max_decrease", "max_jerk"},
        "deadband": {"width"},
        "clamp": {"min", "max"},
    }
    if kind not in allowed:
        raise StageError(f"stage {i}: type {kind!r} unknown; expected one of {', '.join(STAGE_TYPES)}")
    extra = sorted(set(args) - allowed[kind])
    if extra:
        raise StageError(
            f"{label}: unknown key(s) {', '.join(extra)}; expected {', '.join(sorted(allowed[kind]))}"
        )
    try:
        return _MAKERS[kind](label, args, dim, dt)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, StageError):
            raise
        raise StageError(f"{label}: {exc}") from None


def _smoother(label: str, args: dict[str, Any], dim: int, dt: float) -> Stage:
    if ("beta" in args) == ("tau" in args):
        raise StageError(f"{label}: give exactly one of beta or tau, got {sorted(args) or 'neither'}")
    if "tau" in args:
        tau = float(args["tau"])
        if not (np.isfinite(tau) and tau > 0):
            raise StageError(f"{label}: tau={args['tau']!r}: expected a time constant > 0 s")
        return Smoother(label, 1.0 - np.exp(-dt / tau))
    return Smoother(label, args["beta"])


_MAKERS = {
    "smoother": _smoother,
    "lowpass": lambda label, a, dim, dt: LowPass(
        label, a.get("cutoff_hz", -1.0), dt, a.get("kind", "butterworth")
    ),
    "rate_limit": lambda label, a, dim, dt: RateLimit(
        label, dim, dt, a.get("max_increase"), a.get("max_decrease"), a.get("max_jerk")
    ),
    "deadband": lambda label, a, dim, dt: Deadband(label, dim, a.get("width")),
    "clamp": lambda label, a, dim, dt: Clamp(label, dim, a.get("min"), a.get("max")),
}


class FilterChain:
    """The stages in order; an empty chain passes its input."""

    def __init__(self, stages: list[Stage], dim: int) -> None:
        self.stages, self.dim = stages, dim

    def reset(self) -> None:
        for s in self.stages:
            s.reset()

    def hold(self, y: np.ndarray) -> None:
        """Continue from ``y`` (a command another source sent): every stage at rest on it."""
        for s in self.stages:
            s.hold(y)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        y = np.asarray(x, dtype=float)
        for s in self.stages:
            y = s(y)
        return y

    @property
    def linear(self) -> bool:
        return all(s.linear for s in self.stages)

    def hits(self) -> dict[str, int]:
        return {s.label: s.hits for s in self.stages if not s.linear}

    def state_space(self) -> StateSpace:
        """The linear stages in series (the others, inactive, are left out: the prediction
        holds while no limit acts)."""
        out = StateSpace.identity(self.dim)
        for s in self.stages:
            ss = s.state_space(self.dim)
            if ss is not None:
                out = out.then(ss)
        return out

    def describe(self) -> list[dict[str, Any]]:
        return [s.describe() for s in self.stages]


def parse_chain(spec: str | list[Any], dim: int, dt: float) -> FilterChain:
    """A chain from its list of stage mappings, or that list as YAML/JSON text; StageError
    naming the stage and the value when one is refused."""
    if isinstance(spec, str):
        import yaml

        try:
            spec = yaml.safe_load(spec) if spec.strip() else []
        except yaml.YAMLError as exc:
            raise StageError(f"filter_chain is not YAML: {str(exc).splitlines()[0]}") from None
    if not isinstance(spec, list):
        raise StageError(
            f"filter_chain={spec!r}: expected a list of stages, e.g. [{{type: smoother, beta: 0.85}}]"
        )
    if not (np.isfinite(dt) and dt > 0):
        raise StageError(f"step_period={dt!r}: expected a period > 0 s")
    return FilterChain([_build(i, s, dim, dt) for i, s in enumerate(spec)], dim)


def chain_text(stages: list[dict[str, Any]]) -> str:
    """A chain as the one-line JSON a ``filter_chain`` parameter takes."""
    return json.dumps(stages)


def ramp_toward(current: np.ndarray, target: np.ndarray, chain: FilterChain, period: float) -> np.ndarray:
    """One step of ``period`` s from ``current`` toward ``target`` within the chain's first rate
    limit (its per-second increase and decrease; no jerk limit); a chain without one goes to
    ``target`` at once."""
    current, target = np.asarray(current, dtype=float), np.asarray(target, dtype=float)
    limit = next((s for s in chain.stages if isinstance(s, RateLimit)), None)
    if limit is None:
        return target.copy()
    scale = period / limit.dt  # the limits per step of the chain, per period of the ramp
    return current + np.clip(target - current, -limit.down * scale, limit.up * scale)
