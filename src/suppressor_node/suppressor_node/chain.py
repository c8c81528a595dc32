"""The filter chain: the stages of :mod:`suppressor_node.filters` in order, built from their
list of mappings (YAML/JSON text in the ``filter_chain`` parameter), refused by name when bad.
A text is parsed once (later uses copy the parsed chain), bounded in stages and characters, and
a refusal quotes at most a short excerpt of it. No rclpy."""

from __future__ import annotations

import copy
import functools
import json
from typing import Any

import numpy as np

from planar_quad_common.excerpt import excerpt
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

#: The most stages a chain may have: each runs on every command (1000 stages blocked a 50 Hz
#: node for seconds).
MAX_STAGES = 64
#: The longest ``filter_chain`` text, in characters (64 stages of a long mapping each fit).
MAX_CHAIN_CHARS = 16384


def _build(i: int, spec: Any, dim: int, dt: float) -> Stage:
    if not isinstance(spec, dict) or "type" not in spec:
        raise StageError(
            f"stage {i}: {excerpt(spec)}: expected a mapping with a 'type' ({', '.join(STAGE_TYPES)})"
        )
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
        raise StageError(f"stage {i}: type {excerpt(kind)} unknown; expected one of {', '.join(STAGE_TYPES)}")
    extra = sorted(set(args) - allowed[kind])
    if extra:
        raise StageError(
            f"{label}: unknown key(s) {', '.join(extra)}; expected {', '.join(sorted(allowed[kind]))}"
        )
    for key, value in args.items():
        if key != "kind" and not _numbers(value):
            raise StageError(
                f"{label}: {key}={excerpt(value)}: expected a number or a list of numbers, got "
                f"{_kind_of(value)} (YAML reads yes/true as a boolean and quoted values as strings)"
            )
    try:
        return _MAKERS[kind](label, args, dim, dt)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, StageError):
            raise
        raise StageError(f"{label}: {excerpt(str(exc), 200)}") from None


def _numbers(v: Any) -> bool:
    """A number, or a non-empty list of numbers (per axis); booleans and strings are neither."""

    def one(x: Any) -> bool:
        return isinstance(x, (int, float)) and not isinstance(x, bool)

    return v is None or one(v) or (isinstance(v, list) and bool(v) and all(map(one, v)))


def _kind_of(v: Any) -> str:
    if isinstance(v, bool):
        return f"the boolean {str(v).lower()}"
    if isinstance(v, str):
        return "a string"
    return f"a {type(v).__name__}"


def _smoother(label: str, args: dict[str, Any], dim: int, dt: float) -> Stage:
    if ("beta" in args) == ("tau" in args):
        raise StageError(f"{label}: give exactly one of beta or tau, got {sorted(args) or 'neither'}")
    if "tau" in args:
        tau = float(args["tau"])
        if not (np.isfinite(tau) and tau > 0):
            raise StageError(f"{label}: tau={excerpt(args['tau'])}: expected a time constant > 0 s")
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

    def hold(self, y: np.ndarray, dy: np.ndarray | None = None) -> None:
        """Continue from ``y``, the output sent last (reached by the change ``dy``; None: at
        rest, e.g. after a command another source sent): every stage on it."""
        for s in self.stages:
            s.hold(y, dy)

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
    """A fresh chain from its list of stage mappings, or that list as YAML/JSON text (parsed
    once per text: later calls copy it); StageError naming the stage and the value when one is
    refused, or the bound a chain exceeds."""
    if isinstance(spec, str):
        return copy.deepcopy(_parsed_text(spec, dim, dt))
    return _chain_of(spec, dim, dt)


def check_chain(text: str, dim: int, dt: float) -> None:
    """StageError if ``text`` is no valid chain (parsed once per text, nothing copied)."""
    _parsed_text(text, dim, dt)


@functools.cache
def _no_alias_loader() -> type:
    """PyYAML's safe loader without aliases (a 374-byte alias bomb is a list of millions once
    expanded, and so is its printout)."""
    import yaml

    class NoAliasLoader(yaml.SafeLoader):
        def compose_node(self, parent: Any, index: Any) -> Any:
            if self.check_event(yaml.AliasEvent):
                anchor = self.peek_event().anchor
                raise StageError(
                    f"filter_chain: YAML aliases (*{excerpt(anchor, 20)}) are not accepted; "
                    "write each stage out"
                )
            return super().compose_node(parent, index)

    return NoAliasLoader


@functools.lru_cache(maxsize=32)
def _parsed_text(text: str, dim: int, dt: float) -> FilterChain:
    """The chain of a ``filter_chain`` text, parsed and checked once (callers copy it)."""
    import yaml

    if len(text) > MAX_CHAIN_CHARS:
        raise StageError(
            f"filter_chain of {len(text)} characters refused: at most {MAX_CHAIN_CHARS} "
            f"(MAX_CHAIN_CHARS), {excerpt(text, 60)}"
        )
    try:
        spec = yaml.load(text, Loader=_no_alias_loader()) if text.strip() else []  # noqa: S506
    except yaml.YAMLError as exc:
        raise StageError(f"filter_chain is not YAML: {excerpt(str(exc).splitlines()[0], 200)}") from None
    return _chain_of(spec, dim, dt)


def _chain_of(spec: Any, dim: int, dt: float) -> FilterChain:
    if not isinstance(spec, list):
        raise StageError(
            f"filter_chain={excerpt(spec)}: expected a list of stages, e.g. [{{type: smoother, beta: 0.85}}]"
        )
    if len(spec) > MAX_STAGES:
        raise StageError(f"filter_chain of {len(spec)} stages refused: at most {MAX_STAGES} (MAX_STAGES)")
    if not (np.isfinite(dt) and dt > 0):
        raise StageError(f"step_period={excerpt(dt)}: expected a period > 0 s")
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
