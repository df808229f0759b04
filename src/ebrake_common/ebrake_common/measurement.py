"""What the sensors report at one plant step: the input of the estimator and of every torque law."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(slots=True)
class Measurement:
    """What the sensors report at one plant step (the input of a torque law).

    Attributes
    ----------
    step : int
        Plant step index k.
    time : float
        Sim time t_k = k dt since touchdown, s.
    speed : float
        Measured ground speed, m/s.
    wheel_rates : tuple of float
        Measured wheel angular rates (left, right), rad/s.
    torques : tuple of float
        Measured applied (actuator output) brake torques (left, right), N m.
    """

    step: int
    time: float
    speed: float
    wheel_rates: tuple[float, float]
    torques: tuple[float, float]


new_measurement = object.__new__
"""``new_measurement(Measurement)`` and the five field assignments build the same object as
``Measurement(...)`` (whose generated ``__init__`` does nothing else) at a third of the cost of
calling the class, which goes through C to a separate Python frame; the per-step paths use it."""
