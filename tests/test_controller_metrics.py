"""Run metrics on hand-built histories whose answers are known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ebrake_bringup.closed_loop import ClosedLoopResult, EstimateHistory
from ebrake_bringup.metrics import MetricSettings, compute_metrics, transition_metrics, transitions
from ebrake_common.friction import road
from ebrake_controller.interfaces import MODE_FALLBACK, MODE_REGULATING, STATUS_OK, STATUS_WARMING_UP
from ebrake_sim.landing import LandingResult

DT = 1e-3
DRY, SNOW = road("dry"), road("snow")


def history(surfaces: list[str], slip: np.ndarray, setpoint: np.ndarray, friction: np.ndarray | None = None,
            estimates: EstimateHistory | None = None, mode: int = MODE_REGULATING,
            speed: np.ndarray | None = None) -> ClosedLoopResult:  # fmt: skip
    n = len(surfaces)
    names = np.array([[s, s] for s in surfaces])
    curves = {"dry": DRY, "snow": SNOW}
    lam = np.array([[curves[s].optimal_slip] * 2 for s in surfaces])
    mu_star = np.array([[curves[s].peak_friction] * 2 for s in surfaces])
    slip2 = np.repeat(slip[:, None], 2, axis=1)
    mu = mu_star if friction is None else np.repeat(friction[:, None], 2, axis=1)
    zeros = np.zeros(n)
    land = LandingResult(
        scenario="synthetic", seed=0, dt=DT, reason="stopped", stopping_distance=100.0, stopping_time=n * DT,
        step=np.arange(n), time=np.arange(n) * DT, position=zeros, speed=zeros + 30.0 if speed is None else speed,
        wheel_rate=slip2,
        surface=names, optimal_slip=lam, peak_friction=mu_star, slip=slip2, friction=mu, normal_load=slip2,
        torque=slip2, measured_speed=zeros, measured_wheel_rate=slip2, measured_torque=slip2, command=slip2,
    )  # fmt: skip
    return ClosedLoopResult(
        landing=land,
        policy="test",
        estimates=estimates,
        setpoint=np.repeat(setpoint[:, None], 2, axis=1),
        mode=np.full((n, 2), mode),
        limiting=np.ones((n, 2), bool),
        pilot_demand=np.full(n, 1000.0),
        measured_slip=slip2,
    )


def test_perfect_tracking_on_one_surface():
    n = 500
    lam = DRY.optimal_slip
    m = compute_metrics(history(["dry"] * n, np.full(n, lam), np.full(n, lam)))
    assert m.braking_efficiency == pytest.approx(1.0)
    assert m.setpoint_rmse == 0.0
    assert math.isnan(m.detection_time) and math.isnan(m.peak_overshoot_high_to_low)
    assert m.locked_time == 0.0 and m.peak_slip == pytest.approx(lam)
    assert m.stopping_distance == 100.0


def test_efficiency_is_mean_friction_over_peak():
    n = 100
    friction = np.where(np.arange(n) < 50, DRY.peak_friction, 0.5 * DRY.peak_friction)
    m = compute_metrics(history(["dry"] * n, np.full(n, 0.1), np.full(n, 0.1), friction=friction))
    assert m.braking_efficiency == pytest.approx(0.75)


def test_detection_waits_until_the_setpoint_is_closer_to_the_new_optimum_for_the_hold_time():
    n = 1000
    surfaces = ["dry"] * 300 + ["snow"] * 700
    setpoint = np.full(n, DRY.optimal_slip)
    setpoint[400:405] = SNOW.optimal_slip  # a blip shorter than the hold does not count
    setpoint[450:] = SNOW.optimal_slip + 0.01
    result = history(surfaces, np.full(n, 0.1), setpoint)
    (change_left, change_right) = transitions(result)
    assert change_left.row == 300 and change_left.high_to_low
    m = compute_metrics(result, MetricSettings(detect_hold=0.05))
    assert m.detection_time == pytest.approx(0.150)
    never = history(surfaces, np.full(n, 0.1), np.where(np.arange(n) < 10, 0.1, DRY.optimal_slip))
    assert compute_metrics(never).detection_time == math.inf
    constant = history(surfaces, np.full(n, 0.1), np.full(n, 0.1))
    assert math.isnan(compute_metrics(constant).detection_time)


def test_overshoot_and_lock_after_a_high_to_low_transition():
    n = 3000
    surfaces = ["dry"] * 1000 + ["snow"] * 2000
    slip = np.full(n, 0.06)
    slip[1000:1100] = 1.0  # 100 ms locked right after the change
    slip[1100:1200] = 0.5
    m = compute_metrics(history(surfaces, slip, np.full(n, 0.1)), MetricSettings(lock_slip=0.9, overshoot_window=1.0))
    lam_new = SNOW.optimal_slip
    assert m.peak_overshoot_high_to_low == pytest.approx(1.0 - lam_new)
    # Lock accounting is per wheel everywhere: both wheels locked for 0.1 s count 0.2 s in each figure.
    assert m.locked_time == pytest.approx(2 * 0.1)
    assert m.locked_time_high_to_low == pytest.approx(2 * 0.1)
    assert m.lock_count == m.lock_count_high_to_low == 2
    excess = 0.1 * (1.0 - lam_new) + 0.1 * (0.5 - lam_new) + 0.8 * max(0.06 - lam_new, 0.0)
    assert m.overshoot_area_high_to_low == pytest.approx(2 * excess, rel=1e-6)
    low_to_high = history(surfaces[::-1], slip[::-1], np.full(n, 0.1))
    assert math.isnan(compute_metrics(low_to_high).peak_overshoot_high_to_low)


def test_estimate_rmse_counts_usable_ticks_only_and_fallback_fraction():
    n = 100
    steps = np.array([0, 10, 20])
    est = EstimateHistory(
        step=steps, time=steps * DT, stamp=np.zeros((3, 2)),
        optimal_slip=np.array([[0.5, 0.5], [DRY.optimal_slip + 0.01] * 2, [DRY.optimal_slip - 0.01] * 2]),
        sigma=np.zeros((3, 2)), normalized_sigma=np.zeros((3, 2)),
        status=np.array([[STATUS_WARMING_UP] * 2, [STATUS_OK] * 2, [STATUS_OK] * 2]),
        ood_score=np.zeros((3, 2)), out_of_distribution=np.zeros((3, 2), dtype=bool),
        peak_low=np.zeros((3, 2)), peak_high=np.ones((3, 2)), contradicted=np.zeros((3, 2), dtype=bool),
    )  # fmt: skip
    m = compute_metrics(history(["dry"] * n, np.full(n, 0.1), np.full(n, 0.06), estimates=est, mode=MODE_FALLBACK))
    assert m.estimate_rmse == pytest.approx(0.01)
    assert m.fallback_fraction == 1.0


def test_transition_figures_on_a_lock_a_second_peak_and_a_late_reacquisition():
    n = 3000
    lam = SNOW.optimal_slip
    surfaces = ["dry"] * 1000 + ["snow"] * 2000
    slip = np.full(n, DRY.optimal_slip)
    slip[1000:1100] = 1.0  # locked 100 ms
    slip[1100:1150] = 0.5
    slip[1150:1200] = lam  # in the band, but only 50 ms: not yet re-acquired
    slip[1200:1230] = 0.2  # the re-application overshoot: the second peak
    slip[1230:] = lam + 0.01  # in the band for good from 230 ms after the change
    friction = np.where(np.arange(n) < 1000, DRY.peak_friction, SNOW.peak_friction)
    friction[1000:1100] = SNOW.mu(1.0)
    result = history(surfaces, slip, np.full(n, 0.1), friction=friction)
    left, right = transition_metrics(result, MetricSettings())
    assert (left.wheel, right.wheel, left.old_surface, left.new_surface, left.high_to_low) == (
        0,
        1,
        "dry",
        "snow",
        True,
    )
    assert left.time == pytest.approx(1.0) and left.speed == 30.0
    assert left.reacquire_time == pytest.approx(0.230)
    assert (left.locked_time, left.longest_lock, left.lock_count) == (pytest.approx(0.1), pytest.approx(0.1), 1)
    assert left.first_peak == 1.0 and left.second_peak == pytest.approx(0.2)
    expected = (100 * SNOW.mu(1.0) + 900 * SNOW.peak_friction) / (1000 * SNOW.peak_friction)
    assert left.friction_ratio == pytest.approx(expected)
    m = compute_metrics(result)
    assert m.reacquire_time_high_to_low == pytest.approx(0.230)
    assert m.second_peak_high_to_low == pytest.approx(0.2)
    assert m.friction_ratio_high_to_low == pytest.approx(expected)
    never = slip.copy()
    never[1230:] = lam + 0.05  # regulated, but outside the +-0.02 band
    assert transition_metrics(history(surfaces, never, np.full(n, 0.1)))[0].reacquire_time == math.inf


def test_tire_safety_counts_only_the_lock_above_the_speed_limit():
    n = 1000
    slip = np.full(n, 0.1)
    slip[100:500] = 1.0  # one 400 ms lock
    slip[600:620] = 1.0  # and a short second one
    fast = history(["dry"] * n, slip, np.full(n, 0.1), speed=np.full(n, 30.0))
    m = compute_metrics(fast)
    assert m.longest_lock_at_speed == pytest.approx(0.4) and not m.tire_safe
    assert m.lock_count == 2 * 2 and m.locked_time == pytest.approx(2 * 0.42)
    late = np.full(n, 0.1)
    late[500:900] = 1.0  # 400 ms locked, but the speed falls below 10 m/s at row 667
    speed = np.linspace(30.0, 0.0, n, endpoint=False)
    below = int(np.flatnonzero(speed <= 10.0)[0])
    m = compute_metrics(history(["dry"] * n, late, np.full(n, 0.1), speed=speed))
    assert m.longest_lock_at_speed == pytest.approx((below - 500) * DT) and m.tire_safe


def test_estimate_rmse_of_a_recording_that_lacks_its_first_steps_takes_each_tick_against_its_own_step():
    """A bag whose ground-truth reader matched late starts at step 14: the ticks are steps, not rows (CI, 22 Dec:
    the report of a killed run died on an index past the end)."""
    from dataclasses import replace

    n, first = 100, 14
    surfaces = ["dry"] * 50 + ["snow"] * 50
    result = history(surfaces, np.full(n, 0.1), np.full(n, 0.06))
    result = replace(result, landing=replace(result.landing, step=np.arange(first, first + n)))
    steps = np.array([first + 40, first + 90])  # rows 40 (dry) and 90 (snow)
    est = EstimateHistory(
        step=steps, time=steps * DT, stamp=np.zeros((2, 2)),
        optimal_slip=np.array([[DRY.optimal_slip] * 2, [SNOW.optimal_slip + 0.01] * 2]),
        sigma=np.zeros((2, 2)), normalized_sigma=np.zeros((2, 2)), status=np.full((2, 2), STATUS_OK),
        ood_score=np.zeros((2, 2)), out_of_distribution=np.zeros((2, 2), dtype=bool),
        peak_low=np.zeros((2, 2)), peak_high=np.ones((2, 2)), contradicted=np.zeros((2, 2), dtype=bool),
    )  # fmt: skip
    m = compute_metrics(replace(result, estimates=est))
    assert m.estimate_rmse == pytest.approx(math.sqrt(0.01**2 / 2))
