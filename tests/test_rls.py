"""RLS baseline: exact recovery in its span, accuracy on roads, forgetting, guards, offline == online."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ebrake_common.friction import ROADS, TABLE_ROADS, Burckhardt
from ebrake_estimator.baseline import regressor
from ebrake_estimator.estimate import STATUS_DEGRADED, STATUS_INVALID, STATUS_OK
from ebrake_estimator.rls import RlsConfig, RlsPredictor, RlsTracker, rls_window_estimates, rls_window_fit

H = 1e-3


def _admissible(curve: Burckhardt, fitted, low: float, high: float) -> tuple[float, float]:
    """Slip interval where the argmax of a fitted curve can lie, from its own approximation error.

    If |f - mu| <= eps on a range holding lambda* and argmax f, then mu(argmax f) >= mu* - 2 eps: the
    argmax lies where mu >= mu* - 2 eps, eps taken over that set itself (iterated).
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


def _sweep_slip(duration: float, phase: float = 0.0) -> np.ndarray:
    """2 Hz slip sweep over [0, 0.5] at 1 kHz."""
    t = np.arange(0.0, duration, H)
    return 0.25 - 0.25 * np.cos(2.0 * math.pi * 2.0 * t + phase)


def _feed(rls: RlsTracker, slip: np.ndarray, mu: np.ndarray) -> None:
    for lam, f in zip(slip.tolist(), mu.tolist(), strict=True):
        assert rls.update(lam, f)


def _sweep(curve: Burckhardt, rls: RlsTracker, duration: float) -> None:
    slip = _sweep_slip(duration)
    _feed(rls, slip, curve.mu(slip))


def test_defaults_are_the_authors_settings():
    config = RlsConfig()
    assert config.forgetting == 0.999
    np.testing.assert_array_equal(RlsTracker(config).covariance, 20.0 * np.eye(5))


def test_recovers_the_parameters_of_a_curve_in_its_span():
    theta = np.array([0.3, -0.4, -0.5, 0.6, -0.35])
    slip = _sweep_slip(20.0)
    rls = RlsTracker()
    _feed(rls, slip, regressor(slip) @ theta)
    # The prior theta0 = 0 weighs 0.999^20000 = 2e-9 of its start by now.
    np.testing.assert_allclose(rls.theta, theta, rtol=0, atol=1e-8)
    dense = np.linspace(0.0, 0.5, 500_001)
    truth = dense[np.argmax(regressor(dense) @ theta)]
    est = rls.estimate()
    assert est.status == STATUS_OK
    assert est.optimal_slip == pytest.approx(truth, abs=0.05 * 0.5 / 200)  # the argmax: 201 points, refined


def test_equals_the_closed_form_weighted_least_squares_with_its_prior():
    # theta_k = (f^k P0^-1 + sum f^(k-i) phi_i phi_i^T)^-1 sum f^(k-i) phi_i y_i (theta0 = 0), while the
    # covariance ceiling does not bind.
    curve = ROADS["wet"]
    slip = _sweep_slip(1.5)
    y = curve.mu(slip) + np.random.default_rng(1).normal(0.0, 0.01, slip.size)
    rls = RlsTracker()
    _feed(rls, slip, y)
    f, k = 0.999, slip.size
    weights = f ** np.arange(k - 1, -1, -1, dtype=float)
    phi = regressor(slip)
    info = f**k / 20.0 * np.eye(5) + (phi * weights[:, None]).T @ phi
    np.testing.assert_allclose(rls.theta, np.linalg.solve(info, (phi * weights[:, None]).T @ y), rtol=1e-6)


