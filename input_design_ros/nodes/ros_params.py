"""Declare a node's parameters from the one table, read them, and validate changes.

Parameters are declared with dynamic typing so ``u_min: [-1, 1]`` (integers in YAML) is as
good as ``[-1.0, 1.0]``; the table's kind, range and choices are then enforced by
:func:`input_design_ros.config.coerce`, the same check the CLI applies to the same file.
"""

from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterValueException, ParameterUninitializedException
from rclpy.node import Node

from input_design_ros.config import ConfigError, coerce, resolve
from input_design_ros.parameters import DOUBLE, INTEGER, OPEN_SECTIONS, params_for

_BIG = 1e300


def descriptor(p) -> ParameterDescriptor:
    d = ParameterDescriptor(description=p.description, read_only=p.read_only, dynamic_typing=True)
    extra = []
    if p.choices:
        extra.append("one of " + ", ".join(p.choices))
    if p.kind == DOUBLE and (p.minimum is not None or p.maximum is not None):
        d.floating_point_range = [FloatingPointRange(
            from_value=-_BIG if p.minimum is None else float(p.minimum),
            to_value=_BIG if p.maximum is None else float(p.maximum))]
    elif p.kind == INTEGER and (p.minimum is not None or p.maximum is not None):
        d.integer_range = [IntegerRange(
            from_value=-(2**62) if p.minimum is None else int(p.minimum),
            to_value=2**62 if p.maximum is None else int(p.maximum))]
    elif p.minimum is not None or p.maximum is not None:
        extra.append(f"each in [{p.minimum}, {p.maximum}]")
    d.additional_constraints = "; ".join([f"kind {p.kind}", *extra])
    return d


def declare(node: Node, kind: str) -> dict[str, Any]:
    """Declare every row ``kind`` reads (plus ``plant.*`` overrides for the bridge) and return
    the validated values; :class:`ConfigError` with one line naming the field otherwise."""
    values: dict[str, Any] = {}
    for p in params_for(kind):
        try:
            param = node.declare_parameter(p.name, p.default, descriptor(p))
        except InvalidParameterValueException as exc:
            raise ConfigError(f"{p.name}: {exc}") from None
        values[p.name] = _value(param)
    for name in node._parameter_overrides:  # the open sections have no fixed list of keys
        if name.startswith(OPEN_SECTIONS) and not node.has_parameter(name):
            param = node.declare_parameter(name, None, ParameterDescriptor(dynamic_typing=True, read_only=True))
            values[name] = _value(param)
    resolved = resolve(values, kind)
    node.add_on_set_parameters_callback(_on_set)
    return resolved


def _value(param):
    try:
        return param.value
    except ParameterUninitializedException:
        return None


def _on_set(params) -> SetParametersResult:
    """Changes at run time (``ros2 param set``) pass the same check as the file did."""
    for p in params:
        try:
            coerce(p.name, p.value)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
    return SetParametersResult(successful=True)
