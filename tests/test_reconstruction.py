"""Filtered differentiator and (slip, friction) reconstruction against closed-form truth."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from ebrake_common.friction import road
from ebrake_estimator.derivative_filter import FilteredDifferentiator, filter_batch
from ebrake_estimator.reconstruction import (
    ReconstructionConfig,
    Rejection,
    WheelModel,
    WheelReconstructor,
    reconstruct_batch,
)

TAU = 0.01
H = 1e-3


def _ramp_from_rest(t: np.ndarray, u0: float, m: float, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time response of (L, D) to u = u0 + m t from rest at u0: steady ramp plus decaying deviation."""
    a = t / tau
    decay = np.exp(-a)
    e0, e1 = 2.0 * tau * m, -m
    value = u0 + m * t - 2.0 * tau * m + decay * ((1.0 + a) * e0 + t * e1)
    derivative = m + decay * (-(a / tau) * e0 + (1.0 - a) * e1)
    return value, derivative


def test_filter_is_exact_on_a_ramp_for_any_step_lengths() -> None:
    rng = np.random.default_rng(1)
    t = np.concatenate(([0.0], np.cumsum(rng.uniform(1e-4, 4e-3, size=400))))
    u = 3.0 - 7.5 * t
    value, derivative = filter_batch(t, u, TAU)
    exact_value, exact_derivative = _ramp_from_rest(t, 3.0, -7.5, TAU)
    np.testing.assert_allclose(value, exact_value, rtol=0, atol=1e-12)
    np.testing.assert_allclose(derivative, exact_derivative, rtol=0, atol=1e-10)


def test_streaming_filter_equals_batch_bit_for_bit() -> None:
    rng = np.random.default_rng(2)
    t = np.concatenate(([0.0], np.cumsum(rng.uniform(5e-4, 2e-3, size=300))))
    u = np.sin(7.0 * t) + 0.01 * rng.standard_normal(t.size)
    value, derivative = filter_batch(t, u, TAU)
    stream = FilteredDifferentiator(TAU)
    for k in range(t.size):
        stream.step(u[k], t[k] - t[k - 1] if k else 0.0)
        assert stream.value == value[k]
        assert stream.derivative == derivative[k]


def test_filter_frequency_response_matches_transfer_function() -> None:
    omega = 2.0 * math.pi * 3.0
    t = np.arange(0.0, 1.0, H)
    _, derivative = filter_batch(t, np.sin(omega * t), TAU)
    response = 1j * omega / (1j * omega * TAU + 1.0) ** 2
    expected = np.imag(response * np.exp(1j * omega * t))
    settled = t > 20 * TAU
    # Linear interpolation between samples misstates the input slope by at most h sup|u''| = h omega^2,
    # which the unit-gain low-pass passes on at most unchanged; the start-up transient is < 1e-7 by 20 tau.
    tolerance = H * omega**2 + 1e-7 * omega
    assert np.max(np.abs(derivative[settled] - expected[settled])) <= tolerance


def test_derivative_noise_gain_is_as_documented() -> None:
    # The discrete filter is linear time-invariant at a fixed step: its white-noise gain is the l2 norm of its
    # impulse response, to compare with the continuous-time figure sqrt(h / (4 tau^3)) quoted in the docs.
    t = np.arange(0.0, 0.5, H)
    impulse = np.zeros(t.size)
    impulse[1] = 1.0
    _, response = filter_batch(t, impulse, TAU)
    gain = math.sqrt(np.sum(response**2))
    continuous = math.sqrt(H / (4.0 * TAU**3))
    assert 0.9 * continuous <= gain <= continuous


def test_filter_rejects_bad_arguments() -> None:
    with pytest.raises(ValueError, match="tau"):
        FilteredDifferentiator(0.0)
    stream = FilteredDifferentiator(TAU)
    stream.step(1.0, 0.0)
    with pytest.raises(ValueError, match="dt"):
        stream.step(1.0, 0.0)
    with pytest.raises(ValueError, match="increasing"):
        filter_batch([0.0, 0.0], [1.0, 2.0], TAU)


