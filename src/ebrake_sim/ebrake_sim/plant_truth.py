"""What the plant reports besides its measurements: the ground truth of a step and its flat per-step rows.

:class:`~ebrake_sim.plant.Plant` gives them (``truth()``, ``record()``, ``log_row()``); ``plant``
and ``landing`` re-export these names.
"""

from __future__ import annotations

from dataclasses import dataclass

TRUTH_COLUMNS = ("time", "position", "speed", "wheel_rate_l", "wheel_rate_r", "slip_l", "slip_r",
                 "friction_l", "friction_r", "normal_load", "torque_l", "torque_r", "segment")  # fmt: skip
"""Order of :meth:`~ebrake_sim.plant.Plant.record`'s row."""
MEASURED_COLUMNS = ("speed", "wheel_rate_l", "wheel_rate_r", "torque_l", "torque_r")
"""Order of a recorded measurement row."""
LOG_COLUMNS = ("command_l", "command_r", *TRUTH_COLUMNS, *(f"measured_{name}" for name in MEASURED_COLUMNS))
"""Order of :meth:`~ebrake_sim.plant.Plant.log_row`: the command that led to the step, its truth and its measurement."""


@dataclass(slots=True)
class Truth:
    """Ground truth of one plant step (what no sensor gives; for evaluation).

    Attributes
    ----------
    step : int
        Plant step index k.
    time : float
        Sim time t_k since touchdown, s.
    position : float
        Distance rolled since touchdown, m.
    speed : float
        True ground speed, m/s.
    wheel_rates : tuple of float
        True wheel angular rates (left, right), rad/s.
    surfaces : tuple of str
        Surface under each wheel (left, right).
    optimal_slip, peak_friction : tuple of float
        lambda* and mu* of the surface under each wheel, 1.
    slip, friction : tuple of float
        True slip lambda and friction coefficient mu of each wheel, 1.
    normal_load : tuple of float
        Vertical load F_z on each main wheel, N.
    torques : tuple of float
        Applied (actuator output) brake torque of each wheel, N m.
    """

    step: int
    time: float
    position: float
    speed: float
    wheel_rates: tuple[float, float]
    surfaces: tuple[str, str]
    optimal_slip: tuple[float, float]
    peak_friction: tuple[float, float]
    slip: tuple[float, float]
    friction: tuple[float, float]
    normal_load: tuple[float, float]
    torques: tuple[float, float]
