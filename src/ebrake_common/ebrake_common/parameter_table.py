"""How a node's parameters are described: a table name -> (default, descriptor), with ranged descriptors.

Pure (message types only): the tables live beside the settings they feed, and
``ebrake_common.ros.startup_parameters.declare_table`` declares them on a node.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

ParameterTable = Mapping[str, tuple[object, ParameterDescriptor]]
"""A node's parameters in declaration order: name -> (default, descriptor)."""


def descriptor(
    description: str, bounds: tuple[float, float] | None = None, choices: Sequence[str] = ()
) -> ParameterDescriptor:
    """A parameter's descriptor: closed range (integer bounds: an integer range) and allowed values, if any."""
    result = ParameterDescriptor(description=description)
    if bounds is not None and isinstance(bounds[0], int):
        result.integer_range = [IntegerRange(from_value=bounds[0], to_value=bounds[1])]
    elif bounds is not None:
        result.floating_point_range = [FloatingPointRange(from_value=bounds[0], to_value=bounds[1])]
    if choices:
        result.additional_constraints = "one of: " + ", ".join(choices)
    return result


def rate_descriptor() -> ParameterDescriptor:
    """Descriptor of the ``rate_hz`` parameter of the nodes that check stamps against steps."""
    return descriptor(
        "plant step rate, must equal the simulator's rate_hz: a message of step k must be stamped k / rate_hz (Hz)",
        (10.0, 100000.0),
    )