# A closed-form braking run: linear deceleration, sinusoidal slip sweep across the dry peak, a load that lift
# reduces quadratically, and the brake torque that makes the wheel follow exactly (J w' = r mu F_z - T_b).
RADIUS = 0.3
INERTIA = 0.45
MASS, GRAVITY, SHARE, LIFT = 5000.0, 9.81, 0.45, 3.0
V0, DECEL = 60.0, 2.0
SLIP_MEAN, SLIP_AMP, OMEGA = 0.15, 0.1, 2.0 * math.pi
DURATION = 5.0
DRY = road("dry")


def _load(speed: float) -> float:
    return max(SHARE * (MASS * GRAVITY - LIFT * speed * speed), 0.0)


WHEEL = WheelModel(wheel_radius=RADIUS, wheel_inertia=INERTIA, load=_load)


@dataclass(frozen=True)
class Truth:
    t: np.ndarray
    v: np.ndarray
    w: np.ndarray
    torque: np.ndarray
    slip: np.ndarray
    mu: np.ndarray
    w_dot: np.ndarray
    w_ddot: np.ndarray
    force_dot: np.ndarray
    load: np.ndarray


def _truth(t: np.ndarray) -> Truth:
    v = V0 - DECEL * t
    v_dot = -DECEL
    slip = SLIP_MEAN + SLIP_AMP * np.sin(OMEGA * t)
    slip_dot = SLIP_AMP * OMEGA * np.cos(OMEGA * t)
    slip_ddot = -SLIP_AMP * OMEGA**2 * np.sin(OMEGA * t)
    w = v * (1.0 - slip) / RADIUS
    w_dot = (v_dot * (1.0 - slip) - v * slip_dot) / RADIUS
    w_ddot = (-2.0 * v_dot * slip_dot - v * slip_ddot) / RADIUS
    load = SHARE * (MASS * GRAVITY - LIFT * v**2)
    mu = DRY.mu(slip)
    force_dot = -2.0 * SHARE * LIFT * v * v_dot * mu + load * DRY.dmu_dslip(slip) * slip_dot
    torque = RADIUS * load * mu - INERTIA * w_dot
    return Truth(t, v, w, torque, slip, mu, w_dot, w_ddot, force_dot, load)


def _lag_bounds(truth: Truth, tau: float) -> tuple[float, float]:
    """Worst-case errors of the matched-low-pass reconstruction on this run, from |u - L u| <= 2 tau sup|u'|.

    The kernel of (1 - L(s)) / s = tau / (tau s + 1) + tau / (tau s + 1)^2 is positive with integral 2 tau.
    Slip: lambda_hat - lambda = r (w (v_L - v) + v (w - w_L)) / (v v_L). Friction: mu_hat = L[F_x] / F_z(v_L)
    with F_x = mu F_z, since L[J w' + T_b] = r L[F_x] exactly.
    """
    d_v = 2.0 * tau * DECEL
    d_w = 2.0 * tau * np.max(np.abs(truth.w_dot))
    d_force = 2.0 * tau * np.max(np.abs(truth.force_dot))
    v_min = np.min(truth.v)
    slip_bound = RADIUS * (np.max(truth.w) * d_v + np.max(truth.v) * d_w) / (v_min * (v_min - d_v))
    load_low = _load(np.max(truth.v) + d_v)
    load_slope = 2.0 * SHARE * LIFT * (np.max(truth.v) + d_v)
    force_max = np.max(np.abs(truth.mu * truth.load))
    mu_bound = d_force / load_low + force_max * load_slope * d_v / load_low**2
    return float(slip_bound), float(mu_bound)


def _run(wheel: WheelReconstructor, t, v, w, torque) -> tuple[np.ndarray, np.ndarray]:
    slip = np.full(t.size, np.nan)
    mu = np.full(t.size, np.nan)
    for k in range(t.size):
        pair = wheel.update(float(v[k]), float(w[k]), float(torque[k]), float(t[k]))
        if pair is not None:
            slip[k], mu[k] = pair
    return slip, mu


