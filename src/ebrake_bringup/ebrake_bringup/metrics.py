"""Figures of merit of one closed-loop landing, computed from its recorded histories (pure numpy).

Definitions (per run; wheels pooled unless said otherwise). Every lock figure is per wheel:
times are wheel-seconds summed over the two wheels (both wheels locked for 0.1 s count
0.2 s), counts are summed over the wheels.

stopping distance, stopping time
    Distance and time from touchdown to the stop speed (``stop_speed``, the plant's
    interpolated crossing; 5 m/s by default): not a standstill, the roll is not simulated below it.
braking efficiency
    sum(mu) / sum(mu*) over every step and both wheels from the first step with a pilot
    demand: the mean friction used over the peak friction available. 1 is perfect.
set-point RMSE
    RMSE of the set point in use against the true lambda* under the wheel, over the steps
    where a set point is in use (REGULATING or FALLBACK).
estimate RMSE
    RMSE of the MC-dropout mean against the true lambda* at the estimator ticks whose
    status is OK or DEGRADED (NaN without estimates).
detection time (per surface change under a wheel)
    Time from the step a wheel enters a new surface until the set point in use is closer to
    the new lambda* than to the old one and stays so for ``detect_hold`` s. The worst
    (largest) over the changes is reported; inf if some change is never detected before
    the roll ends; NaN without changes, or for a constant set point (no detection at all).
peak slip, locked time, lock count
    Largest true slip of either wheel; time with true slip > ``lock_slip`` (0.9: the wheel
    turns at under a tenth of the ground speed), summed over wheels; number of lock entries
    (rising edges), summed over wheels.
tire safety
    Longest single lock of any wheel counted while the ground speed is above ``tire_speed``
    (10 m/s), s; the run is tire-safe if it is below ``tire_lock_limit`` (0.3 s: a wheel
    locked that long at speed can burst its tire, Crane Hydro-Aire).
peak overshoot after high-to-low transitions
    For each change to a surface of lower peak friction, the largest lambda - lambda*_new of
    that wheel within ``overshoot_window`` s (the worst is reported), the slip excess area,
    the integral of max(0, lambda - lambda*_new) over the same window, s, and the time with
    slip > ``lock_slip`` within it (area and time summed over wheels and transitions).
per transition (``transition_metrics``: each surface change under each wheel)
    The transition lasts from the change to the wheel's next change or the end of the roll.
    Re-acquisition time: from the change until the slip enters the band lambda*_new +-
    ``reacquire_band`` (0.02) and stays in it for ``reacquire_hold`` (100 ms); inf if it
    never does within the transition. Locked time, lock count, longest lock: within the
    transition. First peak: largest slip within ``overshoot_window``; second peak: largest
    slip after the slip first comes back to lambda*_new + ``reacquire_band`` or below
    (within the same window; NaN if it does not come back), the re-application overshoot.
    Friction ratio: sum(mu) / sum(mu*_new) over the window, the friction used over the
    friction available. The run figures ``*_high_to_low`` take the worst over the high-to-low
    transitions (largest time and peak, smallest ratio; NaN without one).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ebrake_bringup.closed_loop import ClosedLoopResult
from ebrake_controller.interfaces import MODE_FALLBACK, MODE_REGULATING, STATUS_DEGRADED, STATUS_OK


@dataclass(frozen=True)
class MetricSettings:
    """Thresholds of the metric definitions.

    Parameters
    ----------
    lock_slip : float
        True slip above which a wheel counts as locked, 1, in (0, 1).
    detect_hold : float
        Time the set point must stay closer to the new lambda* to count as detected, s, >= 0.
    overshoot_window : float
        Window after a high-to-low transition for the overshoot figures, s, > 0.
    reacquire_band : float
        Half-width of the slip band around the new lambda* that counts as re-acquired, 1, in (0, 0.5].
    reacquire_hold : float
        Time the slip must stay in that band, s, in (0, 10].
    tire_speed : float
        Ground speed above which a lock counts for tire safety, m/s, in (0, 200].
    tire_lock_limit : float
        Longest lock above ``tire_speed`` that is tire-safe, s, in (0, 10].
    """

    lock_slip: float = 0.9
    detect_hold: float = 0.05
    overshoot_window: float = 1.0
    reacquire_band: float = 0.02
    reacquire_hold: float = 0.1
    tire_speed: float = 10.0
    tire_lock_limit: float = 0.3

    def __post_init__(self) -> None:
        for name, high in (("reacquire_band", 0.5), ("reacquire_hold", 10.0), ("tire_speed", 200.0),
                           ("tire_lock_limit", 10.0)):  # fmt: skip
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and 0.0 < value <= high):
                raise ValueError(f"MetricSettings.{name} must be a finite number in (0, {high:g}], got {value!r}")
        if not (math.isfinite(self.lock_slip) and 0.0 < self.lock_slip < 1.0):
            raise ValueError(f"MetricSettings.lock_slip must be a finite number in (0, 1), got {self.lock_slip!r}")
        if not (math.isfinite(self.detect_hold) and self.detect_hold >= 0.0):
            raise ValueError(f"MetricSettings.detect_hold must be a finite number >= 0 s, got {self.detect_hold!r}")
        if not (math.isfinite(self.overshoot_window) and self.overshoot_window > 0.0):
            raise ValueError(
                f"MetricSettings.overshoot_window must be a finite number > 0 s, got {self.overshoot_window!r}"
            )


@dataclass(frozen=True)
class Transition:
    """A change of surface under one wheel.

    Attributes
    ----------
    wheel : int
        0 left, 1 right.
    row : int
        First row (step) on the new surface.
    old_optimal_slip, new_optimal_slip : float
        lambda* before and after, 1.
    old_peak_friction, new_peak_friction : float
        mu* before and after, 1.
    """

    wheel: int
    row: int
    old_optimal_slip: float
    new_optimal_slip: float
    old_peak_friction: float
    new_peak_friction: float

    @property
    def high_to_low(self) -> bool:
        """Whether the new surface has the lower peak friction."""
        return self.new_peak_friction < self.old_peak_friction


@dataclass(frozen=True)
class TransitionMetrics:
    """The figures of one surface change under one wheel (see the module docstring).

    Attributes
    ----------
    wheel : int
        0 left, 1 right.
    time, speed : float
        Time of the change (s) and ground speed there (m/s).
    old_surface, new_surface : str
        Surface names.
    high_to_low : bool
        Whether the new surface has the lower peak friction.
    reacquire_time : float
        s (inf: not re-acquired before the next change or the end).
    locked_time, longest_lock : float
        s, within the transition.
    lock_count : int
        Lock entries within the transition.
    first_peak, second_peak : float
        Slip, 1 (second: NaN if the slip never comes back into the band).
    friction_ratio : float
        Friction used over available, 1.
    """

    wheel: int
    time: float
    speed: float
    old_surface: str
    new_surface: str
    high_to_low: bool
    reacquire_time: float
    locked_time: float
    longest_lock: float
    lock_count: int
    first_peak: float
    second_peak: float
    friction_ratio: float


@dataclass(frozen=True)
class RunMetrics:
    """The figures of one run (see the module docstring); NaN where undefined."""

    stopping_distance: float
    stopping_time: float
    stop_speed: float
    braking_efficiency: float
    setpoint_rmse: float
    estimate_rmse: float
    detection_time: float
    peak_slip: float
    locked_time: float
    peak_overshoot_high_to_low: float
    overshoot_area_high_to_low: float
    locked_time_high_to_low: float
    fallback_fraction: float
    lock_count: int
    longest_lock_at_speed: float
    tire_safe: bool
    reacquire_time_high_to_low: float
    second_peak_high_to_low: float
    friction_ratio_high_to_low: float
    lock_count_high_to_low: int

    def as_dict(self) -> dict[str, float]:
        """Plain dict (JSON-ready)."""
        return asdict(self)


def transitions(result: ClosedLoopResult) -> list[Transition]:
    """Every change of surface under each wheel, in row order."""
    land = result.landing
    found = []
    for wheel in range(land.surface.shape[1]):
        names = land.surface[:, wheel]
        for row in np.flatnonzero(names[1:] != names[:-1]) + 1:
            found.append(
                Transition(
                    wheel=wheel,
                    row=int(row),
                    old_optimal_slip=float(land.optimal_slip[row - 1, wheel]),
                    new_optimal_slip=float(land.optimal_slip[row, wheel]),
                    old_peak_friction=float(land.peak_friction[row - 1, wheel]),
                    new_peak_friction=float(land.peak_friction[row, wheel]),
                )
            )
    return sorted(found, key=lambda t: (t.row, t.wheel))


def _rmse(error: np.ndarray) -> float:
    error = error[np.isfinite(error)]
    return float(np.sqrt(np.mean(error * error))) if error.size else math.nan


def detection_time(result: ClosedLoopResult, change: Transition, hold: float) -> float:
    """Detection time of one surface change, s (NaN if not detected; see the module docstring)."""
    land = result.landing
    sp = result.setpoint[change.row :, change.wheel]
    closer = np.abs(sp - change.new_optimal_slip) < np.abs(sp - change.old_optimal_slip)
    hold_rows = int(round(hold / land.dt))
    # A run of >= hold_rows + 1 consecutive closer rows starting at i detects at i.
    run = 0
    for i in range(closer.size - 1, -1, -1):
        run = run + 1 if closer[i] else 0
        closer[i] = run > hold_rows
    hits = np.flatnonzero(closer)
    return float(hits[0] * land.dt) if hits.size else math.nan


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start index and length of every run of True in the 1-D ``mask``."""
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    starts = np.flatnonzero(edges == 1)
    return starts, np.flatnonzero(edges == -1) - starts


