"""Deterministic, fully populated sample of every ebrake message type.

Every field gets a distinct value derived from its name, so a field that is dropped,
swapped or truncated in transit changes the received message.
"""

from __future__ import annotations

import zlib

import numpy as np

import ebrake_msgs.msg as ebrake_msgs

MESSAGE_TYPES = [
    ebrake_msgs.BrakeCommand,
    ebrake_msgs.FrictionEstimate,
    ebrake_msgs.GroundSpeed,
    ebrake_msgs.GroundTruth,
    ebrake_msgs.SimStatus,
    ebrake_msgs.WheelStates,
]


def _seed(path: str) -> int:
    return zlib.crc32(path.encode()) % 200 + 1


FLOAT_KINDS = ("double", "float")


def _scalar(kind: str, path: str):
    s = _seed(path)
    if kind in FLOAT_KINDS:
        return s + 0.125
    if kind == "string":
        return f"{path}-{s}"
    if kind == "boolean":
        return True  # the default is False, and a sample field must differ from its default
    return s  # integers, within uint8


def fill(msg, path: str = ""):
    """Set every field of ``msg`` (recursively) to its deterministic sample value."""
    for name, kind in msg.get_fields_and_field_types().items():
        here = f"{path}.{name}"
        if "/" in kind:  # nested message
            fill(getattr(msg, name), here)
        elif kind.startswith("sequence<"):  # unbounded: two elements, so that order and length both show
            base = kind[len("sequence<") : -1]
            setattr(msg, name, [_scalar(base, f"{here}[{i}]") for i in range(2)])
        elif kind.endswith("]"):
            base, size = kind[:-1].split("[")
            values = [_scalar(base, f"{here}[{i}]") for i in range(int(size))]
            setattr(msg, name, np.array(values) if base in FLOAT_KINDS else values)
        else:
            setattr(msg, name, _scalar(kind, here))
    return msg


def sample(msg_type):
    """A populated instance of ``msg_type``."""
    return fill(msg_type())


def topic_of(msg_type) -> str:
    """Topic the sample publisher uses for ``msg_type``."""
    return "/sample/" + msg_type.__name__
