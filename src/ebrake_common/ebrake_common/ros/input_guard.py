"""Input validation shared by the node shells: every bad value is rejected with a log line and a counter.

A node keeps one :class:`InputGuard`. Each rejection names the topic (or parameter), the field
and the value, bumps a counter keyed ``"<topic> <field>"`` and is logged: the first rejection of a
key at once, later ones at most every ``log_throttle.WARN_PERIOD_S`` per key with the count since the last line,
so a flood of bad messages cannot flood the log while every kind of fault still shows up. The
counters go out on ``/diagnostics`` (``diagnostic_msgs/DiagnosticArray``, the ROS convention), built
by :meth:`InputGuard.diagnostics`, where a test or an operator reads them.

Also here, because the estimator and the controller check the same measurement topics (the step and stamp
rules are the pure :mod:`ebrake_common.plant_step`):

- :class:`MeasurementLimits`: the plausible range of each measured quantity (node parameters).
- :func:`guard_parameters`: runtime parameter updates with a wrong type, outside the declared
  range or of a parameter read only at startup are rejected, logged and counted the same way.

The lockstep hot path only pays for comparisons: nothing here allocates on a valid message.
"""

from __future__ import annotations

import math
import re
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from ebrake_common.log_throttle import LogThrottle
from ebrake_common.ros.startup_parameters import declare_checked

DIAGNOSTICS_TOPIC = "/diagnostics"
MAX_FRAME_ID_CHARS = 256
"""Longest ``header.frame_id`` a measurement may carry (the simulator sends none); longer is rejected unread."""
_NUMBER = re.compile(r"[-+]?[0-9][0-9.e+-]*")
REASONS = ("duplicate", "out of order", "late", "stale", "in the future", "jumps back", "ahead of")
"""Reasons counted apart as well: the sequence and stamp faults."""


class InputGuard:
    """Counters and rate-limited log lines of one node's rejected inputs.

    Parameters
    ----------
    logger : rclpy logger
        Where the lines go (``node.get_logger()``).
    name : str
        Name of the node's entry in ``/diagnostics``, e.g. ``"controller: inputs"``.
    """

    def __init__(self, logger, name: str) -> None:
        self.counts: Counter[str] = Counter()
        self.by_reason: Counter[str] = Counter()
        """Counts of ``"<topic> <field> (<reason>)"`` for the sequence and stamp reasons (``REASONS``)."""
        self.total = 0
        self.last = ""
        """Text of the latest rejection of an input tied to a plant step (topic, field, value, why)."""
        self.last_step = -1
        """Plant step of that rejection (-1: none yet)."""
        self.last_any = ""
        """Text of the latest rejection of any kind (parameters included)."""
        self._logger = logger
        self._name = name
        self._throttle = LogThrottle()
        self._said_count: dict[str, int] = {}
        """Count of each kind's key when its last line went out."""

    def reject(self, topic: str, field: str, value: object, why: str, step: int = -1) -> None:
        """Count and log one rejected value: ``topic`` (or ``parameter``), ``field``, ``value`` and the reason."""
        key = f"{topic} {field}"
        self.counts[key] += 1
        reason = next((r for r in REASONS if r in why), None)
        if reason is not None:
            self.by_reason[f"{key} ({reason})"] += 1
        self.total += 1
        self.last_any = f"{topic} {field} = {_show(value)} ({why})"
        if step >= 0:
            self.last, self.last_step = self.last_any, step
        # Throttled per kind of fault (field, kind of value, reason without its numbers): a stuck sensor
        # gives one line a second, while NaN, inf, a negative value or a stale stamp each get theirs.
        kind = f"{key} {_value_class(value)} {_NUMBER.sub('#', why)}"
        if self._throttle.allow(kind):
            since = self.counts[key] - self._said_count.get(kind, 0)
            more = f", {since - 1} more since the last line" if 1 < since < self.counts[key] else ""
            where = f" at step {step}" if step >= 0 else ""
            self._logger.warning(
                f"rejected {topic} {field} = {_show(value)}{where}: {why} ({self.counts[key]} rejected{more})"
            )
            self._said_count[kind] = self.counts[key]

    def diagnostics(self, stamp_ns: int, extra: dict[str, object] | None = None) -> DiagnosticArray:
        """The counters (and ``extra`` values) as a ``DiagnosticArray`` stamped ``stamp_ns`` (sim time, ns)."""
        msg = DiagnosticArray()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
        status = DiagnosticStatus()
        status.level = DiagnosticStatus.WARN if self.total else DiagnosticStatus.OK
        status.name = self._name
        status.message = f"last rejected: {self.last_any}" if self.total else "no input rejected"
        values = [KeyValue(key="rejected_total", value=str(self.total))]
        values += [KeyValue(key=f"rejected {key}", value=str(n)) for key, n in sorted(self.counts.items())]
        values += [KeyValue(key=f"rejected {key}", value=str(n)) for key, n in sorted(self.by_reason.items())]
        values += [KeyValue(key=key, value=str(value)) for key, value in (extra or {}).items()]
        status.values = values
        msg.status = [status]
        return msg


