"""Trivial brake torque laws for tests, benchmarks and open-loop studies (not the anti-skid controller)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ebrake_common.checks import check_number
from ebrake_common.measurement import Measurement


@dataclass(frozen=True)
class ConstantTorque:
    """The same torque on both wheels at every step.

    Parameters
    ----------
    torque : float
        Brake torque per wheel, N m, >= 0.
    """

    torque: float

    def __post_init__(self) -> None:
        check_number("ConstantTorque", "torque", self.torque, low=0.0, unit="N m")

    def __call__(self, measurement: Measurement) -> tuple[float, float]:
        """Command for any step: (torque, torque), N m."""
        return (self.torque, self.torque)


@dataclass(slots=True)  # slots: faster field access on the per-step path
class SlipPI:
    """PI regulation of each wheel's measured slip to a fixed set point.

    T = clip(kp e + ki integral(e dt), 0, max_torque), e = target - lambda_measured, with the
    integral frozen while the output saturates (anti-windup). Slip is measured as
    1 - r w / v. Keeps state: use a fresh instance per landing.

    Parameters
    ----------
    target_slip : float
        Slip set point, in (0, 1).
    wheel_radius : float
        r used to compute the measured slip, m, > 0.
    kp : float
        Proportional gain, N m per unit slip, >= 0.
    ki : float
        Integral gain, N m per unit slip per s, >= 0.
    max_torque : float
        Output limit, N m, > 0.
    """

    target_slip: float
    wheel_radius: float
    kp: float
    ki: float
    max_torque: float
    _integral_left: float = field(default=0.0, init=False, repr=False)
    _integral_right: float = field(default=0.0, init=False, repr=False)
    _last_time: float = field(default=math.nan, init=False, repr=False)

    def __post_init__(self) -> None:
        check_number("SlipPI", "target_slip", self.target_slip, low=0.0, high=1.0, low_open=True, high_open=True)
        check_number("SlipPI", "wheel_radius", self.wheel_radius, low=0.0, low_open=True, unit="m")
        check_number("SlipPI", "kp", self.kp, low=0.0, unit="N m")
        check_number("SlipPI", "ki", self.ki, low=0.0, unit="N m/s")
        check_number("SlipPI", "max_torque", self.max_torque, low=0.0, low_open=True, unit="N m")

    def __call__(self, measurement: Measurement) -> tuple[float, float]:
        """Command for this step's measurement, N m (left, right)."""
        # The two wheels written out, fields read once: the benchmarks run this law every step, and
        # a loop over the wheels with a list of integrals cost as much as a third of the plant step.
        time = measurement.time
        last = self._last_time
        dt = 0.0 if last != last else time - last  # NaN before the first step
        self._last_time = time
        v = measurement.speed
        wl, wr = measurement.wheel_rates
        target, radius, kp, ki, tmax = self.target_slip, self.wheel_radius, self.kp, self.ki, self.max_torque
        error = target - (1.0 - radius * wl / v)
        integral = self._integral_left + error * dt * ki
        left = kp * error + integral
        # Anti-windup: the integral moves only while the output is inside [0, max_torque].
        if left >= 0.0 and left <= tmax:
            self._integral_left = integral
        elif left < 0.0:
            left = 0.0
        elif left > tmax:
            left = tmax
        error = target - (1.0 - radius * wr / v)
        integral = self._integral_right + error * dt * ki
        right = kp * error + integral
        if right >= 0.0 and right <= tmax:
            self._integral_right = integral
        elif right < 0.0:
            right = 0.0
        elif right > tmax:
            right = tmax
        return (left, right)
