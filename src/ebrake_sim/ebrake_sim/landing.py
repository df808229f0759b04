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
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import FunctionType, MethodType

import numpy as np

from ebrake_common.aircraft import AircraftParams
from ebrake_common.measurement import Measurement
from ebrake_sim.plant import (
    REASON_DIVERGED,
    REASON_MAX_TIME,
    REASON_STOPPED,
    LandingConfig,
    LandingSim,
    Plant,
)
from ebrake_sim.plant_truth import LOG_COLUMNS, MEASURED_COLUMNS, TRUTH_COLUMNS, Truth
from ebrake_sim.runway import Scenario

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

# A recorded step is packed to raw doubles at once, truth, measurement and command in one row:
# struct converts it in C, and the floats are freed right away instead of piling up as objects
# until the end (which costs more than the packing: allocation outside the float free list, and
# garbage-collector passes over the rows).
_TRUTH_END = len(TRUTH_COLUMNS)
_MEASURED_END = _TRUTH_END + len(MEASURED_COLUMNS)
_ROW_WIDTH = _MEASURED_END + 2
_pack_observed = struct.Struct(f"{_MEASURED_END}d").pack  # truth and measurement: before_step
_pack_command = struct.Struct("2d").pack  # after_step
# simulate_landing's loop packs the plant's own row instead (Plant.log_row: the command that led to
# the step, its truth and its measurement), one call per step; _log_table puts the columns in order.
_LOG_WIDTH = len(LOG_COLUMNS)
_pack_log = struct.Struct(f"{_LOG_WIDTH}d").pack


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
    recorder._record_roll(torque_law)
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
        self._rows: list[bytes] = []  # one per step: truth, measurement, command (before_step, after_step)
        self._log: list[bytes] = []  # or one per step reached: Plant.log_row (_record_roll)
        self._observed = b""  # truth and measurement recorded by before_step, waiting for the command

    def before_step(self, measurement: Measurement) -> None:
        """Record the truth and ``measurement`` of the current step (call before ``plant.step``)."""
        rates, torques = measurement.wheel_rates, measurement.torques
        measured = (measurement.speed, rates[0], rates[1], torques[0], torques[1])
        self._observed = _pack_observed(*(self.plant.record() + measured))

    def after_step(self) -> None:
        """Record the command that the step just taken applied."""
        self._rows.append(self._observed + _pack_command(*self.plant.command))

    def _record_roll(self, torque_law: TorqueLaw) -> None:
        """Run the plant to its end with ``torque_law``, recording each step: :func:`simulate_landing`'s loop.

        The protocol of the class docstring, but recording the plant's log row (the truth and the
        measurement of each step, and the command that led to it) and reading the plant's
        measurement and end directly: this loop is the in-process simulator's cost, and each method
        call or property per step would add to it (docs/sim.md, "Benchmark").
        """
        plant = self.plant
        step, law, append, pack = plant.step, _direct_call(torque_law), self._log.append, _pack_log
        m = plant.measure()  # the first; each step draws the next
        append(pack(*plant._row))  # plant.log_row()
        while not plant._reason:
            command = law(m)
            try:
                step(command)
            except ValueError as exc:
                raise ValueError(f"torque_law at step {m.step} (t = {m.time:.6f} s): {exc}") from None
            if plant._reason is REASON_DIVERGED:  # no new step: the row stays the last one recorded
                break
            append(pack(*plant._row))
            m = plant._measurement  # plant.measure()

    def result(self) -> LandingResult:
        """The recorded roll; adds the final state's row (without command) unless the roll diverged."""
        plant = self.plant
        if self._log:
            return _result(plant, *_log_table(self._log, plant))
        rows = self._rows
        # A diverged step left the state of the last recorded row; otherwise the final state gets its own row.
        if plant.reason != REASON_DIVERGED:
            self.before_step(plant.measure())
            rows = [*rows, self._observed + _pack_command(math.nan, math.nan)]
        table = np.frombuffer(bytearray().join(rows), dtype=float).reshape(-1, _ROW_WIDTH)
        return _result(plant, table[:, :_TRUTH_END], table[:, _TRUTH_END:_MEASURED_END], table[:, _MEASURED_END:])


def _log_table(log: list[bytes], plant: Plant) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Truth, measurement and command tables from packed ``Plant.log_row`` rows, one per step reached.

    Row k holds the command that led to step k, so the command that answered step k is row k + 1's;
    the final row's is NaN or, if the roll diverged, the command of the step that diverged.
    """
    table = np.frombuffer(bytearray().join(log), dtype=float).reshape(-1, _LOG_WIDTH)
    commands = np.empty((len(table), 2))
    commands[:-1] = table[1:, :2]
    commands[-1] = plant.command if plant.reason == REASON_DIVERGED else (math.nan, math.nan)
    return table[:, 2 : 2 + _TRUTH_END], table[:, 2 + _TRUTH_END :], commands


def _direct_call(torque_law: TorqueLaw) -> TorqueLaw:
    """``torque_law`` itself, or for an instance of a class with a plain Python ``__call__``, that bound to it.

    Calling the bound method is the same call (Python looks ``__call__`` up on the type) without the
    detour through the type's call slot, which costs about as much as a short law itself.
    """
    for klass in type(torque_law).__mro__:
        if "__call__" in vars(klass):
            call = vars(klass)["__call__"]  # as stored: a staticmethod or a C slot is left alone
            return MethodType(call, torque_law) if type(call) is FunctionType else torque_law
    return torque_law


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
        # take: the same as names[segment] etc., much faster than numpy's fancy indexing here (docs/sim.md)
        surface=names.take(segment, axis=0),
        optimal_slip=optimum[:, 0].take(segment, axis=0),
        peak_friction=optimum[:, 1].take(segment, axis=0),
        slip=truth[:, 5:7],
        friction=truth[:, 7:9],
        normal_load=np.repeat(truth[:, 9:10], 2, axis=1),
        torque=truth[:, 10:12],
        measured_speed=measured[:, 0],
        measured_wheel_rate=measured[:, 1:3],
        measured_torque=measured[:, 3:5],
        command=commands,
    )