# Filter-start transient after the 10 tau warm-up and the h^2 interpolation terms are below 1e-3 of the lag
# terms on this run (h^2 omega / (16 tau) ~ 4e-5); 1 % covers them.
MARGIN = 1.01


def test_reconstruction_converges_to_truth_within_the_filter_lag_bound() -> None:
    truth = _truth(np.arange(0.0, DURATION, H))
    slip, mu = _run(WheelReconstructor(WHEEL), truth.t, truth.v, truth.w, truth.torque)
    valid = ~np.isnan(slip)
    assert np.array_equal(valid, truth.t >= ReconstructionConfig().warmup - 1e-12)
    slip_bound, mu_bound = _lag_bounds(truth, TAU)
    slip_err = np.max(np.abs(slip[valid] - truth.slip[valid]))
    mu_err = np.max(np.abs(mu[valid] - truth.mu[valid]))
    assert slip_err <= MARGIN * slip_bound
    assert mu_err <= MARGIN * mu_bound
    # The bounds are not vacuous: the error actually reaches most of them (the lag is real).
    assert slip_err >= 0.5 * slip_bound and mu_err >= 0.3 * mu_bound
    # The lag bound shrinks with tau, and so does the error.
    fast = WheelReconstructor(WHEEL, ReconstructionConfig(time_constant=TAU / 4))
    slip_fast, _ = _run(fast, truth.t, truth.v, truth.w, truth.torque)
    assert np.nanmax(np.abs(slip_fast - truth.slip)) <= MARGIN * _lag_bounds(truth, TAU / 4)[0]


def test_matched_filtering_keeps_pairs_on_the_friction_curve() -> None:
    truth = _truth(np.arange(0.0, DURATION, H))
    slip, mu = _run(WheelReconstructor(WHEEL), truth.t, truth.v, truth.w, truth.torque)
    valid = ~np.isnan(slip)
    off_curve = np.max(np.abs(mu[valid] - DRY.mu(slip[valid])))
    # The pair is about (L[lambda], L[mu(lambda)]); L averages over the kernel t e^(-t/tau) / tau^2, whose
    # variance is 2 tau^2, so by Jensen |L[mu(lambda)] - mu(L[lambda])| <= sup|mu''| sup|lambda'|^2 tau^2.
    # The speed and load drifts add cross terms of order DECEL tau^2 sup|lambda'| / v < 1e-5 here.
    slip_low = SLIP_MEAN - SLIP_AMP
    curvature = DRY.b1 * DRY.b2**2 * math.exp(-DRY.b2 * slip_low)
    jensen = curvature * (SLIP_AMP * OMEGA) ** 2 * TAU**2
    assert off_curve <= jensen + 1e-5
    # ... which is far inside the time-aligned error that the lag causes.
    assert off_curve <= 0.25 * _lag_bounds(truth, TAU)[1]


def test_unfiltered_signals_give_exact_slip_and_inertia_term_lag_only() -> None:
    truth = _truth(np.arange(0.0, DURATION, H))
    config = ReconstructionConfig(filter_signals=False)
    slip, mu = _run(WheelReconstructor(WHEEL, config), truth.t, truth.v, truth.w, truth.torque)
    valid = ~np.isnan(slip)
    np.testing.assert_allclose(slip[valid], truth.slip[valid], rtol=0, atol=1e-12)
    # Only J dw/dt is filtered: |w' - D w| <= 2 tau sup|w''| (lag) + h sup|w''| (slope of the interpolant).
    load_low = np.min(truth.load)
    bound = INERTIA * (2.0 * TAU + H) * np.max(np.abs(truth.w_ddot)) / (RADIUS * load_low)
    assert np.max(np.abs(mu[valid] - truth.mu[valid])) <= MARGIN * bound


