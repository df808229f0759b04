"""Declare a node's parameters so that a bad startup value is one line naming the parameter and what it allows.

rclpy refuses a value of the wrong type (``-p pilot.torque:=8000`` for a double) or outside the
descriptor's range while the node is being built, with an exception whose text is rclpy's
(``Invalid parameter value (100.0) for parameter. Reason: ...``). :func:`declare_checked` turns
those into a ``ValueError`` that the node's ``main`` prints as its one fatal line (exit status 2):
``parameter input_wait must be a floating-point number in [0, 10], got 100.0``.
"""

from __future__ import annotations

import re

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

_GIVEN_TYPED = re.compile(r"to '(.*)' of type '(\w+)'")
_GIVEN_VALUE = re.compile(r"^Invalid parameter value \((.*?)\) for parameter")
_KIND = {
    bool: "true or false",
    int: "an integer",
    float: "a floating-point number",
    str: "a string",
}


def allowed(default: object, descriptor: ParameterDescriptor) -> str:
    """What a parameter with this default type and descriptor accepts, e.g. ``an integer in [1, 1000]``."""
    kind = _KIND.get(type(default), f"of type {type(default).__name__}")
    if descriptor.floating_point_range:
        r = descriptor.floating_point_range[0]
        kind += f" in [{r.from_value:g}, {r.to_value:g}]"
    elif descriptor.integer_range:
        r = descriptor.integer_range[0]
        kind += f" in [{r.from_value}, {r.to_value}]"
    return kind


def declare_checked(node: Node, name: str, default: object, descriptor: ParameterDescriptor) -> Parameter:
    """``node.declare_parameter`` whose type or range error is a one-line ``ValueError`` naming the parameter.

    Raises
    ------
    ValueError
        ``parameter <name> must be <type> in [<low>, <high>], got <value> (<reason>)``.
    """
    try:
        return node.declare_parameter(name, default, descriptor)
    except InvalidParameterTypeException as exc:
        match = _GIVEN_TYPED.search(str(exc))
        given = f"{match.group(1)} ({match.group(2)})" if match else str(exc)
        if match and isinstance(default, float) and match.group(2) == "INTEGER":
            given += f"; write {match.group(1)}.0"
        raise ValueError(f"parameter {name} must be {allowed(default, descriptor)}, got {given}") from None
    except InvalidParameterValueException as exc:
        match = _GIVEN_VALUE.search(str(exc))
        given = match.group(1) if match else str(exc)
        raise ValueError(f"parameter {name} must be {allowed(default, descriptor)}, got {given}") from None
