"""Tire torque r F_x of one wheel from its measured applied torque and filtered angular acceleration.

Eq. (1) for the wheel, J w' = r F_x - T_b, read backwards: r F_x = T_b + J w'. This is the
friction reconstruction of section III (mu = (J w' + T_b) / (r F_z)) without the division
by the load, which the slip law does not need (sliding_mode.py). w' comes from the
filtered differentiator s / (tau s + 1)^2 of ``ebrake_estimator.derivative_filter``; the
controller runs its own, with a shorter tau than the estimator's, because the law acts on
it at every step and its lag (2 tau) adds to the actuator's.
"""

from __future__ import annotations

import math

from ebrake_estimator.derivative_filter import FilteredDifferentiator


class TireTorqueObserver:
    """Streaming tire-torque estimate of one wheel.

    Parameters
    ----------
    wheel_inertia : float
        Wheel inertia J of the controller's model, kg m^2, > 0.
    time_constant : float
        tau of the differentiator, s, > 0.
    max_gap : float
        Longest time between two samples the filter bridges, s, > 0; after a longer gap
        (lost data) it restarts at rest, so the first estimate is the quasi-static T_b.
    """

    def __init__(self, wheel_inertia: float, time_constant: float, max_gap: float) -> None:
        self._j = float(wheel_inertia)
        self._max_gap = float(max_gap)
        self._rate = FilteredDifferentiator(time_constant)
        self._last_time = -math.inf

    def update(self, time: float, wheel_rate: float, torque: float) -> float:
        """Take one finite sample (time s, wheel rate rad/s, applied torque N m); return r F^_x, N m.

        A sample at the time of the previous one (the same measurement answered twice) leaves
        the filter as it is; time going backwards or a gap over ``max_gap`` restarts it.
        """
        dt = time - self._last_time
        if dt != 0.0:
            if 0.0 < dt <= self._max_gap:
                self._rate.step(wheel_rate, dt)
            else:
                self._rate.reset(wheel_rate)
            self._last_time = time
        return torque + self._j * self._rate.derivative
