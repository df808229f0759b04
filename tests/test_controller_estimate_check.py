"""EstimateCheck: a FrictionEstimate no estimator can send is dropped or made INVALID, with the field and reason.

The rules are docs/faults.md's (rows 3 and 7, "Controller"): a wheel other than 0 or 1, a step ahead
of the measurements or out of sequence is dropped; a wrong status, a stamp in the future, stale or
jumping back, or a usable estimate with a value out of its range becomes an INVALID estimate of its
tick, so that wheel falls back from that step on.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from ebrake_common.plant_step import StepClock
from ebrake_controller.estimate_check import EstimateCheck
from ebrake_estimator.estimate import STATUS_DEGRADED, STATUS_INVALID, STATUS_OK, STATUS_WARMING_UP

RATE_HZ, DECIMATION, MAX_AGE = 1000.0, 10, 0.05
CLOCK = StepClock(RATE_HZ)


def _estimate(step: int = 100, wheel: int = 0, stamp_ms: float | None = None, **fields) -> SimpleNamespace:
    """A FrictionEstimate's fields: a valid OK estimate of tick ``step``, stamped at the tick unless told."""
    ns = round((step if stamp_ms is None else stamp_ms) * 1_000_000)
    sec, nanosec = divmod(ns, 1_000_000_000)
    values = {
        "step": step,
        "wheel": wheel,
        "status": STATUS_OK,
        "optimal_slip": 0.12,
        "sigma": 0.01,
        "normalized_sigma": 0.01 / 0.12,
        "ood_score": 0.3,
        "out_of_distribution": False,
        "peak_low": 0.05,
        "peak_high": 0.2,
        "contradicted": False,
        **fields,
    }
    return SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nanosec)), **values)


def _check(msg, check: EstimateCheck | None = None, newest_measured: int = 100):
    return (check or EstimateCheck(CLOCK, DECIMATION)).check(msg, newest_measured, MAX_AGE)


def test_a_valid_estimate_is_taken_as_sent_at_its_tick_time():
    check = EstimateCheck(CLOCK, DECIMATION)
    estimate, rejection = _check(_estimate(100, wheel=1, status=STATUS_DEGRADED, contradicted=True), check)
    assert rejection is None
    assert (estimate.step, estimate.wheel, estimate.status) == (100, 1, STATUS_DEGRADED)
    assert estimate.time == 100 * (1.0 / RATE_HZ)  # the plant's own k dt, not the stamp's seconds
    assert (estimate.optimal_slip, estimate.sigma, estimate.ood_score) == (0.12, 0.01, 0.3)
    assert (estimate.peak_low, estimate.peak_high, estimate.contradicted) == (0.05, 0.2, True)
    assert check.newest_tick == [-1, 100] and check.newest_stamp[1] == estimate.time


@pytest.mark.parametrize(
    ("msg", "field", "reason"),
    [
        (_estimate(wheel=2), "wheel", "not 0 (left) or 1 (right)"),
        (_estimate(step=111), "step", "ahead of the newest measurement (step 100)"),
    ],
)
def test_an_estimate_no_estimator_can_send_is_dropped(msg, field, reason):
    estimate, rejection = _check(msg)
    assert estimate is None
    assert rejection == (field, msg.wheel if field == "wheel" else msg.step, reason)


def test_a_tick_one_decimation_ahead_of_the_measurements_is_taken():
    # The estimator ticks on the measurement it has; the controller may not have taken that one yet.
    assert _check(_estimate(step=110), newest_measured=100)[1] is None


def test_a_duplicate_or_older_tick_of_a_wheel_is_dropped_while_the_other_wheel_is_not_affected():
    check = EstimateCheck(CLOCK, DECIMATION)
    _check(_estimate(100, wheel=0), check)
    assert _check(_estimate(100, wheel=0), check) == (None, ("step", 100, "wheel 0: duplicate of step 100"))
    older = ("step", 90, "wheel 0: out of order: step 100 already received")
    assert _check(_estimate(90, wheel=0), check) == (None, older)
    assert _check(_estimate(90, wheel=1), check)[1] is None


@pytest.mark.parametrize(
    ("fields", "field", "reason"),
    [
        ({"status": 5}, "status", "not a FrictionEstimate STATUS_* value"),
        ({"stamp_ms": 100.5}, "header.stamp", "in the future"),
        ({"stamp_ms": 100 - 1000 * MAX_AGE - 1}, "header.stamp", "stale"),
        ({"optimal_slip": math.nan}, "optimal_slip", "not a finite slip in (0, 1)"),
        ({"optimal_slip": 1.0}, "optimal_slip", "not a finite slip in (0, 1)"),
        ({"optimal_slip": 0.0}, "optimal_slip", "not a finite slip in (0, 1)"),
        ({"sigma": -0.01}, "sigma", "not a finite slip deviation in [0, 1]"),
        ({"sigma": math.inf}, "sigma", "not a finite slip deviation in [0, 1]"),
        ({"normalized_sigma": math.inf}, "normalized_sigma", "not a finite number >= 0"),
        ({"normalized_sigma": -1.0}, "normalized_sigma", "not a finite number >= 0"),
        ({"ood_score": math.nan}, "ood_score", "not a finite number >= 0"),
        ({"peak_low": 0.2, "peak_high": 0.2}, "peak_low", "0 <= peak_low < peak_high"),
        ({"peak_high": 1.5}, "peak_low", "0 <= peak_low < peak_high"),
        ({"peak_low": -0.1}, "peak_low", "0 <= peak_low < peak_high"),
    ],
)
def test_each_bad_field_makes_the_estimate_invalid_with_its_reason(fields, field, reason):
    check = EstimateCheck(CLOCK, DECIMATION)
    estimate, rejection = _check(_estimate(100, wheel=1, **fields), check)
    assert rejection is not None and rejection[0] == field
    assert rejection[2].startswith("wheel 1: ") and reason in rejection[2], rejection
    assert estimate.status == STATUS_INVALID and (estimate.step, estimate.wheel) == (100, 1)
    assert estimate.time == 100 / RATE_HZ and math.isnan(estimate.optimal_slip)
    assert check.newest_tick[1] == 100  # the tick came: a resend of it is a duplicate
    assert check.newest_stamp[1] == -math.inf  # an invalid stamp is not the wheel's newest


def test_a_stamp_jumping_back_behind_the_wheels_newest_is_invalid():
    check = EstimateCheck(CLOCK, DECIMATION)
    _check(_estimate(100, stamp_ms=99.0), check)
    estimate, rejection = _check(_estimate(110, stamp_ms=98.0), check, newest_measured=110)
    assert estimate.status == STATUS_INVALID
    assert rejection[0] == "header.stamp" and "jumps back from 0.099 s" in rejection[2]


def test_values_of_a_status_that_carries_no_estimate_are_not_checked():
    nan = math.nan
    msg = _estimate(100, status=STATUS_WARMING_UP, optimal_slip=nan, sigma=nan, normalized_sigma=nan, ood_score=nan,
                    stamp_ms=0.0)  # fmt: skip
    estimate, rejection = _check(msg)
    assert rejection is None and estimate.status == STATUS_WARMING_UP