def _value_class(value: object) -> str:
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf"
        return "negative" if value < 0.0 else "number"
    return type(value).__name__


def _show(value: object) -> str:
    if isinstance(value, float):
        return repr(value)
    return repr(value) if isinstance(value, str) else str(value)


def stamp_seconds(stamp) -> float:
    """A ``builtin_interfaces/Time`` as float seconds."""
    return stamp.sec + 1e-9 * stamp.nanosec


def frame_id_problem(guard: InputGuard, topic: str, msg) -> bool:
    """Reject (count, log its length, not its text) a message whose ``header.frame_id`` is too long; True if so."""
    size = len(msg.header.frame_id)
    if size <= MAX_FRAME_ID_CHARS:
        return False
    guard.reject(topic, "header.frame_id", f"<{size} characters>", f"longer than {MAX_FRAME_ID_CHARS}", msg.step)
    return True


@dataclass(frozen=True)
class MeasurementLimits:
    """Plausible ranges of the measured quantities; a value outside is a sensor or link fault, not data.

    The negative bounds leave room for sensor noise around zero (a locked wheel, a released brake):
    the defaults are 20 noise sigmas of the P180 sensors (0.05 rad/s, 10 N m).

    Parameters
    ----------
    max_speed : float
        Highest plausible ground speed, m/s (>= 0 is required too: an aircraft does not roll backwards).
    min_wheel_rate, max_wheel_rate : float
        Range of a wheel angular rate, rad/s.
    min_torque, max_torque : float
        Range of a measured brake torque, N m.
    """

    max_speed: float = 150.0
    min_wheel_rate: float = -1.0
    max_wheel_rate: float = 1000.0
    min_torque: float = -200.0
    max_torque: float = 20000.0

    def speed(self, value: float) -> str | None:
        """Why ``value`` is not a plausible ground speed, or None."""
        return _range_problem(value, 0.0, self.max_speed, "m/s")

    def wheel_rate(self, value: float) -> str | None:
        """Why ``value`` is not a plausible wheel rate, or None."""
        return _range_problem(value, self.min_wheel_rate, self.max_wheel_rate, "rad/s")

    def torque(self, value: float) -> str | None:
        """Why ``value`` is not a plausible measured brake torque, or None."""
        return _range_problem(value, self.min_torque, self.max_torque, "N m")


def checked_speed(guard: InputGuard, limits: MeasurementLimits, topic: str, msg) -> float:
    """The ground speed of a GroundSpeed message, NaN (rejected and counted by ``guard``) when implausible."""
    speed = msg.speed
    if (why := limits.speed(speed)) is not None:
        guard.reject(topic, "speed", speed, why, msg.step)
        return math.nan
    return speed


def checked_wheels(
    guard: InputGuard, limits: MeasurementLimits, topic: str, msg
) -> tuple[tuple[float, float], tuple[float, float]]:
    """Wheel rates (rad/s) and torques (N m) of a WheelStates message; implausible values NaN, rejected, counted."""
    # tolist(): the fixed-size arrays as Python floats in one call (indexing makes numpy scalars, slow to compare).
    rates, torques = msg.angular_rate.tolist(), msg.brake_torque.tolist()
    for i in (0, 1):
        w, tq = rates[i], torques[i]
        if (why := limits.wheel_rate(w)) is not None:
            guard.reject(topic, f"angular_rate[{i}]", w, why, msg.step)
            w = math.nan
        if (why := limits.torque(tq)) is not None:
            guard.reject(topic, f"brake_torque[{i}]", tq, why, msg.step)
            tq = math.nan
        rates[i], torques[i] = w, tq
    return (rates[0], rates[1]), (torques[0], torques[1])


def _range_problem(value: float, low: float, high: float, unit: str) -> str | None:
    if low <= value <= high:  # False for NaN
        return None
    if not math.isfinite(value):
        return "not a finite number"
    return f"outside [{low:g}, {high:g}] {unit}"


