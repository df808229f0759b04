"""Messages as YAML, in the format of ``ros2 topic echo`` (ros2cli is not installable here).

The format is that of ``rosidl_runtime_py.message_to_yaml`` as ``ros2 topic echo`` uses it:
fields in definition order, nested messages as indented mappings, arrays as block lists
(``- item`` at the indentation of their key, PyYAML's default), PyYAML scalars (``''`` for an
empty string, ``.nan``/``.inf``), no line wrapping, strings and arrays longer than the truncate
length cut to that length with a trailing ``...``; each message is followed by a ``---`` line.
A selected field that is not a message is printed with ``str()``, as ``--field`` does.

Works on rclpy messages and on the messages rosbags deserializes from a bag. Pure: no rclpy.
"""

from __future__ import annotations

import array
import dataclasses
import sys
from typing import Any

import numpy as np
import yaml

DEFAULT_TRUNCATE_LENGTH = 128
"""``ros2 topic echo``'s default ``--truncate-length``."""


def is_message(value: Any) -> bool:
    """Whether ``value`` is a ROS message (rclpy class or rosbags dataclass)."""
    return hasattr(value, "get_fields_and_field_types") or (
        dataclasses.is_dataclass(value) and hasattr(value, "__msgtype__")
    )


def field_names(msg: Any) -> list[str]:
    """Field names of a message in definition order (constants excluded)."""
    if hasattr(msg, "get_fields_and_field_types"):
        return list(msg.get_fields_and_field_types())
    # rosbags declares constants as string-annotated ClassVars, which dataclasses lists as fields.
    return [f.name for f in dataclasses.fields(msg) if "ClassVar" not in str(f.type)]


def get_field(msg: Any, path: str) -> Any:
    """The value at a dotted field path (``header.stamp``).

    Raises
    ------
    ValueError
        If ``path`` is empty or names a field the message does not have.
    """
    names = [n for n in path.split(".") if n]
    if not names:
        raise ValueError(f"invalid field path {path!r}")
    value = msg
    for name in names:
        if not is_message(value) or name not in field_names(value):
            raise ValueError(f"invalid field {path!r}: no field {name!r}")
        value = getattr(value, name)
    return value


def _plain(value: Any, limit: int | None) -> Any:
    if isinstance(value, bytes):
        text = "".join(chr(c) for c in value)
        return text if limit is None or len(text) <= limit else text[:limit] + "..."
    if isinstance(value, str):
        return value if limit is None or len(value) <= limit else value[:limit] + "..."
    if isinstance(value, list | tuple | array.array | np.ndarray):
        items = [_plain(v, limit) for v in (value if limit is None else value[:limit])]
        return items + ["..."] if limit is not None and len(value) > limit else items
    if isinstance(value, np.generic):
        return value.item()
    if is_message(value):
        return message_to_plain(value, limit)
    return value


def message_to_plain(msg: Any, truncate_length: int | None = None) -> dict[str, Any]:
    """A message as nested dicts and lists of Python scalars, fields in definition order.

    Parameters
    ----------
    msg : message
        rclpy or rosbags message.
    truncate_length : int, optional
        Strings and arrays longer than this are cut to it, plus ``"..."``; None keeps all.
    """
    return {name: _plain(getattr(msg, name), truncate_length) for name in field_names(msg)}


def message_to_yaml(msg: Any, truncate_length: int | None = None) -> str:
    """A message as ``ros2 topic echo`` prints it, without the ``---`` separator."""
    return yaml.dump(
        message_to_plain(msg, truncate_length),
        allow_unicode=True,
        width=sys.maxsize,
        default_flow_style=False,
        sort_keys=False,
    )


def echo_text(value: Any, truncate_length: int | None = DEFAULT_TRUNCATE_LENGTH) -> str:
    """One echoed message (or selected field), including its trailing ``---`` line."""
    if is_message(value):
        return message_to_yaml(value, truncate_length) + "---\n"
    return f"{value}\n---\n"
