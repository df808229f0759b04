"""Sensor model: what the brake system measures, with seeded noise and an optional wheel encoder."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from itertools import chain
from pathlib import Path

import numpy as np

from ebrake_common.aircraft import default_aircraft_file
from ebrake_common.checks import check_int, check_number
from ebrake_common.measurement import Measurement, new_measurement
from ebrake_common.yamlio import build, read_yaml

NOISE_BLOCK = 4096
"""Steps of noise drawn per call of the generator; fixed so that a seed gives one sequence."""


@dataclass(frozen=True)
class SensorParams:
    """Sensor imperfections; all zero gives ideal sensors.

    Parameters
    ----------
    speed_noise : float
        Standard deviation of the white noise on the measured ground speed, m/s, >= 0.
    wheel_rate_noise : float
        Standard deviation of the white noise on each measured wheel angular rate, rad/s, >= 0.
    torque_noise : float
        Standard deviation of the white noise on each measured applied brake torque, N m, >= 0.
    encoder_counts : int
        Counts per revolution of an incremental wheel encoder, >= 0; the measured rate is then
        the count difference over one step (quantized to 2 pi / (counts dt)). 0: no encoder,
        the rate is measured directly.
    """

    speed_noise: float
    wheel_rate_noise: float
    torque_noise: float
    encoder_counts: int = 0

    def __post_init__(self) -> None:
        owner = type(self).__name__
        check_number(owner, "speed_noise", self.speed_noise, low=0.0, unit="m/s")
        check_number(owner, "wheel_rate_noise", self.wheel_rate_noise, low=0.0, unit="rad/s")
        check_number(owner, "torque_noise", self.torque_noise, low=0.0, unit="N m")
        check_int(owner, "encoder_counts", self.encoder_counts, low=0)


class Sensors:
    """Turns the true state of each step into a :class:`Measurement`.

    Parameters
    ----------
    params : SensorParams
        Noise levels and encoder resolution.
    dt : float
        Plant step, s (the encoder differences counts over one step).
    enabled : bool
        False gives ideal sensors (truth runs): no noise, no quantization.

    Attributes
    ----------
    noise : iterator of tuple of float
        The noise of each step in turn, already scaled: sigma_i z_i of (speed m/s, rates rad/s
        left, right, torques N m left, right); :meth:`reset` restarts it. :meth:`measure` takes one
        row per call; the plant takes the rows itself when there is no encoder, adding them inline
        on its per-step path.
    """

    def __init__(self, params: SensorParams, dt: float, enabled: bool) -> None:
        self.params = params
        self.enabled = enabled
        self._dt = dt
        # Standard deviations of the five noisy channels (speed, rate L, R, torque L, R), as a row that
        # scales a whole block of standard normals at once (numpy's float64 product is Python's).
        self._sigma = np.array([params.speed_noise, params.wheel_rate_noise, params.wheel_rate_noise,
                                params.torque_noise, params.torque_noise])  # fmt: skip
        self._counts_per_rad = params.encoder_counts / (2.0 * math.pi)
        self._rate_per_count = 0.0 if params.encoder_counts == 0 else 1.0 / (self._counts_per_rad * dt)
        self.reset(0, (0.0, 0.0), (0.0, 0.0))

    def reset(self, seed: int, angles: tuple[float, float], rates: tuple[float, float]) -> None:
        """Start a new run: reseed the noise and prime the encoder with the wheel state at step 0.

        Parameters
        ----------
        seed : int
            Seed of the noise generator, >= 0.
        angles : tuple of float
            Wheel angles at step 0, rad.
        rates : tuple of float
            Wheel rates at step 0, rad/s; the encoder's previous count assumes this rate before step 0.
        """
        self._rng = np.random.default_rng(seed)
        self.noise: Iterator[tuple[float, ...]] = chain.from_iterable(self._blocks())
        self._counts = [
            math.floor((a - w * self._dt) * self._counts_per_rad) for a, w in zip(angles, rates, strict=True)
        ]

    def _blocks(self) -> Iterator[Iterator[tuple[float, ...]]]:
        """Blocks of NOISE_BLOCK steps of scaled noise, drawn as they are needed."""
        # A block at a time: one generator call and one scaling per NOISE_BLOCK steps, not per step;
        # rows as tuples via the columns (half the cost of converting row by row to lists). Iterated
        # through chain, a step's row is fetched in C, with no Python call per step.
        while True:
            block = self._rng.standard_normal((NOISE_BLOCK, 5)) * self._sigma
            yield zip(*block.T.tolist(), strict=True)

    def measure(
        self, step: int, time: float, speed: float, angles: tuple[float, float], rates: tuple[float, float],
        torques: tuple[float, float],
    ) -> Measurement:  # fmt: skip
        """Measurement of step ``step`` from the true speed (m/s), wheel angles (rad), rates (rad/s), torques (N m).

        Call once per step, in step order: the encoder differences consecutive calls and the noise
        stream advances by one step per call.
        """
        if not self.enabled:
            return Measurement(step, time, speed, rates, torques)
        wl, wr = rates
        if self._rate_per_count:
            left = math.floor(angles[0] * self._counts_per_rad)
            right = math.floor(angles[1] * self._counts_per_rad)
            wl = (left - self._counts[0]) * self._rate_per_count
            wr = (right - self._counts[1]) * self._rate_per_count
            self._counts = [left, right]
        noise = next(self.noise)
        m = new_measurement(Measurement)  # Measurement(step, time, ...), see new_measurement
        m.step = step
        m.time = time
        m.speed = speed + noise[0]
        m.wheel_rates = (wl + noise[1], wr + noise[2])
        m.torques = (torques[0] + noise[3], torques[1] + noise[4])
        return m


def load_sensors(path: str | Path | None = None) -> SensorParams:
    """Sensor parameters from the ``sensors:`` section of an aircraft file (default ``config/p180.yaml``).

    Raises
    ------
    FileNotFoundError, ValueError
        Missing file, malformed YAML, unknown or missing keys, or a value out of range.
    """
    path = Path(path) if path else default_aircraft_file()
    doc = read_yaml(path, "aircraft file")
    return build(SensorParams, doc.get("sensors"), f"aircraft file {str(path)!r}: sensors")