LIMIT_DESCRIPTIONS = {
    "max_speed": ("highest plausible measured ground speed (m/s)", 0.0, 1000.0),
    "min_wheel_rate": ("lowest plausible measured wheel rate; below zero only by sensor noise (rad/s)", -1e6, 0.0),
    "max_wheel_rate": ("highest plausible measured wheel rate (rad/s)", 0.0, 1e6),
    "min_torque": ("lowest plausible measured brake torque; below zero only by sensor noise (N m)", -1e7, 0.0),
    "max_torque": ("highest plausible measured brake torque (N m)", 0.0, 1e7),
}


def declare_limits(node: Node, prefix: str = "limits.", read_only: bool = False) -> MeasurementLimits:
    """Declare the ``limits.*`` parameters on ``node`` and return them as :class:`MeasurementLimits`.

    Raises
    ------
    ValueError
        A value of the wrong type or outside its range, naming the parameter (see ``declare_checked``).
    """
    defaults = MeasurementLimits()
    values = {}
    for name, (description, low, high) in LIMIT_DESCRIPTIONS.items():
        descriptor = ParameterDescriptor(
            description=description,
            floating_point_range=[FloatingPointRange(from_value=low, to_value=high)],
            read_only=read_only,
        )
        values[name] = float(declare_checked(node, prefix + name, getattr(defaults, name), descriptor).value)
    return MeasurementLimits(**values)


def parameter_problem(node: Node, param: Parameter) -> str | None:
    """Why the node's declared descriptor makes rclpy reject ``param`` (type, range, undeclared), or None."""
    if not node.has_parameter(param.name):
        return "not a parameter of this node"
    descriptor = node.describe_parameter(param.name)
    if descriptor.read_only:
        return "read-only"
    if not descriptor.dynamic_typing and param.type_.value != descriptor.type:
        return f"wrong type {param.type_.name}, expected {Parameter.Type(descriptor.type).name}"
    value = param.value
    if param.type_ == Parameter.Type.DOUBLE and descriptor.floating_point_range:
        r = descriptor.floating_point_range[0]
        if not r.from_value <= value <= r.to_value:
            return f"outside the declared range [{r.from_value:g}, {r.to_value:g}]"
    if param.type_ == Parameter.Type.INTEGER and descriptor.integer_range:
        r = descriptor.integer_range[0]
        if not r.from_value <= value <= r.to_value:
            return f"outside the declared range [{r.from_value}, {r.to_value}]"
    return None


def guard_parameters(
    node: Node,
    guard: InputGuard,
    startup_only: Callable[[str], bool] | Iterable[str] = (),
    on_reject: Callable[[], None] | None = None,
) -> Callable[[str], bool]:
    """Log and count every rejected runtime parameter update of ``node``; refuse the startup-only ones.

    A pre-set callback sees each update before rclpy checks it against the descriptors, so a wrong
    type or an out-of-range value (which rclpy refuses silently) gets its log line and counter
    (key ``"parameter <name>"``); an on-set callback refuses the parameters for which
    ``startup_only(name)`` is true (the node reads them once). A node's own on-set callback, for
    checks across parameters, calls ``guard.reject("parameter", name, value, why)`` itself.
    ``on_reject`` runs after a request with a rejection, for the node to publish its
    ``/diagnostics`` at once: its next periodic message may never come (the roll can end first).

    Returns
    -------
    callable
        The ``startup_only`` predicate, for the node's own callback.
    """
    if not callable(startup_only):
        names = frozenset(startup_only)

        def startup_only(name: str) -> bool:
            return name in names

    def pre_set(params: list[Parameter]) -> list[Parameter]:
        rejected = False
        for param in params:
            why = parameter_problem(node, param)
            if why is None and startup_only(param.name):
                why = "read at startup only"
            if why is not None:
                guard.reject("parameter", param.name, param.value, why)
                rejected = True
        if rejected and on_reject is not None:
            on_reject()
        return params

    def on_set(params: list[Parameter]) -> SetParametersResult:
        fixed = [p.name for p in params if startup_only(p.name)]
        if fixed:
            return SetParametersResult(successful=False, reason=f"{', '.join(fixed)}: read at startup only")
        return SetParametersResult(successful=True)

    node.add_pre_set_parameters_callback(pre_set)
    node.add_on_set_parameters_callback(on_set)
    return startup_only
