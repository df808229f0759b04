"""Declare a node's parameters so that a bad startup value is one line naming the parameter and what it allows.

rclpy refuses a value of the wrong type (``-p pilot.torque:=8000`` for a double) or outside the
descriptor's range while the node is being built, with an exception whose text is rclpy's
(``Invalid parameter value (100.0) for parameter. Reason: ...``). :func:`declare_checked` turns
those into a ``ValueError`` that the node's ``main`` prints as its one fatal line (exit status 2):
``parameter input_wait must be a floating-point number in [0, 10], got 100.0``.

Every node declares its parameters the same way: a table of name -> (default, descriptor), kept in a pure
module of its package beside the settings it feeds, declared in order by :func:`declare_table`.
"""

from __future__ import annotations

import re
from collections.abc import Callable

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from ebrake_common.parameter_table import ParameterTable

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


def declare_table(
    node: Node, table: ParameterTable, read_only: Callable[[str], bool] | bool = True
) -> dict[str, object]:
    """Declare every parameter of ``table`` in order (:func:`declare_checked`); returns name -> value.

    ``read_only`` marks which are read at startup only (all of them by default): a runtime update of
    one is then refused by rclpy, not silently ignored.
    """
    values = {}
    for name, (default, descriptor) in table.items():
        descriptor.read_only = read_only(name) if callable(read_only) else read_only
        values[name] = declare_checked(node, name, default, descriptor).value
    return values
