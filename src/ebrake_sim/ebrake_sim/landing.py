"""A whole landing roll in one process (no ROS), for sweeps and tests.

    from ebrake_sim.landing import simulate_landing
    from ebrake_sim.laws import ConstantTorque

    result = simulate_landing("DSW", None, ConstantTorque(2000.0), seed=1)
    print(result.stopping_distance, result.stopping_time)

The loop is exactly the one the ROS node runs (``Plant``: measure, command, step),
so the graph in lockstep mode reproduces these numbers for the same scenario and seed.
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ebrake_sim.aircraft import AircraftParams
from ebrake_sim.plant import REASON_DIVERGED, REASON_MAX_TIME, REASON_STOPPED, LandingConfig, LandingSim, Plant, Truth
from ebrake_sim.runway import Scenario
from ebrake_sim.sensors import Measurement

__all__ = [
    "REASON_DIVERGED",
    "REASON_MAX_TIME",
    "REASON_STOPPED",
    "LandingConfig",
    "LandingRecorder",
    "LandingResult",
    "LandingSim",
    "Measurement",
    "Plant",
    "TorqueLaw",
    "Truth",
    "simulate_landing",
]

TorqueLaw = Callable[[Measurement], Sequence[float]]
"""A brake law: the measurement of step k in, the command (left, right) in N m out."""

TRUTH_COLUMNS = ("time", "position", "speed", "wheel_rate_l", "wheel_rate_r", "slip_l", "slip_r",
                 "friction_l", "friction_r", "normal_load", "torque_l", "torque_r", "segment")  # fmt: skip
"""Order of :meth:`Plant.record`'s row."""


@dataclass(frozen=True)
class LandingResult:
    """Time histories of one roll, one row per step k = 0..K (K the final step).

    Arrays of shape (K + 1,) or (K + 1, 2) (columns left, right). ``command`` row k is the
    command that answered step k; the final row has none (NaN).

    Attributes
    ----------
    scenario : str
        Scenario name.
    seed : int
        Seed of the sensor noise.
    dt : float
        Plant step, s.
    reason : str
        Why the roll ended (``REASON_*``).
    stopping_distance, stopping_time : float
        Where and when the speed crossed the stop speed, m and s (NaN if it did not).
    step : ndarray of int
        Step index.
    time : ndarray
        Sim time since touchdown, s.
    position : ndarray
        Distance rolled, m.
    speed : ndarray
        True ground speed, m/s.
    wheel_rate : ndarray
        True wheel rates, rad/s.
    surface : ndarray of str
        Surface under each wheel.
    optimal_slip, peak_friction : ndarray
        lambda* and mu* under each wheel, 1.
    slip, friction : ndarray
        True slip and friction coefficient, 1.
    normal_load : ndarray
        Vertical load per main wheel, N.
    torque : ndarray
        Applied (actuator output) brake torque, N m.
    measured_speed : ndarray
        Measured ground speed, m/s.
    measured_wheel_rate : ndarray
        Measured wheel rates, rad/s.
    measured_torque : ndarray
        Measured applied torques, N m.
    command : ndarray
        Commanded torques, N m.
    """

    scenario: str
    seed: int
    dt: float
    reason: str
    stopping_distance: float
    stopping_time: float
    step: np.ndarray
    time: np.ndarray
    position: np.ndarray
    speed: np.ndarray
    wheel_rate: np.ndarray
    surface: np.ndarray
    optimal_slip: np.ndarray
    peak_friction: np.ndarray
    slip: np.ndarray
    friction: np.ndarray
    normal_load: np.ndarray
    torque: np.ndarray
    measured_speed: np.ndarray
    measured_wheel_rate: np.ndarray
    measured_torque: np.ndarray
    command: np.ndarray

    def __len__(self) -> int:
        return len(self.time)


