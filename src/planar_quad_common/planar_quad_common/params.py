"""Node parameters declared once, with descriptors, and validated at start-up and at runtime.

A node lists :class:`ParamSpec` s and calls :func:`declare_params`: every set (command line,
YAML, ``ros2 param set``) goes through one set-parameters callback that refuses a wrong type
or a bad value naming the parameter, the value and what was expected.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

from planar_quad_common.param_rules import (  # noqa: F401  (the specs' names, re-exported for the nodes)
    SCHED_SLICE,
    Check,
    ParamSpec,
    Ranged,
    Unset,
    float_list_check,
    int_in,
    number_in,
    one_of,
    parse_topic_counts,
    parsed_by,
    span_text,
    string_list_check,
    topic_counts_check,
    value_refusal,
    value_type,
    widened,
    zero_or_in,
)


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

    # One type rule for every parameter (param_rules): an integer where a float is expected is
    # the float it means (sched_slice:=0, obs_scale:=[1, 1]), at start-up and at runtime alike.
    def widen(params: list[Parameter[Any]]) -> list[Parameter[Any]]:
        return [_widened(p, table[p.name]) if p.name in table else p for p in params]

    node.add_pre_set_parameters_callback(widen)
    overrides = getattr(node, "_parameter_overrides", {})
    for s in specs:
        if s.name in overrides:  # a start-up value: declaration calls no pre-set callback
            overrides[s.name] = _widened(overrides[s.name], s)
        # Every parameter is typed dynamically (those without a default declared unset), so the
        # type is checked in ``validate`` by the one rule and a value of the wrong type is refused
        # naming the parameter, the value and the type expected, like any bad value.
        typed_unset = isinstance(s.default, (Parameter.Type, Unset))
        node.declare_parameter(
            s.name,
            None if typed_unset else s.default,
            ParameterDescriptor(
                description=s.description,
                read_only=s.read_only and locked is None,
                additional_constraints=s.constraints or span_text(s.check),
                dynamic_typing=True,
            ),
        )
    declaring["now"] = False
    if on_change is not None:
        node.add_post_set_parameters_callback(
            lambda params: on_change({p.name: p.value for p in params if p.name in table})
        )
    return {s.name: _value_or_none(node, s.name) for s in specs}


def _widened(p: Parameter[Any], spec: ParamSpec) -> Parameter[Any]:
    """``p`` as the spec's type when the rule takes it (param_rules.widened), else ``p``."""
    if p.value is None:
        return p
    value = list(p.value) if p.type_.name.endswith("_ARRAY") else p.value
    w = widened(spec, value)
    return p if value_type(w) == value_type(value) else Parameter(p.name, value=w)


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
    value = list(p.value) if p.type_.name.endswith("_ARRAY") else p.value
    return value_refusal(spec, value)


def _value_or_none(node: Node, name: str) -> Any:
    try:
        return node.get_parameter(name).value
    except ParameterUninitializedException:
        return None
