"""The probe finds the peak of a known curve from either side, ignores noise and drift, and stays bounded."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from ebrake_bringup.closed_loop import run_closed_loop
from ebrake_common.aircraft import load_aircraft
from ebrake_common.friction import TABLE_ROADS
from ebrake_controller.parameters import load_controller_config
from ebrake_controller.slope_probe import ProbeParams, SlopeProbe
from ebrake_estimator.pipeline import EstimatorPipeline, load_predictor

DT = 1e-3
TORQUE_PER_MU = 0.4 * 60e3
"""r F_z of a main wheel, N m per unit friction (radius 0.4 m, load 60 kN): what the observer reports."""


def _roll(probe: SlopeProbe, base: float, mu, seconds: float, seed: int, drift: float = 0.0) -> tuple[float, int]:
    """A wheel whose slip follows the last set point (noise 0.001) on curve ``mu``.

    ``drift`` (N m/s) adds a torque ramp in time, as a load that changes while speed falls.
    Returns the final base + offset and how many times the offset moved.
    """
    rng = np.random.default_rng(seed)
    setpoint, moves = base, 0
    for k in range(int(seconds / DT)):
        slip = setpoint + rng.normal(0.0, 0.001)
        torque = TORQUE_PER_MU * mu(slip) + rng.normal(0.0, 30.0) + drift * k * DT
        before = probe.offset(0)
        setpoint = probe.setpoint(0, k * DT, base, slip, torque)
        moves += probe.offset(0) != before
    return base + probe.offset(0), moves


@pytest.mark.parametrize("road", ["asphalt_dry", "asphalt_wet", "cobblestone_wet", "snow"])
@pytest.mark.parametrize("start", [-0.35, 0.35])
def test_the_offset_brings_a_wrong_base_to_the_closed_form_peak(road, start):
    """From a base 35 % below or above lambda* = ln(b1 b2 / b3) / b2, the set point ends where the curve gives at
    least 99.8 % of mu* and at least three quarters of the friction the wrong base lost is regained."""
    curve = TABLE_ROADS[road]
    peak = math.log(curve.b1 * curve.b2 / curve.b3) / curve.b2
    base = peak * (1.0 + start)
    found, moves = _roll(SlopeProbe(ProbeParams()), base, curve.mu, seconds=10.0, seed=1)
    ratio, start_ratio = curve.mu(found) / curve.mu(peak), curve.mu(base) / curve.mu(peak)
    assert moves > 0 and ratio >= 0.998 and 1.0 - ratio <= 0.25 * (1.0 - start_ratio), (road, peak, base, found)


def test_a_flat_curve_leaves_the_offset_near_zero():
    """No slope, only noise: of 400 comparisons at z > 3 (0.27 % each if the noise were white) at most 4 move it."""
    probe = SlopeProbe(ProbeParams())
    _, moves = _roll(probe, 0.1, lambda slip: 0.8, seconds=20.0, seed=2)
    assert moves <= 4, moves


def test_a_linear_drift_of_the_torque_is_not_taken_for_a_slope():
    """A torque ramp of 2 kN m/s on a flat curve, 100 N m per half (12 standard errors of a half's mean): the fit's
    time term takes it up, where comparing two successive halves would move the offset at every comparison."""
    probe = SlopeProbe(ProbeParams())
    _, moves = _roll(probe, 0.1, lambda slip: 0.8, seconds=5.0, seed=3, drift=2000.0)
    assert moves <= 1, moves


def test_the_offset_is_bounded_and_cleared_by_a_jump_and_a_stop():
    params = ProbeParams(max_offset=0.02)
    probe = SlopeProbe(params)
    rising = 0.1  # a curve that rises everywhere: the probe keeps stepping up until the bound
    _roll(probe, rising, lambda slip: 5.0 * slip, seconds=5.0, seed=4)
    assert probe.offset(0) == pytest.approx(params.max_offset)
    assert probe.offset(1) == 0.0  # the other wheel's probe is its own
    probe.setpoint(0, 5.0, rising + 1.5 * params.jump, rising, 1000.0)  # a new surface: the estimate jumped
    assert probe.offset(0) == 0.0
    _roll(probe, rising, lambda slip: 5.0 * slip, seconds=1.0, seed=5)
    assert probe.offset(0) > 0.0
    probe.stop(0)
    assert probe.offset(0) == 0.0 and math.isnan(probe.last_z(0))


def test_the_dither_is_a_square_wave_of_the_amplitude_around_the_base():
    params = ProbeParams(amplitude=0.1, half_period=0.01)
    probe = SlopeProbe(params)
    base = 0.2
    points = [probe.setpoint(0, k * DT, base, math.nan, math.nan) for k in range(40)]
    assert set(np.round(points, 12)) == {0.22, 0.18}
    switches = [k for k in range(1, 40) if points[k] != points[k - 1]]
    assert switches == [10, 20, 30]


@pytest.mark.parametrize(
    ("field", "value", "allowed"),
    [
        ("amplitude", 0.0, "(0, 0.5]"),
        ("amplitude", 0.6, "(0, 0.5]"),
        ("half_period", math.nan, "(0, 1] s"),
        ("settle", -0.1, "[0, 0.9]"),
        ("settle", 0.95, "[0, 0.9]"),
        ("step", True, "(0, 0.5]"),
        ("max_offset", 0.31, "[0, 0.3]"),
        ("significance", 0.0, "(0, 20]"),
        ("jump", math.inf, "(0, 1]"),
    ],
)
def test_bad_settings_are_refused_naming_the_field_and_range(field, value, allowed):
    with pytest.raises(ValueError, match=rf"ProbeParams\.{field} must be a finite number in {re.escape(allowed)}"):
        ProbeParams(**{field: value})


@pytest.fixture(scope="module")
def pipeline() -> EstimatorPipeline:
    return EstimatorPipeline(load_predictor(), load_aircraft())


def test_off_the_family_the_probe_brakes_shorter_than_its_estimate(pipeline):
    """OffSplit (cobblestone wet and a magic-formula road, neither in the estimator's family), slow brake, seed 0:
    mlp stops 8.3 % behind oracle (docs/controller.md); the probe must recover at least half of that."""
    distances = {
        policy: run_closed_loop("OffSplit", load_controller_config(policy=policy), pipeline, seed=0).landing
        for policy in ("mlp", "probe")
    }
    oracle = run_closed_loop("OffSplit", load_controller_config(policy="oracle"), seed=0).landing
    gap = {p: d.stopping_distance / oracle.stopping_distance - 1.0 for p, d in distances.items()}
    assert gap["mlp"] > 0.05, gap
    assert gap["probe"] < 0.5 * gap["mlp"], gap


def test_the_command_status_names_the_probe_offset(pipeline):
    """A user echoing /brake_command sees what the probe changed: the offset is in each regulating wheel's status."""
    from ebrake_common.actuator import load_actuator
    from ebrake_controller.controller import Controller
    from ebrake_controller.interfaces import Measurement, SlipEstimate

    controller = Controller(load_controller_config(policy="probe"), load_aircraft(), load_actuator())
    estimates = [
        SlipEstimate(step=0, time=0.0, wheel=w, optimal_slip=0.12, sigma=0.002, normalized_sigma=0.02, status=1,
                     ood_score=0.0, out_of_distribution=False)
        for w in (0, 1)
    ]  # fmt: skip
    measurement = Measurement(step=0, time=0.0, speed=50.0, wheel_rates=(110.0, 110.0), torques=(3000.0, 3000.0))
    out = controller.command(measurement, estimates)
    assert out.status.count("probe offset +0.0000") == 2, out.status