def simulate_landing(
    scenario: Scenario | str,
    aircraft: AircraftParams | None,
    torque_law: TorqueLaw,
    config: LandingConfig | None = None,
    seed: int = 0,
) -> LandingResult:
    """Run one landing roll from touchdown to its end, with ``torque_law`` closing the loop.

    Parameters
    ----------
    scenario : Scenario or str
        Runway, or a scenario name / path.
    aircraft : AircraftParams or None
        None: ``config/p180.yaml``.
    torque_law : callable
        Called once per step with that step's :class:`Measurement`; returns the brake
        torques (left, right), N m, finite and >= 0 (saturated by the actuator).
    config : LandingConfig, optional
        Step rate, stop speed, actuators, sensors, ...
    seed : int
        Seed of the sensor noise, >= 0.

    Returns
    -------
    LandingResult

    Raises
    ------
    ValueError
        Bad scenario or parameters, or a torque law that returns a NaN, infinite or
        negative torque (the message gives the step).
    """
    plant = Plant(scenario, aircraft, config)
    plant.reset(seed)
    recorder = LandingRecorder(plant)
    measure, step, before, after = plant.measure, plant.step, recorder.before_step, recorder.after_step
    while not plant.finished:
        m = measure()
        before(m)  # recorded before the law sees it, so a law that mutates it cannot alter the record
        command = torque_law(m)
        try:
            step(command)
        except ValueError as exc:
            raise ValueError(f"torque_law at step {m.step} (t = {m.time:.6f} s): {exc}") from None
        after()
    return recorder.result()


class LandingRecorder:
    """Records a :class:`Plant` step by step into a :class:`LandingResult`, for loops of one's own.

    The loop of :func:`simulate_landing`::

        recorder = LandingRecorder(plant)
        while not plant.finished:
            m = plant.measure()
            recorder.before_step(m)
            plant.step(law(m))
            recorder.after_step()
        result = recorder.result()

    Parameters
    ----------
    plant : Plant
        The plant, reset, at step 0.
    """

    def __init__(self, plant: Plant) -> None:
        self.plant = plant
        # Flat float buffers: appending a row is cheap and the arrays come out without a copy.
        self._truth, self._measured, self._commands = array("d"), array("d"), array("d")

    def before_step(self, measurement: Measurement) -> None:
        """Record the truth and ``measurement`` of the current step (call before ``plant.step``)."""
        self._truth.extend(self.plant.record())
        self._measured.extend((measurement.speed, *measurement.wheel_rates, *measurement.torques))

    def after_step(self) -> None:
        """Record the command that the step just taken applied."""
        self._commands.extend(self.plant.command)

    def result(self) -> LandingResult:
        """The recorded roll; adds the final state's row (without command) unless the roll diverged."""
        plant = self.plant
        # A diverged step left the state of the last recorded row; otherwise the final state gets its own row.
        if plant.reason != REASON_DIVERGED:
            self.before_step(plant.measure())
            self._commands.extend((math.nan, math.nan))
        return _result(
            plant,
            np.frombuffer(self._truth).reshape(-1, len(TRUTH_COLUMNS)),
            np.frombuffer(self._measured).reshape(-1, 5),
            np.frombuffer(self._commands).reshape(-1, 2),
        )


def _result(plant: Plant, truth: np.ndarray, measured: np.ndarray, commands: np.ndarray) -> LandingResult:
    segment = truth[:, 12].astype(int)
    names = np.array([seg.surfaces for seg in plant.scenario.segments])
    curves = [[plant.scenario.curves[name] for name in pair] for pair in names]
    optimum = np.array([[[c.optimal_slip for c in pair], [c.peak_friction for c in pair]] for pair in curves])
    n = len(truth)
    return LandingResult(
        scenario=plant.scenario.name,
        seed=plant.seed,
        dt=plant.dt,
        reason=plant.reason,
        stopping_distance=plant.stopping_distance,
        stopping_time=plant.stopping_time,
        step=np.arange(n),
        time=truth[:, 0],
        position=truth[:, 1],
        speed=truth[:, 2],
        wheel_rate=truth[:, 3:5],
        surface=names[segment],
        optimal_slip=optimum[segment, 0],
        peak_friction=optimum[segment, 1],
        slip=truth[:, 5:7],
        friction=truth[:, 7:9],
        normal_load=np.repeat(truth[:, 9:10], 2, axis=1),
        torque=truth[:, 10:12],
        measured_speed=measured[:, 0],
        measured_wheel_rate=measured[:, 1:3],
        measured_torque=measured[:, 3:5],
        command=commands,
    )
