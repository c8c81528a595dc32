"""Node parameters declared once, with descriptors, and validated at start-up and at runtime.

A node lists :class:`ParamSpec` s and calls :func:`declare_params`: every set (command line,
YAML, ``ros2 param set``) goes through one set-parameters callback that refuses a wrong type
or a bad value naming the parameter, the value and what was expected.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

from planar_quad_common.excerpt import excerpt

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


def declare_params(
    node: Node,
    specs: Sequence[ParamSpec],
    on_change: Callable[[dict[str, Any]], None] | None = None,
    locked: Callable[[], bool] | None = None,
) -> dict[str, Any]:
    """Declare ``specs`` with descriptors, validate every set (start-up and runtime) in a
    set-parameters callback, and call ``on_change`` with the accepted new values.

    A declared parameter cannot be deleted (``ros2 param delete``, a set to NOT_SET): rclpy
    would undeclare it and the node would read None. ``locked``: read-only specs are not
    marked read-only in their descriptors but refused while ``locked()`` is true (a lifecycle
    node: while configured), so they can be corrected while it is not."""
    table = {s.name: s for s in specs}
    declaring = {"now": True}

    def validate(params: list[Parameter[Any]]) -> SetParametersResult:
        for p in params:
            spec = table.get(p.name)
            reason = None if spec is None else _refusal(p, spec, declaring["now"], locked)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(validate)
    # A parameter without a default is declared with its type fixed, and rclpy checks that type
    # before any callback of ours ("Wrong parameter type, expected '8' got '7'"): an integer list
    # for a list of floats is taken as the floats it means, [1, 2] as [1.0, 2.0].
    float_lists = {s.name for s in specs if s.default is Parameter.Type.DOUBLE_ARRAY}

    def widen(params: list[Parameter[Any]]) -> list[Parameter[Any]]:
        return [
            Parameter(p.name, Parameter.Type.DOUBLE_ARRAY, [float(x) for x in p.value])
            if p.name in float_lists and p.type_ == Parameter.Type.INTEGER_ARRAY
            else p
            for p in params
        ]

    if float_lists:
        node.add_pre_set_parameters_callback(widen)
    for s in specs:
        # Types are checked in ``validate`` (dynamic typing on), so a value of the wrong type is
        # refused naming the parameter, the value and the type expected, like any bad value.
        typed_unset = isinstance(s.default, Parameter.Type)
        node.declare_parameter(
            s.name,
            s.default,
            ParameterDescriptor(
                description=s.description,
                read_only=s.read_only and locked is None,
                additional_constraints=s.constraints or span_text(s.check),
                dynamic_typing=not typed_unset,
            ),
        )
    declaring["now"] = False
    if on_change is not None:
        node.add_post_set_parameters_callback(
            lambda params: on_change({p.name: p.value for p in params if p.name in table})
        )
    return {s.name: _value_or_none(node, s.name) for s in specs}


_TYPE_WORDS = {
    Parameter.Type.BOOL: "a boolean (true/false)",
    Parameter.Type.INTEGER: "an integer",
    Parameter.Type.DOUBLE: "a floating-point number (write 1.0, not 1)",
    Parameter.Type.STRING: "a string",
    Parameter.Type.INTEGER_ARRAY: "a list of integers",
    Parameter.Type.DOUBLE_ARRAY: "a list of floating-point numbers",
    Parameter.Type.STRING_ARRAY: "a list of strings",
    Parameter.Type.BOOL_ARRAY: "a list of booleans",
}


def _refusal(
    p: Parameter[Any], spec: ParamSpec, declaring: bool, locked: Callable[[], bool] | None
) -> str | None:
    """Why a value of a declared parameter is refused, or None."""
    if p.value is None:
        if declaring:
            return None  # a typed parameter left unset at declaration (the node derives it)
        return f"parameter {p.name} cannot be deleted: the node needs a value; set one instead"
    if spec.read_only and locked is not None and locked():
        return f"parameter {p.name} is read-only while the node is configured (clean it up first)"
    want = _param_type(spec.default)
    if p.type_ != want:
        return (
            f"parameter {p.name}={excerpt(p.value)} refused: expected "
            f"{_TYPE_WORDS.get(want, want.name)}, got {_TYPE_WORDS.get(p.type_, p.type_.name)}"
        )
    reason = None if spec.check is None else spec.check(p.value)
    return None if reason is None else f"parameter {p.name}={excerpt(p.value)} refused: {reason}"


def span_text(check: Check | None) -> str:
    """The range a check documents (``Ranged``), or ''."""
    return f"range {check.span}" if isinstance(check, Ranged) else ""


def _param_type(default: Any) -> Parameter.Type:
    """The parameter type a spec's default fixes (a Type for parameters without a default)."""
    return default if isinstance(default, Parameter.Type) else Parameter.Type.from_parameter_value(default)


def _value_or_none(node: Node, name: str) -> Any:
    try:
        return node.get_parameter(name).value
    except ParameterUninitializedException:
        return None