def test_noisy_reconstruction_error_is_lag_plus_filtered_noise() -> None:
    truth = _truth(np.arange(0.0, DURATION, H))
    rng = np.random.default_rng(3)
    sigma_v, sigma_w, sigma_t = 0.05, 0.05, 20.0
    v = truth.v + sigma_v * rng.standard_normal(truth.t.size)
    w = truth.w + sigma_w * rng.standard_normal(truth.t.size)
    torque = truth.torque + sigma_t * rng.standard_normal(truth.t.size)
    slip, mu = _run(WheelReconstructor(WHEEL), truth.t, v, w, torque)
    valid = ~np.isnan(slip)
    # White noise through L keeps std * sqrt(h / (4 tau)); through D, std * sqrt(h / (4 tau^3)) per second
    # (continuous-time figures, upper bounds for the sampled filter). Propagated to first order:
    low = math.sqrt(H / (4.0 * TAU))
    high = math.sqrt(H / (4.0 * TAU**3))
    v_min, w_max, load_low = np.min(truth.v), np.max(truth.w), np.min(truth.load)
    slip_std = math.hypot(RADIUS * sigma_w * low / v_min, RADIUS * w_max * sigma_v * low / v_min**2)
    mu_std = math.hypot(INERTIA * sigma_w * high, sigma_t * low) / (RADIUS * load_low)
    slip_bound, mu_bound = _lag_bounds(truth, TAU)
    # 6 standard deviations: the largest of ~5,000 correlated Gaussian samples stays below 4.5 in practice.
    assert np.max(np.abs(slip[valid] - truth.slip[valid])) <= MARGIN * slip_bound + 6.0 * slip_std
    assert np.max(np.abs(mu[valid] - truth.mu[valid])) <= MARGIN * mu_bound + 6.0 * mu_std


def test_invalid_samples_are_counted_by_reason_and_never_fed() -> None:
    truth = _truth(np.arange(0.0, 1.0, H))
    wheel = WheelReconstructor(WHEEL)
    clean = WheelReconstructor(WHEEL)
    bad = {
        300: (math.nan, None, None, Rejection.NONFINITE),
        301: (None, math.inf, None, Rejection.NONFINITE),
        302: (None, None, -math.inf, Rejection.NONFINITE),
        400: (-1.0, None, None, Rejection.NEGATIVE_SPEED),
        500: (None, -0.1, None, Rejection.NEGATIVE_WHEEL_RATE),
    }
    for k in range(truth.t.size):
        sample = [truth.v[k], truth.w[k], truth.torque[k]]
        if k in bad:
            for i, value in enumerate(bad[k][:3]):
                if value is not None:
                    sample[i] = value
            assert wheel.update(*sample, truth.t[k]) is None
            continue
        pair = wheel.update(*sample, truth.t[k])
        assert pair == clean.update(*sample, truth.t[k])
    assert wheel.update(truth.v[-1], truth.w[-1], truth.torque[-1], truth.t[-1]) is None
    counts = wheel.rejected
    assert counts[Rejection.NONFINITE] == 3
    assert counts[Rejection.NEGATIVE_SPEED] == 1
    assert counts[Rejection.NEGATIVE_WHEEL_RATE] == 1
    assert counts[Rejection.NON_INCREASING_TIME] == 1
    assert counts[Rejection.WARMUP] == clean.rejected[Rejection.WARMUP] == 100
    assert wheel.accepted == clean.accepted == truth.t.size - 100 - len(bad)


def test_low_speed_unloaded_and_gap_rules() -> None:
    # Raw signals so that a step in speed reaches the load model at once.
    config = ReconstructionConfig(filter_signals=False, warmup=0.02, max_gap=0.01, min_normal_load=100.0)
    lifted = WheelModel(RADIUS, INERTIA, load=lambda speed: 0.0 if speed > 50.0 else 1e4)
    wheel = WheelReconstructor(lifted, config)
    for k in range(30):
        wheel.update(40.0, 110.0, 500.0, k * H)
    assert wheel.accepted == 10 and wheel.rejected[Rejection.WARMUP] == 20
    wheel.update(60.0, 170.0, 500.0, 0.030)
    assert wheel.rejected[Rejection.UNLOADED] == 1
    wheel.update(4.0, 10.0, 500.0, 0.031)
    assert wheel.rejected[Rejection.LOW_SPEED] == 1
    # A gap longer than max_gap restarts the filters: the warm-up starts over.
    for k in range(25):
        wheel.update(40.0, 110.0, 500.0, 0.1 + k * H)
    assert wheel.rejected[Rejection.WARMUP] == 40 and wheel.accepted == 15
    wheel.reset()
    assert wheel.update(40.0, 110.0, 500.0, 0.2) is None
    assert wheel.rejected[Rejection.WARMUP] == 41