@pytest.mark.parametrize("name", sorted(n for n, c in TABLE_ROADS.items() if c.has_interior_peak))
def test_converges_on_a_burckhardt_road_to_its_optimal_slip(name):
    curve = TABLE_ROADS[name]
    rls = RlsTracker()
    _sweep(curve, rls, 5.0)
    low, high = _admissible(curve, rls.curve, 0.0, 0.5)
    est = rls.estimate()
    assert low <= est.optimal_slip <= high
    if name != "cobblestone_dry":  # its peak (0.40) sits near the sweep's end
        assert est.status == STATUS_OK
        assert abs(est.optimal_slip - curve.optimal_slip) < 0.02


def test_forgetting_tracks_a_change_of_surface():
    dry, snow = ROADS["dry"], ROADS["snow"]
    rls = RlsTracker()
    _sweep(dry, rls, 5.0)
    before = rls.optimal_slip()
    assert abs(before - dry.optimal_slip) < 0.02
    _sweep(snow, rls, 5.0)
    after = rls.optimal_slip()
    low, high = _admissible(snow, rls.curve, 0.0, 0.5)
    assert low <= after <= high
    # 5,000 pairs after the change the dry pairs weigh 0.999^5000 = 0.7 %: the tracker has become a fit of
    # the snow pairs alone, which a fresh tracker fed only those pairs gives.
    fresh = RlsTracker()
    _sweep(snow, fresh, 5.0)
    assert abs(after - fresh.optimal_slip()) < abs(before - fresh.optimal_slip()) / 20
    # Without forgetting the dry half keeps half the weight and the estimate stays between the surfaces.
    stubborn = RlsTracker(RlsConfig(forgetting=1.0))
    _sweep(dry, stubborn, 5.0)
    _sweep(snow, stubborn, 5.0)
    assert abs(stubborn.optimal_slip() - snow.optimal_slip) > 4 * abs(after - snow.optimal_slip)


def test_covariance_ceiling_prevents_windup_under_poor_excitation():
    wet = ROADS["wet"]
    config = RlsConfig()
    rls = RlsTracker(config)
    _sweep(wet, rls, 2.0)
    for _ in range(20_000):  # slip held at a set point: no excitation for 20 memory lengths
        rls.update(0.12, float(wet.mu(0.12)))
        assert float(np.trace(rls.covariance)) <= config.max_covariance_trace * (1 + 1e-12)
    assert np.all(np.isfinite(rls.theta))
    np.testing.assert_array_equal(rls.covariance, rls.covariance.T)
    _sweep(wet, rls, 2.0)
    low, high = _admissible(wet, rls.curve, 0.0, 0.5)
    assert low <= rls.optimal_slip() <= high


def test_non_finite_pairs_are_refused():
    rls = RlsTracker()
    assert rls.estimate().status == STATUS_INVALID and math.isnan(rls.optimal_slip())
    for pair in ((math.nan, 0.5), (0.1, math.inf), (-math.inf, 0.2)):
        assert not rls.update(*pair)
    assert rls.count == 0 and rls.rejected == 3
    np.testing.assert_array_equal(rls.theta, np.zeros(5))
    windows = np.tile(np.linspace(0.01, 0.3, 30), (3, 1))
    windows[2, 7] = math.inf
    with pytest.raises(ValueError, match=r"windows\[2, 7\] \(mu of pair 3\) must be a finite number, got inf"):
        rls_window_estimates(windows)
    with pytest.raises(ValueError, match=r"windows must have shape \(N, 2 n\)"):
        rls_window_estimates(np.zeros((2, 7)))


def test_a_window_below_the_peak_is_degraded_at_its_slip_end():
    dry = ROADS["dry"]
    slip = np.linspace(0.01, 0.06, 15)  # all well below lambda* = 0.17
    window = np.empty(30)
    window[0::2], window[1::2] = slip, dry.mu(slip)
    fit = rls_window_fit(window[None, :])
    assert fit.status[0] == STATUS_DEGRADED
    assert fit.optimal_slip[0] == pytest.approx(0.06)


