"""(slip, friction) pairs from measurements by inverting the wheel dynamics of eq. (1).

Slip is lambda = (v - r w) / v from the ground speed v and the wheel rate w.
Friction follows from J dw/dt = r F_x - T_b with F_x = mu F_z(v):
mu = (J dw/dt + T_b) / (r F_z(v)), with the modelled vertical load F_z.

dw/dt comes from the filtered differentiator D(s) = s / (tau s + 1)^2 of
``derivative_filter.py``. By default (``ReconstructionConfig.filter_signals``)
v, w and T_b also go through the matching low-pass L(s) = 1 / (tau s + 1)^2,
so every term of the inversion carries the same lag: because
L[J w' + T_b] = J D[w] + L[T_b] = r L[F_x] exactly, the pair is the (slip,
friction) of the low-passed motion, which stays on the friction curve, delayed
by about 2 tau, instead of a time-aligned slip paired with a friction whose
inertia term lags. Details and the choice of tau are in docs/estimator.md.

The sample-by-sample form (:class:`WheelReconstructor`) and the batch form
(:func:`reconstruct_batch`) apply the same rules and give identical numbers.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from ebrake_estimator.derivative_filter import FilteredDifferentiator, filter_batch


class WheelDynamics(Protocol):
    """What the inversion needs from the aircraft model (``ebrake_common.aircraft.AircraftParams`` fits).

    Attributes
    ----------
    wheel_radius : float
        Rolling radius r, m.
    wheel_inertia : float
        Wheel moment of inertia J about its axle, kg m^2.
    """

    wheel_radius: float
    wheel_inertia: float

    def normal_load(self, speed: float) -> float:
        """Vertical load F_z on one main wheel at ground speed ``speed`` (m/s), N, >= 0."""
        ...


@dataclass(frozen=True)
class WheelModel:
    """Explicit wheel parameters and load law, for callers without an ``AircraftParams``.

    Parameters
    ----------
    wheel_radius : float
        Rolling radius r, m, > 0.
    wheel_inertia : float
        Wheel moment of inertia J, kg m^2, >= 0.
    load : Callable[[float], float]
        Vertical load F_z(v) on the wheel, N, for a ground speed v in m/s.
    """

    wheel_radius: float
    wheel_inertia: float
    load: Callable[[float], float]

    def __post_init__(self) -> None:
        if not math.isfinite(self.wheel_radius) or self.wheel_radius <= 0.0:
            raise ValueError(f"WheelModel.wheel_radius must be a finite number > 0 m, got {self.wheel_radius!r}")
        if not math.isfinite(self.wheel_inertia) or self.wheel_inertia < 0.0:
            raise ValueError(
                f"WheelModel.wheel_inertia must be a finite number >= 0 kg m^2, got {self.wheel_inertia!r}"
            )

    def normal_load(self, speed: float) -> float:
        """Vertical load F_z at ground speed ``speed`` (m/s), N."""
        return self.load(speed)


@dataclass(frozen=True)
class ReconstructionConfig:
    """Filter and validity rules of the (slip, friction) reconstruction.

    Parameters
    ----------
    time_constant : float
        tau of the differentiator s / (tau s + 1)^2, s, in (0, 1]. The
        default 0.01 s (the authors' value) is 10 samples at 1 kHz: it lags
        by 2 tau = 20 ms and passes white rate noise of std sigma to the
        derivative as about sigma sqrt(dt / (4 tau^3)) = 16 sigma per second.
    filter_signals : bool
        Low-pass v, w and T_b with the matching L(s) so that slip and friction
        carry the same lag (default); False pairs the raw slip and torque with
        the filtered derivative.
    min_speed : float
        Ground speed below which a pair is rejected, m/s, > 0. Slip error
        grows as (speed noise) / v; the default 5 m/s keeps it at 0.2 per
        m/s of speed noise.
    warmup : float
        Time after a filter (re)start during which pairs are rejected, s,
        >= 0. The start-up transient decays as exp(-t/tau)(1 + t/tau): the
        default 0.1 s (10 tau at the default tau) leaves 5e-4 of it.
    max_gap : float
        Longest time between two usable samples that the filter bridges, s,
        > 0; after a longer gap it restarts (and warms up again).
    min_normal_load : float
        Vertical load below which friction is not computed, N, >= 0: mu
        divides by F_z, so a wheel the lift has (almost) unloaded amplifies
        torque noise without bound.
    lock_speed : float
        Wheel peripheral speed r w at or below which the wheel counts as
        locked, m/s, >= 0. A locked wheel is held by the brake (w' = 0 while
        T_b > r F_x), so the torque no longer measures the friction; and the
        filters remember the lock for a few tau, so the warm-up restarts after
        each locked sample. The default 0.5 m/s is 0.99 slip at 50 m/s and
        far above wheel-rate noise (0.0125 m/s at r = 0.25 m, 0.05 rad/s).
    """

    time_constant: float = 0.01
    filter_signals: bool = True
    min_speed: float = 5.0
    warmup: float = 0.1
    max_gap: float = 0.05
    min_normal_load: float = 100.0
    lock_speed: float = 0.5

    def __post_init__(self) -> None:
        checks = (
            ("time_constant", 0.0 < self.time_constant <= 1.0, "in (0, 1] s"),
            ("min_speed", 0.0 < self.min_speed < math.inf, "a finite number > 0 m/s"),
            ("warmup", 0.0 <= self.warmup < math.inf, "a finite number >= 0 s"),
            ("max_gap", 0.0 < self.max_gap < math.inf, "a finite number > 0 s"),
            ("min_normal_load", 0.0 <= self.min_normal_load < math.inf, "a finite number >= 0 N"),
            ("lock_speed", 0.0 <= self.lock_speed < math.inf, "a finite number >= 0 m/s"),
        )
        for name, ok, allowed in checks:
            if not ok:
                raise ValueError(f"ReconstructionConfig.{name} must be {allowed}, got {getattr(self, name)!r}")


class Rejection(enum.IntEnum):
    """Why a sample gave no pair. The first four also keep the sample out of the filters."""

    NONFINITE = 1
    """A NaN or infinite time, speed, wheel rate or torque."""
    NON_INCREASING_TIME = 2
    """Time not after the last sample the filters took (duplicate or reordered message)."""
    NEGATIVE_SPEED = 3
    """Ground speed < 0."""
    NEGATIVE_WHEEL_RATE = 4
    """Wheel rate < 0 (a braked wheel never spins backwards)."""
    LOCKED = 5
    """Wheel peripheral speed at or below ``lock_speed``: the brake holds the wheel, eq. (1) does not apply."""
    WARMUP = 6
    """Filters (re)started, or the wheel last locked, less than ``warmup`` ago."""
    LOW_SPEED = 7
    """Ground speed below ``min_speed``: slip ill-conditioned."""
    UNLOADED = 8
    """Modelled vertical load below ``min_normal_load``: friction ill-conditioned."""


class WheelReconstructor:
    """Streaming (slip, friction) reconstruction for one braked wheel.

    Parameters
    ----------
    wheel : WheelDynamics
        Wheel radius, inertia and vertical-load model (an ``AircraftParams``
        or a :class:`WheelModel`).
    config : ReconstructionConfig
        Filter and validity rules.
    """

    def __init__(self, wheel: WheelDynamics, config: ReconstructionConfig = ReconstructionConfig()) -> None:
        self._radius = float(wheel.wheel_radius)
        self._inertia = float(wheel.wheel_inertia)
        self._load = wheel.normal_load
        self._config = config
        self._speed = FilteredDifferentiator(config.time_constant)
        self._rate = FilteredDifferentiator(config.time_constant)
        self._torque = FilteredDifferentiator(config.time_constant)
        self._last_time = -math.inf
        self._start_time = -math.inf
        self._accepted = 0
        self._rejected = dict.fromkeys(Rejection, 0)

    @property
    def config(self) -> ReconstructionConfig:
        """The rules this reconstructor applies."""
        return self._config

    @property
    def accepted(self) -> int:
        """Number of samples that gave a pair."""
        return self._accepted

    @property
    def rejected(self) -> dict[Rejection, int]:
        """Number of samples rejected, by reason (a copy)."""
        return dict(self._rejected)

    def reset(self) -> None:
        """Forget the filter state (next sample restarts and warms up); counts are kept."""
        # An infinite gap to the next sample is what restarts the filters.
        self._last_time = -math.inf

    def update(self, speed: float, wheel_rate: float, brake_torque: float, time: float) -> tuple[float, float] | None:
        """Take one sample; return its (slip, friction) pair or None if rejected (counted by reason).

        Parameters
        ----------
        speed : float
            Measured ground speed v, m/s.
        wheel_rate : float
            Measured wheel angular rate w, rad/s.
        brake_torque : float
            Applied brake torque T_b, N m (positive brakes).
        time : float
            Sample time, s. Taking a time stamp rather than a step length
            makes the streaming and batch forms agree exactly and survives
            lost messages.

        Returns
        -------
        tuple of float or None
            (slip, friction), both dimensionless, or None.
        """
        reason = self._take(speed, wheel_rate, brake_torque, time)
        if reason is not None:
            self._rejected[reason] += 1
            return None
        pair = self._pair(speed)
        if isinstance(pair, Rejection):
            self._rejected[pair] += 1
            return None
        self._accepted += 1
        return pair

    def _take(self, speed: float, wheel_rate: float, brake_torque: float, time: float) -> Rejection | None:
        """Feed the filters unless the sample is unusable; return why a pair must not be formed."""
        if not (math.isfinite(speed) and math.isfinite(wheel_rate) and math.isfinite(brake_torque)):
            return Rejection.NONFINITE
        if not math.isfinite(time):
            return Rejection.NONFINITE
        if time <= self._last_time:
            return Rejection.NON_INCREASING_TIME
        if speed < 0.0:
            return Rejection.NEGATIVE_SPEED
        if wheel_rate < 0.0:
            return Rejection.NEGATIVE_WHEEL_RATE
        dt = time - self._last_time
        if dt > self._config.max_gap:
            for signal, sample in ((self._speed, speed), (self._rate, wheel_rate), (self._torque, brake_torque)):
                signal.reset(sample)
            self._start_time = time
        else:
            self._speed.step(speed, dt)
            self._rate.step(wheel_rate, dt)
            self._torque.step(brake_torque, dt)
        self._last_time = time
        if self._radius * wheel_rate <= self._config.lock_speed:
            self._start_time = time
            return Rejection.LOCKED
        if time - self._start_time < self._config.warmup:
            return Rejection.WARMUP
        return None

    def _pair(self, measured_speed: float) -> tuple[float, float] | Rejection:
        config = self._config
        if config.filter_signals:
            v, w, torque = self._speed.value, self._rate.value, self._torque.value
        else:
            v, w, torque = measured_speed, self._rate.sample, self._torque.sample
        # The low-passed speed lags the measured one; both must clear the threshold (v divides the slip).
        if measured_speed < config.min_speed or v < config.min_speed:
            return Rejection.LOW_SPEED
        load = self._load(v)
        if not load >= config.min_normal_load:
            return Rejection.UNLOADED
        slip = (v - self._radius * w) / v
        mu = (self._inertia * self._rate.derivative + torque) / (self._radius * load)
        return slip, mu


@dataclass(frozen=True)
class ReconstructionBatch:
    """Pairs reconstructed from a whole recording.

    Attributes
    ----------
    slip, mu : np.ndarray
        Slip and friction, dimensionless, NaN where rejected; shape of the
        wheel-rate input, (N,) or (N, wheels).
    reason : np.ndarray
        0 where a pair was formed, else the :class:`Rejection` value (int8).
    """

    slip: np.ndarray
    mu: np.ndarray
    reason: np.ndarray

    @property
    def valid(self) -> np.ndarray:
        """Boolean mask of the samples that gave a pair."""
        return self.reason == 0


def reconstruct_batch(
    t: ArrayLike,
    v: ArrayLike,
    w: ArrayLike,
    torque: ArrayLike,
    params: WheelDynamics,
    config: ReconstructionConfig = ReconstructionConfig(),
) -> ReconstructionBatch:
    """(slip, friction) of every sample of a recording; same rules and numbers as :class:`WheelReconstructor`.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times, s, finite and strictly increasing.
    v : array_like, shape (N,)
        Measured ground speed, m/s.
    w : array_like, shape (N,) or (N, wheels)
        Measured wheel angular rates, rad/s.
    torque : array_like, same shape as ``w``
        Applied brake torques, N m.
    params : WheelDynamics
        Wheel radius, inertia and vertical-load model (an ``AircraftParams``
        or a :class:`WheelModel`), shared by the wheels.
    config : ReconstructionConfig
        Filter and validity rules.

    Returns
    -------
    ReconstructionBatch
        Slip, friction and rejection reason per sample and wheel.
    """
    t_arr = np.asarray(t, dtype=float)
    v_arr = np.asarray(v, dtype=float)
    w_arr = np.asarray(w, dtype=float)
    torque_arr = np.asarray(torque, dtype=float)
    if t_arr.ndim != 1 or v_arr.shape != t_arr.shape:
        raise ValueError(f"t and v must be 1-D of the same length, got shapes {t_arr.shape} and {v_arr.shape}")
    if w_arr.shape[:1] != t_arr.shape or w_arr.ndim > 2 or torque_arr.shape != w_arr.shape:
        raise ValueError(
            f"w and torque must have shape (N,) or (N, wheels) with N = {t_arr.size}, got "
            f"{w_arr.shape} and {torque_arr.shape}"
        )
    if not np.all(np.isfinite(t_arr)) or np.any(np.diff(t_arr) <= 0.0):
        raise ValueError("t must be finite and strictly increasing")
    columns = [
        _reconstruct_wheel(t_arr, v_arr, w_col, tq_col, params, config)
        for w_col, tq_col in zip(np.atleast_2d(w_arr.T), np.atleast_2d(torque_arr.T), strict=True)
    ]
    slip, mu, reason = (np.stack(parts, axis=-1).reshape(w_arr.shape) for parts in zip(*columns, strict=True))
    return ReconstructionBatch(slip=slip, mu=mu, reason=reason)


def _reconstruct_wheel(
    t: np.ndarray,
    v: np.ndarray,
    w: np.ndarray,
    torque: np.ndarray,
    params: WheelDynamics,
    config: ReconstructionConfig,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    reason = np.zeros(t.size, dtype=np.int8)
    finite = np.isfinite(v) & np.isfinite(w) & np.isfinite(torque)
    reason[~finite] = Rejection.NONFINITE
    with np.errstate(invalid="ignore"):
        reason[finite & (v < 0.0)] = Rejection.NEGATIVE_SPEED
        reason[finite & (v >= 0.0) & (w < 0.0)] = Rejection.NEGATIVE_WHEEL_RATE
    fed = np.flatnonzero(reason == 0)
    slip = np.full(t.size, np.nan)
    mu = np.full(t.size, np.nan)
    if fed.size == 0:
        return slip, mu, reason

    t_fed = t[fed]
    starts = np.concatenate(([0], np.flatnonzero(np.diff(t_fed) > config.max_gap) + 1, [fed.size]))
    filtered = np.empty((3, fed.size))
    rate_derivative = np.empty(fed.size)
    for lo, hi in zip(starts[:-1], starts[1:], strict=True):
        seg = slice(lo, hi)
        for row, signal in enumerate((v[fed], w[fed], torque[fed])):
            value, derivative = filter_batch(t_fed[seg], signal[seg], config.time_constant)
            filtered[row, seg] = value
            if row == 1:
                rate_derivative[seg] = derivative

    measured_speed = v[fed]
    locked = float(params.wheel_radius) * w[fed] <= config.lock_speed
    # The warm-up runs from the latest filter start or locked sample.
    restart = locked.copy()
    restart[starts[:-1]] = True
    last_restart = np.maximum.accumulate(np.where(restart, t_fed, -np.inf))
    fed_reason = np.zeros(fed.size, dtype=np.int8)
    fed_reason[t_fed - last_restart < config.warmup] = Rejection.WARMUP
    fed_reason[locked] = Rejection.LOCKED
    if config.filter_signals:
        v_used, w_used, torque_used = filtered
    else:
        v_used, w_used, torque_used = measured_speed, w[fed], torque[fed]
    slow = (measured_speed < config.min_speed) | (v_used < config.min_speed)
    fed_reason[(fed_reason == 0) & slow] = Rejection.LOW_SPEED
    candidates = np.flatnonzero(fed_reason == 0)
    # The load model takes one speed at a time (AircraftParams.normal_load returns a float).
    load = np.array([params.normal_load(speed) for speed in v_used[candidates].tolist()], dtype=float)
    unloaded = ~(load >= config.min_normal_load)
    fed_reason[candidates[unloaded]] = Rejection.UNLOADED
    good = candidates[~unloaded]
    radius, inertia = float(params.wheel_radius), float(params.wheel_inertia)
    slip[fed[good]] = (v_used[good] - radius * w_used[good]) / v_used[good]
    mu[fed[good]] = (inertia * rate_derivative[good] + torque_used[good]) / (radius * load[~unloaded])
    reason[fed] = fed_reason
    return slip, mu, reason