def _first_held(mask: np.ndarray, rows: int) -> int | None:
    """First index from which ``mask`` stays True for ``rows`` rows, or None."""
    starts, lengths = _runs(mask)
    held = np.flatnonzero(lengths >= rows)
    return int(starts[held[0]]) if held.size else None


def transition_metrics(
    result: ClosedLoopResult, settings: MetricSettings = MetricSettings()
) -> list[TransitionMetrics]:
    """The figures of every surface change under each wheel, in row order (module docstring)."""
    land = result.landing
    dt = land.dt
    changes = transitions(result)
    window = max(int(round(settings.overshoot_window / dt)), 1)
    hold = max(int(round(settings.reacquire_hold / dt)), 1)
    found = []
    for c in changes:
        later = [d.row for d in changes if d.wheel == c.wheel and d.row > c.row]
        end = later[0] if later else len(land)
        slip = land.slip[c.row : end, c.wheel]
        band = np.abs(slip - c.new_optimal_slip) <= settings.reacquire_band
        start = _first_held(band, hold)
        _, lock_lengths = _runs(slip > settings.lock_slip)
        early = slip[:window]
        peak_at = int(np.argmax(early))
        back = np.flatnonzero(early[peak_at:] <= c.new_optimal_slip + settings.reacquire_band)
        second = float(np.max(early[peak_at + back[0] :])) if back.size else math.nan
        used = np.sum(land.friction[c.row : c.row + min(window, slip.size), c.wheel])
        available = np.sum(land.peak_friction[c.row : c.row + min(window, slip.size), c.wheel])
        found.append(
            TransitionMetrics(
                wheel=c.wheel,
                time=float(land.time[c.row]),
                speed=float(land.speed[c.row]),
                old_surface=str(land.surface[c.row - 1, c.wheel]),
                new_surface=str(land.surface[c.row, c.wheel]),
                high_to_low=c.high_to_low,
                reacquire_time=math.inf if start is None else start * dt,
                locked_time=float(np.sum(lock_lengths) * dt),
                longest_lock=float(np.max(lock_lengths) * dt) if lock_lengths.size else 0.0,
                lock_count=int(lock_lengths.size),
                first_peak=float(early[peak_at]),
                second_peak=second,
                friction_ratio=float(used / available) if available > 0.0 else math.nan,
            )
        )
    return found