def test_a_locked_wheel_gives_no_pairs_and_restarts_the_warmup() -> None:
    # The brake holds a locked wheel at w = 0 whatever the torque, so T_b says nothing about friction then.
    config = ReconstructionConfig(warmup=0.02)
    wheel = WheelReconstructor(WHEEL, config)
    lock_rate = config.lock_speed / RADIUS
    rates = [150.0] * 40 + [lock_rate, 0.0, 0.0] + [150.0] * 30
    for k, rate in enumerate(rates):
        wheel.update(50.0, rate, 3000.0, k * H)
    assert wheel.rejected[Rejection.LOCKED] == 3
    # 20 warm-up samples at the start and 20 after the last locked sample.
    assert wheel.rejected[Rejection.WARMUP] == 40
    assert wheel.accepted == 20 + 10


@pytest.mark.parametrize("filter_signals", [True, False])
def test_batch_equals_streaming_exactly(filter_signals: bool) -> None:
    truth = _truth(np.arange(0.0, 1.5, H))
    rng = np.random.default_rng(4)
    t = truth.t.copy()
    t[800:] += 0.2  # a gap that restarts the filters
    v = truth.v + 0.05 * rng.standard_normal(t.size)
    v[1000:1010] = 3.0  # below min_speed
    w = np.stack([truth.w, truth.w * 1.01], axis=1) + 0.05 * rng.standard_normal((t.size, 2))
    torque = np.stack([truth.torque, truth.torque * 0.99], axis=1) + 20.0 * rng.standard_normal((t.size, 2))
    w[[200, 201], 0] = np.nan
    w[1100:1120, 1] = np.abs(w[1100:1120, 1]) * 1e-3  # a locked stretch
    w[300, 1] = -1.0
    torque[400, 1] = np.inf
    v[600] = -2.0
    config = ReconstructionConfig(filter_signals=filter_signals)
    batch = reconstruct_batch(t, v, w, torque, WHEEL, config)
    for wheel_index in range(2):
        stream = WheelReconstructor(WHEEL, config)
        slip, mu = _run(stream, t, v, w[:, wheel_index], torque[:, wheel_index])
        np.testing.assert_array_equal(batch.slip[:, wheel_index], slip)
        np.testing.assert_array_equal(batch.mu[:, wheel_index], mu)
        reasons = batch.reason[:, wheel_index]
        assert int(np.sum(batch.valid[:, wheel_index])) == stream.accepted
        for reason, count in stream.rejected.items():
            assert int(np.sum(reasons == reason)) == count
    covered = set(np.unique(batch.reason).tolist())
    assert covered == {0} | {r.value for r in Rejection} - {Rejection.NON_INCREASING_TIME, Rejection.UNLOADED}
    one = reconstruct_batch(t, v, w[:, 0], torque[:, 0], WHEEL, config)
    np.testing.assert_array_equal(one.mu, batch.mu[:, 0])


def test_config_validation_names_the_field() -> None:
    with pytest.raises(ValueError, match="ReconstructionConfig.min_speed"):
        ReconstructionConfig(min_speed=0.0)
    with pytest.raises(ValueError, match="ReconstructionConfig.time_constant"):
        ReconstructionConfig(time_constant=-1.0)
    with pytest.raises(ValueError, match="WheelModel.wheel_radius"):
        WheelModel(wheel_radius=0.0, wheel_inertia=1.0, load=_load)
