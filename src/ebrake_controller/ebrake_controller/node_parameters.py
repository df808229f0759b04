"""The controller node's own parameters, read once at startup (the core's are :mod:`ebrake_controller.parameters`).

Besides these the node declares ``limits.*`` (``ebrake_common.ros.input_guard.MeasurementLimits``).
Table and meaning: docs/nodes.md, "controller_node".
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields

from rcl_interfaces.msg import ParameterDescriptor

from ebrake_common.parameter_table import descriptor, rate_descriptor
from ebrake_common.step_reach import StepReach
from ebrake_controller.parameters import PARAMETERS
from ebrake_controller.timeliness import InputWaits

MIN_LOCKSTEP_TIMEOUT_S = 0.001
"""Lowest ``lockstep_timeout`` of the simulator, wall s: in lockstep it passes at most one unanswered step per this."""
TICK_SLACK_STEPS = 20
"""Wall clock: steps an input may lead the last answer at once (/clock ticks come every 10 ms of sim time there)."""

NODE_PARAMETERS: dict[str, tuple[str | None, tuple[float, float] | None]] = {
    "decimation": ("estimator tick spacing in plant steps (match the estimator)", (1, 1000)),
    "lockstep": ("wait for each step's inputs", None),
    "input_wait": (
        "lockstep: 0 waits for every input of a step until stall_timeout (deterministic); > 0, for fault injection"
        " only, the longest wait before answering without it (keep below the simulator's lockstep_timeout), wall s",
        (0.0, 10.0),
    ),
    "stall_timeout": (
        "lockstep with input_wait 0: wall time a step may wait for an input before the run fails as stalled (keep"
        " below the simulator's stall_timeout), s",
        (0.1, 3600.0),
    ),
    "lost_input_wait": ("wait for an input that last did not come in time (lost or late), wall s", (0.0, 10.0)),
    "rate_hz": (None, (10.0, 100000.0)),  # the estimator's too: ebrake_common.parameter_table.rate_descriptor
    "session": ("sender id put in every /brake_command, agreed with the simulator's session, 1", (0, 2**63 - 1)),
    "aircraft_file": ("aircraft YAML; empty: P180", None),
    "command_readers": (
        "strict lockstep: readers of /brake_command to wait for before the first answer (the simulator, and a"
        " recorder if one records), so that none misses the first commands; 0: no wait, 1",
        (0, 100),
    ),
}
"""Per parameter, in declaration order: its description (None: the shared one) and closed range (integer bounds:
an integer range)."""


@dataclass(frozen=True)
class NodeParameters:
    """The node's own parameters; each must lie in its :data:`NODE_PARAMETERS` range.

    Parameters
    ----------
    decimation : int
        Estimator tick spacing in plant steps (the estimator's ``decimation``).
    lockstep : bool
        Wait for each step's inputs; False for wall-clock runs.
    input_wait : float
        Lockstep: 0 waits for every input until ``stall_timeout``; > 0 (fault injection) the
        longest wait before answering without it, wall s.
    stall_timeout : float
        Strict lockstep: wall time a step may wait for an input before the run fails, s.
    lost_input_wait : float
        Wait for an input that last did not come in time, wall s.
    rate_hz : float
        The simulator's step rate, Hz: a message of step k must be stamped k / rate_hz.
    session : int
        Sender id put in every /brake_command (the simulator's ``session``).
    aircraft_file : str
        Aircraft and actuator YAML of the controller; empty: the P180.
    command_readers : int
        Strict lockstep: readers of /brake_command the node waits for before its first answer, 1.
    """

    decimation: int = 10
    lockstep: bool = True
    input_wait: float = 0.0
    stall_timeout: float = 10.0
    lost_input_wait: float = 0.002
    rate_hz: float = 1000.0
    session: int = 0
    aircraft_file: str = ""
    command_readers: int = 1

    def __post_init__(self) -> None:
        for field in fields(self):
            bounds = NODE_PARAMETERS[field.name][1]
            value = getattr(self, field.name)
            if bounds is not None and not bounds[0] <= value <= bounds[1]:  # False for NaN
                raise ValueError(f"NodeParameters.{field.name} must be in [{bounds[0]}, {bounds[1]}], got {value!r}")

    def waits(self) -> InputWaits:
        """The waits for a step's inputs: wall-clock mode waits for a step's second measurement at most half a period.

        In wall-clock mode nothing waits for an estimate (:class:`InputWaits` with ``lockstep``
        False), and both waits are half a plant period, whatever ``input_wait`` and
        ``lost_input_wait`` say.
        """
        if self.lockstep:
            return InputWaits(True, self.input_wait, self.lost_input_wait, self.stall_timeout)
        half_period = 0.5 / self.rate_hz
        return InputWaits(False, half_period, half_period, self.stall_timeout)

    def reach(self) -> StepReach:
        """How far past the newest answered step an input can be: further is forged (:mod:`ebrake_common.step_reach`).

        The plant passes an unanswered step only after its ``lockstep_timeout`` (>= 1 ms) in
        lockstep, or one per period in wall clock, where /clock ticks also lead by up to
        ``TICK_SLACK_STEPS``.
        """
        if self.lockstep:
            return StepReach(1.0 / MIN_LOCKSTEP_TIMEOUT_S, 1)
        return StepReach(self.rate_hz, TICK_SLACK_STEPS)


def core_parameter_table(defaults: Mapping[str, object]) -> dict[str, tuple[object, ParameterDescriptor]]:
    """The core's parameters (``ebrake_controller.parameters.PARAMETERS``) with ``defaults`` (name -> value)."""
    table = {}
    for name, spec in PARAMETERS.items():
        bounds = None if spec.low is None else (float(spec.low), float(spec.high))
        table[name] = (defaults[name], descriptor(f"{spec.description} ({spec.unit or '-'})", bounds, spec.choices))
    return table


def node_parameter_table() -> dict[str, tuple[object, ParameterDescriptor]]:
    """The node's own parameters (:data:`NODE_PARAMETERS`) with the defaults of :class:`NodeParameters`."""
    return {
        name: (getattr(NodeParameters, name), rate_descriptor() if text is None else descriptor(text, bounds))
        for name, (text, bounds) in NODE_PARAMETERS.items()
    }
