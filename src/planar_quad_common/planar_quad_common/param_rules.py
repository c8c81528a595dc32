"""Node parameters' specs and checks, and the one rule of which values they take, without rclpy:
the nodes declare them (:mod:`planar_quad_common.params`) and pure cores that take the same
settings (the suppressor's Gymnasium wrapper) check them by the same rule (:func:`value_refusal`).

The type rule: a parameter's default fixes its type; an integer is taken where a floating-point
number is expected (``sched_slice:=0``, ``obs_scale:=[1, 1]``: the floats they mean), never the
other way round (``80.0`` for an integer is refused, ``1.7`` never truncated); booleans are no
numbers and strings no lists.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from planar_quad_common.excerpt import excerpt


class Unset(enum.Enum):
    """The type of a parameter without a default (the node derives its value when unset);
    rclpy's ``Parameter.Type`` members serve as well."""

    INTEGER_ARRAY = "INTEGER_ARRAY"
    DOUBLE_ARRAY = "DOUBLE_ARRAY"
    STRING_ARRAY = "STRING_ARRAY"


Check = Callable[[Any], "str | None"]


@dataclass(frozen=True)
class ParamSpec:
    """A node parameter: default (which fixes its type), description, and a validity check.

    ``check(value)`` returns the reason a value is refused, or None. ``read_only`` parameters
    can be set at start-up (command line, YAML) but not changed at runtime.
    """

    name: str
    default: Any
    description: str
    check: Check | None = None
    read_only: bool = False
    constraints: str = ""


def one_of(*choices: str) -> Check:
    """Refuse anything but the listed strings."""
    return lambda v: None if v in choices else f"expected one of {', '.join(map(repr, choices))}"


class Ranged:
    """A numeric check that knows its range, as the text documentation and the descriptor's
    ``additional_constraints`` show (every numeric parameter has one)."""

    def __init__(self, check: Callable[[Any], str | None], span: str) -> None:
        self.check, self.span = check, span

    def __call__(self, v: Any) -> str | None:
        return self.check(v)


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def int_in(lo: int, hi: int) -> Ranged:
    """Refuse anything but integers in [lo, hi] (e.g. what a message's uint32 field can carry)."""
    span = f"[{lo}, {hi}]"
    return Ranged(lambda v: None if _is_int(v) and lo <= v <= hi else f"expected an integer in {span}", span)


def _finite(v: Any) -> bool:
    return (
        not isinstance(v, bool)
        and isinstance(v, (int, float))
        and v == v
        and v not in (float("inf"), float("-inf"))
    )


def number_in(
    lo: float | None = None, hi: float | None = None, *, lo_open: bool = False, hi_open: bool = False
) -> Ranged:
    """Refuse non-finite numbers and numbers outside the interval given."""
    left = "(" if lo_open else "["
    right = ")" if hi_open else "]"
    span = f"{left}{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}{right}"

    def check(v: Any) -> str | None:
        if not _finite(v):
            return "expected a finite number"
        if lo is not None and (v < lo or (lo_open and v == lo)):
            return f"expected a value in {span}"
        if hi is not None and (v > hi or (hi_open and v == hi)):
            return f"expected a value in {span}"
        return None

    return Ranged(check, span)


def zero_or_in(lo: float, hi: float) -> Ranged:
    """0 (off) or a number in [lo, hi] (a period whose tiny values would only burn CPU)."""
    span = f"0 or [{lo}, {hi}]"
    inside = number_in(lo, hi)
    return Ranged(
        lambda v: None if _finite(v) and (v == 0 or inside(v) is None) else f"expected {span}", span
    )


#: The fair-scheduler slice of the realtime chain's nodes (simulator, policy, suppressor): one spec,
#: applied to every thread of the node's process when the node is built (:mod:`.sched`).
SCHED_SLICE = ParamSpec(
    "sched_slice",
    0.0,
    "Normal scheduling's time slice (s) for every thread of the node's process: 0.0001-0.1 asks the "
    "kernel (Linux 6.12 or later, any user) for a shorter turn than its default, so the node "
    "preempts a busy neighbour as soon as its message or tick comes; it gets no more CPU. 0 = the "
    "kernel's default. A kernel that cannot: a warning, the default slice.",
    zero_or_in(1e-4, 0.1),
    True,
)


def parse_topic_counts(entries: list[str]) -> dict[str, int]:
    """``['quad/cmd=2', ...]`` to ``{'quad/cmd': 2}``; empty entries are ignored."""
    out = {}
    for e in entries:
        if not str(e).strip():
            continue
        name, sep, count = str(e).partition("=")
        if not sep or not name.strip() or not count.strip().isdigit():
            raise ValueError(f"entry {e!r}: expected 'topic=N' with N a non-negative integer")
        out[name.strip()] = int(count)
    return out


def parsed_by(parse: Callable[[list[str]], object]) -> Check:
    """A ParamSpec check for a list ``parse`` reads: its ValueError's message is the reason."""

    def check(v: Any) -> str | None:
        try:
            parse(list(v))
        except ValueError as exc:
            return str(exc)
        return None

    return check