def longest_lock_at_speed(result: ClosedLoopResult, settings: MetricSettings = MetricSettings()) -> float:
    """Longest single lock of any wheel while the ground speed is above ``settings.tire_speed``, s."""
    land = result.landing
    fast = land.speed > settings.tire_speed
    longest = 0
    for wheel in range(land.slip.shape[1]):
        _, lengths = _runs((land.slip[:, wheel] > settings.lock_slip) & fast)
        longest = max(longest, int(lengths.max()) if lengths.size else 0)
    return longest * land.dt


def compute_metrics(result: ClosedLoopResult, settings: MetricSettings = MetricSettings()) -> RunMetrics:
    """All figures of one run.

    Parameters
    ----------
    result : ClosedLoopResult
        The run.
    settings : MetricSettings
        Lock threshold, detection hold, overshoot window.
    """
    land = result.landing
    dt = land.dt
    braking = np.flatnonzero(result.pilot_demand > 0.0)
    start = int(braking[0]) if braking.size else len(land)
    used = np.nansum(land.friction[start:])
    available = np.nansum(land.peak_friction[start:])
    efficiency = float(used / available) if available > 0.0 else math.nan

    active = (result.mode == MODE_REGULATING) | (result.mode == MODE_FALLBACK)
    sp_rmse = _rmse(np.where(active, result.setpoint - land.optimal_slip, np.nan))

    est_rmse = math.nan
    history = result.estimates
    if history is not None and len(history):
        usable = (history.status == STATUS_OK) | (history.status == STATUS_DEGRADED)
        # Rows by step, not step as row: a recording can lack the first steps (a reader that matched late).
        truth = land.optimal_slip[np.searchsorted(land.step, history.step)]
        est_rmse = _rmse(np.where(usable, history.optimal_slip - truth, np.nan))

    changes = transitions(result)
    constant = np.nanmax(result.setpoint) == np.nanmin(result.setpoint) if np.isfinite(result.setpoint).any() else True
    detections = [math.nan if constant else detection_time(result, c, settings.detect_hold) for c in changes]
    if not detections:
        detect = math.nan
    elif any(math.isnan(d) for d in detections):
        detect = math.inf if not constant else math.nan
    else:
        detect = max(detections)

    slip = land.slip
    locked = slip > settings.lock_slip
    lock_count = int(sum(_runs(locked[:, w])[0].size for w in range(locked.shape[1])))
    window = int(round(settings.overshoot_window / dt))
    overshoot, area, locked_after = [], [], []
    for c in changes:
        if c.high_to_low:
            seg = slip[c.row : c.row + window, c.wheel]
            excess = seg - c.new_optimal_slip
            overshoot.append(float(np.max(excess)))
            area.append(float(np.sum(np.maximum(excess, 0.0)) * dt))
            locked_after.append(float(np.sum(seg > settings.lock_slip) * dt))
    fallback = np.mean(result.mode[:-1] == MODE_FALLBACK) if len(result.mode) > 1 else math.nan
    down = [t for t in transition_metrics(result, settings) if t.high_to_low]
    longest = longest_lock_at_speed(result, settings)
    seconds = [t.second_peak for t in down if not math.isnan(t.second_peak)]
    return RunMetrics(
        stopping_distance=float(land.stopping_distance),
        stopping_time=float(land.stopping_time),
        stop_speed=float(result.stop_speed),
        braking_efficiency=efficiency,
        setpoint_rmse=sp_rmse,
        estimate_rmse=est_rmse,
        detection_time=detect,
        peak_slip=float(np.max(slip)),
        locked_time=float(np.sum(locked) * dt),
        peak_overshoot_high_to_low=max(overshoot) if overshoot else math.nan,
        overshoot_area_high_to_low=sum(area) if area else math.nan,
        locked_time_high_to_low=sum(locked_after) if locked_after else math.nan,
        fallback_fraction=float(fallback),
        lock_count=lock_count,
        longest_lock_at_speed=longest,
        tire_safe=bool(longest < settings.tire_lock_limit),
        reacquire_time_high_to_low=max(t.reacquire_time for t in down) if down else math.nan,
        second_peak_high_to_low=max(seconds) if seconds else math.nan,
        friction_ratio_high_to_low=min(t.friction_ratio for t in down) if down else math.nan,
        lock_count_high_to_low=sum(t.lock_count for t in down),
    )
