"""Least-squares baseline on the de Castro regressor: accuracy on the reference roads, tracking, windup."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ebrake_common.friction import ROADS, Burckhardt
from ebrake_estimator.baseline import (
    BaselinePredictor,
    argmax_on_range,
    baseline_estimate_window,
    baseline_estimate_windows,
    regressor,
)


def _admissible(curve: Burckhardt, fitted, low: float, high: float) -> tuple[float, float]:
    """Slip interval where the argmax of a fitted curve can lie, from its own approximation error.

    If |f - mu| <= eps on a range holding lambda* and argmax f, then mu(argmax f) >= f(argmax f) - eps >=
    f(lambda*) - eps >= mu* - 2 eps: the argmax lies where mu >= mu* - 2 eps. eps is taken over that set
    itself (iterated), which only tightens it.
    """
    grid = np.linspace(low, high, 20_001)
    mu, f = curve.mu(grid), fitted(grid)
    inside = np.ones(grid.size, dtype=bool)
    while True:
        eps = float(np.max(np.abs(f - mu)[inside]))
        narrower = mu >= curve.peak_friction - 2.0 * eps
        if np.array_equal(narrower, inside):
            return float(grid[inside].min()), float(grid[inside].max())
        inside = narrower


def _window(curve: Burckhardt, slip: np.ndarray) -> np.ndarray:
    window = np.empty(2 * slip.size)
    window[0::2] = slip
    window[1::2] = curve.mu(slip)
    return window


@pytest.mark.parametrize("name", sorted(ROADS))
def test_window_fit_recovers_optimal_slip_within_its_approximation_bound(name: str) -> None:
    curve = ROADS[name]
    slip = np.linspace(0.0, 0.5, 15)
    estimate = baseline_estimate_window(_window(curve, slip))
    theta = np.linalg.pinv(regressor(slip)) @ curve.mu(slip)
    low, high = _admissible(curve, lambda s: regressor(s) @ theta, 0.0, 0.5)
    assert low <= estimate <= high
    assert low <= curve.optimal_slip <= high
    # The dense fit on [0, 0.5] is what the regressor can do at best; its argmax is bounded the same way.
    dense = np.linspace(0.0, 0.5, 5001)
    theta_dense = np.linalg.lstsq(regressor(dense), curve.mu(dense), rcond=None)[0]
    dense_low, dense_high = _admissible(curve, lambda s: regressor(s) @ theta_dense, 0.0, 0.5)
    assert dense_low <= float(argmax_on_range(theta_dense, 0.0, 0.5, 2001)) <= dense_high


def test_argmax_is_restricted_to_the_range_and_refined_between_grid_points() -> None:
    slip = np.linspace(0.0, 0.5, 200)
    theta = np.linalg.lstsq(regressor(slip), ROADS["dry"].mu(slip), rcond=None)[0]
    fine = np.linspace(0.0, 0.5, 500_001)
    exact = fine[np.argmax(regressor(fine) @ theta)]
    # The grid alone locates the peak to half a step; the parabola through the best three points, whose
    # error shrinks as the step squared, to a small fraction of it.
    step = 0.5 / 200
    assert abs(float(argmax_on_range(theta, 0.0, 0.5, 201)) - exact) < 0.05 * step
    assert float(argmax_on_range(theta, 0.0, 0.1)) == pytest.approx(0.1)
    assert float(argmax_on_range(theta, 0.3, 0.5)) == pytest.approx(0.3)
    assert float(argmax_on_range(theta, 0.2, 0.2)) == 0.2


def test_batch_matches_single_windows_and_flags_nonfinite() -> None:
    rng = np.random.default_rng(0)
    windows = np.stack([_window(ROADS[name], np.sort(rng.uniform(0, 0.5, 15))) for name in ("dry", "wet", "snow")])
    windows = np.vstack([windows, windows[:1]])
    windows[3, 7] = np.nan
    batch = baseline_estimate_windows(windows)
    assert [baseline_estimate_window(w) for w in windows[:3]] == batch[:3].tolist()
    assert math.isnan(batch[3])


def test_predictor_gives_the_window_fit_with_zero_sigma() -> None:
    window = _window(ROADS["wet"], np.linspace(0.0, 0.5, 15))
    est = BaselinePredictor().predict(window)
    assert est.mean == baseline_estimate_window(window) and est.sigma == 0.0
    assert est.window_slip == pytest.approx(0.25)


def test_shape_is_checked() -> None:
    with pytest.raises(ValueError, match="shape"):
        baseline_estimate_windows(np.zeros((2, 7)))
