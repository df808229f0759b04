"""Electromechanical brake actuator: torque saturation, rate limit and first-order lag.

The actuator output T follows the saturated command c = clip(u, 0, T_max) by

    dT/dt = clip((c - T) / tau, -R, +R),

a first-order lag of time constant tau whose slew is limited to R (the
motor-speed limit of the ball screw). With the command held over a plant step
(zero-order hold), this ODE has a closed-form solution, a ramp at the rate
limit while |c - T| > R tau, then an exponential, which the plant evaluates
exactly at the Runge-Kutta stage times instead of integrating it: the
rate-limit switch then costs no accuracy, and T never leaves [0, T_max].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ebrake_common.aircraft import default_aircraft_file
from ebrake_common.checks import check_number
from ebrake_common.yamlio import build, read_yaml


@dataclass(frozen=True)
class ActuatorParams:
    """Brake actuator parameters (one actuator per main wheel, both alike).

    Parameters
    ----------
    time_constant : float
        Lag time constant tau, s, > 0.
    rate_limit : float
        Slew-rate limit R of the output torque, N m/s, > 0.
    max_torque : float
        Saturation T_max of the output torque, N m, > 0 (the minimum is 0: a brake cannot drive).
    """

    time_constant: float
    rate_limit: float
    max_torque: float

    def __post_init__(self) -> None:
        owner = type(self).__name__
        check_number(owner, "time_constant", self.time_constant, low=0.0, low_open=True, unit="s")
        check_number(owner, "rate_limit", self.rate_limit, low=0.0, low_open=True, unit="N m/s")
        check_number(owner, "max_torque", self.max_torque, low=0.0, low_open=True, unit="N m")

    def saturate(self, command: float) -> float:
        """Command clipped to the actuator range [0, max_torque], N m."""
        return 0.0 if command < 0.0 else (self.max_torque if command > self.max_torque else command)

    def response(self, torque: float, command: float, duration: float) -> float:
        """Exact output after ``duration`` s from output ``torque`` under a held ``command`` (N m)."""
        return lag_response(
            torque,
            self.saturate(command),
            duration,
            math.exp(-duration / self.time_constant),
            self.time_constant,
            self.rate_limit,
        )


def lag_response(
    torque: float, target: float, duration: float, decay: float, time_constant: float, rate: float
) -> float:
    """Exact solution of dT/dt = clip((target - T) / tau, -rate, rate) after ``duration``.

    Parameters
    ----------
    torque : float
        Output at the start, N m.
    target : float
        Held (already saturated) command, N m.
    duration : float
        Elapsed time, s, >= 0.
    decay : float
        exp(-duration / time_constant), passed in because the plant reuses it every step.
    time_constant : float
        tau, s.
    rate : float
        Rate limit R, N m/s.

    Returns
    -------
    float
        Output torque after ``duration``, N m.
    """
    error = target - torque
    band = rate * time_constant
    if -band <= error <= band:
        return target - error * decay
    # Outside the band the rate limit is active: ramp until |error| = R tau, then the lag.
    ramp = (abs(error) - band) / rate
    direction = 1.0 if error > 0.0 else -1.0
    if duration <= ramp:
        return torque + direction * rate * duration
    return target - direction * band * math.exp(-(duration - ramp) / time_constant)


def load_actuator(path: str | Path | None = None) -> ActuatorParams:
    """Actuator parameters from the ``actuator:`` section of an aircraft file (default ``config/p180.yaml``).

    Raises
    ------
    FileNotFoundError, ValueError
        Missing file, malformed YAML, unknown or missing keys, or a value out of range.
    """
    path = Path(path) if path else default_aircraft_file()
    doc = read_yaml(path, "aircraft file")
    return build(ActuatorParams, doc.get("actuator"), f"aircraft file {str(path)!r}: actuator")
