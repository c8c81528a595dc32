"""Node parameters declared once, with descriptors, and validated at start-up and at runtime.

A node lists :class:`ParamSpec` s and calls :func:`declare_params`: every set (command line,
YAML, ``ros2 param set``) goes through one set-parameters callback that refuses a wrong type
or a bad value naming the parameter, the value and what was expected.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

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


def int_at_least(lo: int) -> Check:
    """Refuse anything but integers >= lo (bool is not an integer here)."""
    return lambda v: (
        None if isinstance(v, int) and not isinstance(v, bool) and v >= lo else f"expected an integer >= {lo}"
    )


def int_in(lo: int, hi: int) -> Check:
    """Refuse anything but integers in [lo, hi] (e.g. what a message's uint32 field can carry)."""
    return lambda v: (
        None
        if isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi
        else f"expected an integer in [{lo}, {hi}]"
    )


def number_in(
    lo: float | None = None, hi: float | None = None, *, lo_open: bool = False, hi_open: bool = False
) -> Check:
    """Refuse non-finite numbers and numbers outside the interval given."""

    def check(v: Any) -> str | None:
        if (
            isinstance(v, bool)
            or not isinstance(v, (int, float))
            or v != v
            or v in (float("inf"), float("-inf"))
        ):
            return "expected a finite number"
        left = "(" if lo_open else "["
        right = ")" if hi_open else "]"
        span = f"{left}{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}{right}"
        if lo is not None and (v < lo or (lo_open and v == lo)):
            return f"expected a value in {span}"
        if hi is not None and (v > hi or (hi_open and v == hi)):
            return f"expected a value in {span}"
        return None

    return check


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


def string_list_check(v: Any) -> str | None:
    """ParamSpec check for a list of non-empty strings."""
    ok = not isinstance(v, str) and all(isinstance(x, str) and x.strip() for x in v)
    return None if ok else "expected a list of non-empty strings"


def declare_params(
    node: Node,
    specs: Sequence[ParamSpec],
    on_change: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Declare ``specs`` with descriptors, validate every set (start-up and runtime) in a
    set-parameters callback, and call ``on_change`` with the accepted new values."""
    table = {s.name: s for s in specs}

    def validate(params: list[Parameter[Any]]) -> SetParametersResult:
        for p in params:
            spec = table.get(p.name)
            if spec is None or p.value is None:
                continue  # None: a typed parameter left unset (its default is derived by the node)
            want = _param_type(spec.default)
            if p.type_ != want:
                return SetParametersResult(
                    successful=False,
                    reason=(
                        f"parameter {p.name}={p.value!r} refused: expected "
                        f"{_TYPE_WORDS.get(want, want.name)}, "
                        f"got {_TYPE_WORDS.get(p.type_, p.type_.name)}"
                    ),
                )
            if spec.check is None:
                continue
            reason = spec.check(p.value)
            if reason is not None:
                return SetParametersResult(
                    successful=False, reason=f"parameter {p.name}={p.value!r} refused: {reason}"
                )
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
                read_only=s.read_only,
                additional_constraints=s.constraints,
                dynamic_typing=not typed_unset,
            ),
        )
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


def _param_type(default: Any) -> Parameter.Type:
    """The parameter type a spec's default fixes (a Type for parameters without a default)."""
    return default if isinstance(default, Parameter.Type) else Parameter.Type.from_parameter_value(default)


def _value_or_none(node: Node, name: str) -> Any:
    try:
        return node.get_parameter(name).value
    except ParameterUninitializedException:
        return None
