"""What the controller core takes in and gives out, free of ROS.

In: :class:`~ebrake_common.measurement.Measurement` (step, time, speed, wheel
rates, applied torques: the fields of ``GroundSpeed`` + ``WheelStates``) and the
estimator's :class:`~ebrake_estimator.estimate.SlipEstimate` (the fields of
``FrictionEstimate`` a consumer uses), the same types the simulator and estimator cores
produce, re-exported here. Out: :class:`CommandOut`, the ``BrakeCommand`` fields plus
diagnostics. The MODE_* constants equal the message constants (a test parses the
``.msg`` files to keep them in step).
"""

from __future__ import annotations

from dataclasses import dataclass

from ebrake_common.measurement import Measurement
from ebrake_estimator.estimate import (
    STATUS_DEGRADED,
    STATUS_INVALID,
    STATUS_OK,
    STATUS_STALE,
    STATUS_WARMING_UP,
    USABLE_STATUSES,
    SlipEstimate,
)

__all__ = [
    "LEFT",
    "MODE_FALLBACK",
    "MODE_NAMES",
    "MODE_PILOT",
    "MODE_REGULATING",
    "MODE_RELEASED",
    "RIGHT",
    "STATUS_DEGRADED",
    "STATUS_INVALID",
    "STATUS_OK",
    "STATUS_STALE",
    "STATUS_WARMING_UP",
    "USABLE_STATUSES",
    "WHEELS",
    "CommandOut",
    "Measurement",
    "SlipEstimate",
]

LEFT = 0
RIGHT = 1
WHEELS = 2

MODE_REGULATING = 0
"""Slip regulated to the set point of the selected policy (BrakeCommand.MODE_REGULATING)."""
MODE_PILOT = 1
"""Anti-skid inactive (below its cut-out speed): the pilot's demand is passed through."""
MODE_FALLBACK = 2
"""Slip regulated to the conservative fallback set point: the policy's set point is unusable."""
MODE_RELEASED = 3
"""Wheel-rate or speed data lost: anti-skid released, the pilot's demand is passed through."""

MODE_NAMES = {MODE_REGULATING: "regulating", MODE_PILOT: "pilot", MODE_FALLBACK: "fallback", MODE_RELEASED: "released"}


@dataclass(frozen=True, slots=True)
class CommandOut:
    """The controller's answer to one measurement: the BrakeCommand fields plus diagnostics.

    Attributes
    ----------
    step : int
        Plant step this command answers.
    time : float
        Sim time of the measurement it answers, s.
    torque : tuple of float
        Commanded brake torque (left, right), N m; always finite and in
        [0, min(pilot_demand, actuator max_torque)].
    pilot_demand : float
        Pilot's brake torque demand per wheel, N m.
    slip_setpoint : tuple of float
        Set point in use (left, right), 1; NaN where no slip regulation runs (PILOT, RELEASED).
    mode : tuple of int
        MODE_* per wheel.
    status : str
        Why each wheel is in its mode, human-readable.
    slip : tuple of float
        Measured slip (left, right), 1; NaN where it could not be formed.
    sliding : tuple of float
        Sliding variable s (left, right), 1; NaN where the law did not run.
    limiting : tuple of bool
        Whether anti-skid reduced the pilot's demand on that wheel at this step.
    """

    step: int
    time: float
    torque: tuple[float, float]
    pilot_demand: float
    slip_setpoint: tuple[float, float]
    mode: tuple[int, int]
    status: str
    slip: tuple[float, float]
    sliding: tuple[float, float]
    limiting: tuple[bool, bool]
