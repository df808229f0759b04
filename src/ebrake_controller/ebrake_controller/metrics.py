"""Figures of merit of one closed-loop landing, computed from its recorded histories (pure numpy).

Definitions (per run; wheels pooled unless said otherwise):

stopping distance, stopping time
    Distance and time from touchdown to the stop speed (the plant's interpolated crossing).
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
peak slip, locked time
    Largest true slip of either wheel; total time during which at least one wheel's true
    slip exceeds ``lock_slip`` (0.9: the wheel turns at under a tenth of the ground speed).
peak overshoot after high-to-low transitions
    For each change to a surface of lower peak friction, the largest lambda - lambda*_new of
    that wheel within ``overshoot_window`` s (the worst is reported), the slip excess area,
    the integral of max(0, lambda - lambda*_new) over the same window, s, and the time with
    slip > ``lock_slip`` within it (area and time summed over wheels and transitions).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ebrake_controller.closed_loop import ClosedLoopResult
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
    """

    lock_slip: float = 0.9
    detect_hold: float = 0.05
    overshoot_window: float = 1.0

    def __post_init__(self) -> None:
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
class RunMetrics:
    """The figures of one run (see the module docstring); NaN where undefined."""

    stopping_distance: float
    stopping_time: float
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
        truth = land.optimal_slip[history.step]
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
    locked = (slip > settings.lock_slip).any(axis=1)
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
    return RunMetrics(
        stopping_distance=float(land.stopping_distance),
        stopping_time=float(land.stopping_time),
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
    )