def test_offline_windows_equal_the_streaming_tracker_on_the_same_pairs():
    rng = np.random.default_rng(3)
    windows = []
    for name in ("dry", "wet", "snow"):
        slip = np.sort(rng.uniform(0.0, 0.4, 15))
        w = np.empty(30)
        w[0::2], w[1::2] = slip, ROADS[name].mu(slip) + rng.normal(0.0, 0.005, 15)
        windows.append(w)
    fit = rls_window_fit(np.stack(windows))
    for b, w in enumerate(windows):
        rls = RlsTracker()
        _feed(rls, w[0::2], w[1::2])
        np.testing.assert_allclose(fit.theta[b], rls.theta, rtol=1e-9, atol=1e-12)
        # The tracker's envelope shrinks by the forgetting factor, the window's range is [min, max]: close, not equal.
        assert fit.optimal_slip[b] == pytest.approx(rls.optimal_slip(), abs=5e-3)
    np.testing.assert_array_equal(rls_window_estimates(np.stack(windows)), fit.optimal_slip)


def test_sigma_is_finite_and_shrinks_with_less_noise():
    curve = ROADS["wet"]
    slip = _sweep_slip(3.0)
    rng = np.random.default_rng(0)
    sigmas = []
    for noise in (0.02, 0.002):
        rls = RlsTracker()
        _feed(rls, slip, curve.mu(slip) + rng.normal(0.0, noise, slip.size))
        est = rls.estimate()
        assert est.status == STATUS_OK and 0.0 < est.sigma < 0.05
        sigmas.append(est.sigma)
    # s^2 holds the regressor's misfit to the curve besides the noise: a tenth of the noise is not a tenth of sigma.
    assert sigmas[1] < sigmas[0] / 2


def test_predictor_runs_the_offline_fit_and_validates():
    window = np.empty(30)
    slip = np.linspace(0.0, 0.4, 15)
    window[0::2], window[1::2] = slip, ROADS["dry"].mu(slip)
    est = RlsPredictor().predict(window)
    assert est.mean == rls_window_estimates(window[None, :])[0]
    assert len(RlsPredictor().trackers(2)) == 2
    with pytest.raises(ValueError, match=r"RlsPredictor\.window must be an integer >= 1"):
        RlsPredictor(window=0)
    with pytest.raises(ValueError, match=r"RlsConfig\.forgetting must be a finite number in \(0, 1\]"):
        RlsConfig(forgetting=0.0)
    with pytest.raises(ValueError, match=r"RlsConfig\.initial_covariance"):
        RlsConfig(initial_covariance=-1.0)


def test_pipeline_kind_rls_streams_every_valid_pair_into_its_wheel_tracker():
    from ebrake_common.aircraft import load_aircraft
    from ebrake_estimator.pipeline import EstimatorPipeline, EstimatorSettings, make_predictor
    from ebrake_estimator.reconstruction import WheelReconstructor
    from ebrake_sim.plant import Plant

    aircraft = load_aircraft()
    settings = EstimatorSettings()
    pipeline = EstimatorPipeline(make_predictor("rls", samples=settings.samples), aircraft, settings)
    plant = Plant("dsw")
    replay = [(WheelReconstructor(aircraft), RlsTracker()) for _ in range(2)]
    torque, ticks = 0.0, 0
    while not plant.finished and plant.step_index < 3000:
        m = plant.measure()
        estimates = pipeline.update(m)
        for i, (recon, rls) in enumerate(replay):
            pair = recon.update(m.speed, m.wheel_rates[i], m.torques[i], m.time)
            if pair is not None:
                rls.update(*pair)
        for i, est in enumerate(estimates):
            if est.status in (STATUS_OK, STATUS_DEGRADED):
                ticks += 1
                expected = replay[i][1].estimate()
                assert est.optimal_slip == expected.optimal_slip and est.sigma == expected.sigma
        torque = min(torque + 2.0, 2500.0 if plant.step_index % 400 < 200 else 800.0)  # excite the slip
        plant.step((torque, 0.8 * torque))
    assert ticks > 400