#: ParamSpec check for a 'topic=N' list.
topic_counts_check = parsed_by(parse_topic_counts)


def float_list_check(v: Any) -> str | None:
    """ParamSpec check for a list of finite floats (a DOUBLE_ARRAY parameter's values)."""
    ok = not isinstance(v, str) and all(isinstance(x, float) and math.isfinite(x) for x in v)
    return None if ok else "expected a list of finite floats"


def string_list_check(v: Any) -> str | None:
    """ParamSpec check for a list of non-empty strings."""
    ok = not isinstance(v, str) and all(isinstance(x, str) and x.strip() for x in v)
    return None if ok else "expected a list of non-empty strings"


def span_text(check: Check | None) -> str:
    """The range a check documents (``Ranged``), or ''."""
    return f"range {check.span}" if isinstance(check, Ranged) else ""


#: What each type is called in a refusal.
TYPE_WORDS = {
    "BOOL": "a boolean (true/false)",
    "INTEGER": "an integer",
    "DOUBLE": "a floating-point number",
    "STRING": "a string",
    "INTEGER_ARRAY": "a list of integers",
    "DOUBLE_ARRAY": "a list of numbers",
    "STRING_ARRAY": "a list of strings",
    "BOOL_ARRAY": "a list of booleans",
    "BYTE_ARRAY": "a list of bytes",
}


def type_name(default: Any) -> str:
    """The type (a :data:`TYPE_WORDS` key) a spec's default fixes."""
    if isinstance(default, enum.Enum):  # Unset, or rclpy's Parameter.Type
        return str(default.name)
    if isinstance(default, bool):
        return "BOOL"
    if isinstance(default, int):
        return "INTEGER"
    if isinstance(default, float):
        return "DOUBLE"
    if isinstance(default, str):
        return "STRING"
    items = list(default)
    kinds = {type_name(x) for x in items}
    if len(kinds) == 1:
        return f"{kinds.pop()}_ARRAY"
    raise TypeError(f"default {default!r}: expected one type of items")


def value_type(v: Any) -> str:
    """The type of a value as given (a list of integers and floats is a list of numbers)."""
    if isinstance(v, (bool, int, float, str)):
        return type_name(v)
    if isinstance(v, (bytes, bytearray)):
        return "BYTE_ARRAY"
    items = list(v)
    kinds = {type_name(x) if isinstance(x, (bool, int, float, str)) else "?" for x in items}
    if kinds <= {"INTEGER"}:
        return "INTEGER_ARRAY" if items else "EMPTY_ARRAY"
    if kinds <= {"INTEGER", "DOUBLE"}:
        return "DOUBLE_ARRAY"
    return f"{kinds.pop()}_ARRAY" if len(kinds) == 1 else "MIXED_ARRAY"


def widened(spec: ParamSpec, v: Any) -> Any:
    """``v`` as the spec's type when the rule takes it (an integer, or integers, for floats)."""
    want, got = type_name(spec.default), value_type(v)
    if want == "DOUBLE" and got == "INTEGER":
        return float(v)
    if want == "DOUBLE_ARRAY" and got in ("INTEGER_ARRAY", "DOUBLE_ARRAY", "EMPTY_ARRAY"):
        return [float(x) for x in v]
    if want.endswith("_ARRAY") and got == "EMPTY_ARRAY":
        return list(v)
    return v


def value_refusal(spec: ParamSpec, v: Any) -> str | None:
    """Why ``v`` (already :func:`widened`) is refused for ``spec`` (type, then the check), or None."""
    want, got = type_name(spec.default), value_type(v)
    if got != want and not (want.endswith("_ARRAY") and got == "EMPTY_ARRAY"):
        hint = ""
        if want == "INTEGER" and got == "DOUBLE" and math.isfinite(v) and float(v).is_integer():
            hint = f" (write {int(v)}, not {v})"
        return (
            f"parameter {spec.name}={excerpt(v)} refused: expected {TYPE_WORDS.get(want, want)}{hint}, "
            f"got {TYPE_WORDS.get(got, 'a list of mixed types' if got == 'MIXED_ARRAY' else got)}"
        )
    reason = None if spec.check is None else spec.check(v)
    return None if reason is None else f"parameter {spec.name}={excerpt(v)} refused: {reason}"


def checked(specs: list[ParamSpec], values: dict[str, Any], who: str) -> dict[str, Any]:
    """``values`` checked and widened by their specs (ValueError naming the first refused one or
    an unknown name): what a pure core taking node parameters calls."""
    table = {s.name: s for s in specs}
    unknown = sorted(set(values) - set(table))
    if unknown:
        raise ValueError(
            f"{who}: parameter(s) {', '.join(unknown)} unknown; expected among {', '.join(table)}"
        )
    out = {}
    for name, v in values.items():
        w = widened(table[name], v)
        reason = value_refusal(table[name], w)
        if reason is not None:
            raise ValueError(f"{who}: {reason}")
        out[name] = w
    return out
