"""Tire evidence on lambda*: bounds from the sign of the friction slope, checked on curves of known shape."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ebrake_estimator.peak_evidence import PeakEvidence, PeakEvidenceParams

DT, HALF = 0.001, 0.08
LOW, HIGH = 0.08, 0.10
"""The dither: slip switches between LOW and HIGH every HALF seconds (the probe's +-6 % at about 0.09)."""


def _dither(curve, seconds: float, rng: np.random.Generator, start: float = 0.0, noise: float = 0.002):
    """(time, slip, friction) of a square slip dither over ``curve``, with friction noise."""
    for i in range(round(seconds / DT)):
        t = start + i * DT
        slip = LOW if int(t / HALF) % 2 == 0 else HIGH
        yield t, slip, curve(slip) + noise * rng.standard_normal()


def _feed(evidence: PeakEvidence, samples, estimate: float):
    """Push the samples, update every 10 ms with ``estimate``; the last bounds."""
    bounds = None
    for i, (t, slip, mu) in enumerate(samples):
        evidence.push(t, slip, mu)
        if i % 10 == 9:
            bounds = evidence.update(t, estimate)
    return bounds


def test_rising_friction_bounds_the_peak_from_below_by_the_lowest_slip_and_contradicts_an_estimate_under_it():
    evidence = PeakEvidence(PeakEvidenceParams())
    bounds = _feed(evidence, _dither(lambda s: 0.5 + 2.0 * s, 0.5, np.random.default_rng(0)), estimate=0.05)
    assert bounds.low == pytest.approx(LOW, abs=1e-12)  # every block holds one slip level
    assert bounds.high == 1.0
    assert bounds.z > 3.0
    assert bounds.contradicted


def test_falling_friction_bounds_the_peak_from_above_by_the_highest_slip():
    evidence = PeakEvidence(PeakEvidenceParams())
    bounds = _feed(evidence, _dither(lambda s: 1.0 - 2.0 * s, 0.5, np.random.default_rng(1)), estimate=0.2)
    assert (bounds.low, bounds.high) == (0.0, pytest.approx(HIGH, abs=1e-12))
    assert bounds.z < -3.0 and bounds.contradicted


def test_an_estimate_at_the_peak_of_a_symmetric_dither_is_never_contradicted():
    peak = 0.5 * (LOW + HIGH)
    for k in range(20):
        evidence = PeakEvidence(PeakEvidenceParams())
        samples = list(_dither(lambda s: 1.0 - 50.0 * (s - peak) ** 2, 1.0, np.random.default_rng(k)))
        for i, (t, slip, mu) in enumerate(samples):
            evidence.push(t, slip, mu)
            if i % 10 == 9:
                bounds = evidence.update(t, peak)
                # Whatever the noise makes of the slope, a bound is an edge of the dither, which holds the peak.
                assert bounds.low <= LOW + 1e-12 and bounds.high >= HIGH - 1e-12, (k, t, bounds)
                assert not bounds.contradicted, (k, t, bounds)


def test_a_slip_that_does_not_move_says_nothing():
    evidence = PeakEvidence(PeakEvidenceParams())
    rng = np.random.default_rng(2)
    samples = [(i * DT, 0.09, 0.8 + 0.002 * rng.standard_normal()) for i in range(500)]
    bounds = _feed(evidence, samples, estimate=0.3)
    assert (bounds.low, bounds.high, bounds.contradicted) == (0.0, 1.0, False)
    assert math.isnan(bounds.z)


def test_a_bound_is_forgotten_on_another_surface_on_an_estimate_jump_and_after_its_memory():
    params = PeakEvidenceParams()
    rising = lambda s: 0.5 + 2.0 * s  # noqa: E731
    rng = np.random.default_rng(3)

    # Another surface: friction drops by half, the slip stops moving (no new evidence).
    evidence = PeakEvidence(params)
    assert _feed(evidence, _dither(rising, 0.5, rng), 0.05).low == pytest.approx(LOW)
    after = [(0.5 + i * DT, 0.09, 0.5 * rising(0.09)) for i in range(50)]
    assert _feed(evidence, after, 0.05).low == 0.0

    # The estimate jumps by more than `jump`: a new surface by the estimator's own news.
    evidence = PeakEvidence(params)
    assert _feed(evidence, _dither(rising, 0.5, rng), 0.05).low == pytest.approx(LOW)
    assert evidence.update(0.5, 0.05 + 1.5 * params.jump).low == 0.0

    # Same surface, the slip stops moving: the bound lasts `memory` seconds, then goes.
    evidence = PeakEvidence(params)
    _feed(evidence, _dither(rising, 0.5, rng), 0.05)
    still = [(0.5 + i * DT, 0.09, rising(0.09)) for i in range(round(1.5 * params.memory / DT))]
    lows = [evidence.update(t, 0.05).low for t, s, m in still if evidence.push(t, s, m) is None]
    assert lows[round(0.5 * params.memory / DT)] == pytest.approx(LOW)
    assert lows[-1] == 0.0


def test_clear_forgets_record_and_bounds():
    evidence = PeakEvidence(PeakEvidenceParams())
    _feed(evidence, _dither(lambda s: 0.5 + 2.0 * s, 0.5, np.random.default_rng(4)), 0.05)
    evidence.clear()
    bounds = evidence.update(0.5, 0.05)
    assert (bounds.low, bounds.high, bounds.contradicted) == (0.0, 1.0, False) and math.isnan(bounds.z)


@pytest.mark.parametrize(
    ("field", "value"),
    [("horizon", 0.0), ("horizon", 3.0), ("block", 0.1), ("significance", math.nan), ("min_spread", 0.0),
     ("memory", -1.0), ("jump", 2.0), ("level_change", math.inf)],
)  # fmt: skip
def test_bad_parameters_are_refused_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        PeakEvidenceParams(**{field: value})


def _closed_loop(scenario: str, policy: str):
    from ebrake_bringup.closed_loop import run_closed_loop
    from ebrake_common.aircraft import load_aircraft
    from ebrake_controller.parameters import load_controller_config
    from ebrake_estimator.estimate import USABLE_STATUSES
    from ebrake_estimator.pipeline import EstimatorPipeline, load_predictor

    result = run_closed_loop(scenario, load_controller_config(policy=policy), EstimatorPipeline(load_predictor(),
                             load_aircraft()), seed=1)  # fmt: skip
    e = result.estimates
    usable = np.isin(e.status, list(USABLE_STATUSES))
    truth = result.landing.optimal_slip[np.searchsorted(result.landing.step, e.step)]
    wrong = usable & (np.abs(e.optimal_slip - truth) > 0.02)
    return e, usable, wrong, truth


def test_in_closed_loop_the_probe_lets_the_tire_contradict_an_estimate_off_the_family_and_not_in_it():
    # OffSplit: lambda* 0.238 where the estimator answers about 0.12 with a tiny sigma (docs/estimator.md).
    e, usable, wrong, truth = _closed_loop("OffSplit", "probe")
    assert wrong.sum() > 0.9 * usable.sum()
    assert e.contradicted[wrong].mean() > 0.5
    told = usable & ((e.peak_low > 0) | (e.peak_high < 1))
    assert ((e.peak_low < truth) & (truth < e.peak_high))[told].mean() > 0.9
    # Dry: the estimate is right, and the tire agrees.
    e, usable, wrong, _ = _closed_loop("Dry", "probe")
    assert not wrong.any() and e.contradicted[usable].mean() < 0.02


def test_without_excitation_the_tire_says_nothing_in_steady_braking():
    # mlp regulates at its set point: the slip does not spread, so no bound and no contradiction, right or wrong.
    e, usable, wrong, _ = _closed_loop("OffSplit", "mlp")
    assert wrong.sum() > 0.9 * usable.sum()
    assert e.contradicted[wrong].mean() < 0.1
