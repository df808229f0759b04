"""The sigma-using set-point policies: the Kalman filter against its closed form, the uncertainty-aware rules,
and every policy's bounds under adversarial estimate streams."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from ebrake_bringup.closed_loop import run_closed_loop
from ebrake_common.actuator import load_actuator
from ebrake_common.aircraft import load_aircraft
from ebrake_controller.controller import Controller
from ebrake_controller.interfaces import MODE_FALLBACK, MODE_REGULATING, STATUS_OK, Measurement, SlipEstimate
from ebrake_controller.kalman import RandomWalkKalman
from ebrake_controller.parameters import load_controller_config
from ebrake_controller.setpoint import ESTIMATE_POLICIES, POLICIES, SetpointParams, SetpointPolicy

DT = 1e-3


def params(policy: str, **overrides) -> SetpointParams:
    return replace(load_controller_config(policy=policy).setpoint, **overrides)


def est(step: int, lam: float, sigma: float = 0.005, ood: float = 0.0, flagged: bool = False) -> SlipEstimate:
    return SlipEstimate(step, step * DT, 0, lam, sigma, sigma / lam, STATUS_OK, ood, flagged)


def test_kalman_first_update_takes_the_measurement_then_weights_by_variance():
    q, r1, r2 = 1e-6, 4e-6, 9e-6
    kf = RandomWalkKalman(q, reset_sigmas=100.0)
    assert kf.update(0.15, r1) == 0.15 and kf.variance == r1
    gain = (r1 + q) / (r1 + q + r2)
    assert kf.update(0.16, r2) == pytest.approx(0.15 + gain * 0.01, rel=1e-12)
    assert kf.variance == pytest.approx((1 - gain) * (r1 + q), rel=1e-12)


def test_kalman_variance_converges_to_the_riccati_fixed_point():
    q, r = 2.5e-7, 1e-6
    kf = RandomWalkKalman(q, reset_sigmas=100.0)
    for _ in range(200):
        kf.update(0.1, r)
    # P = (P + q) r / (P + q + r)  <=>  P^2 + q P - q r = 0.
    assert kf.variance == pytest.approx((-q + math.sqrt(q * q + 4 * q * r)) / 2, rel=1e-9)


def test_kalman_restarts_at_a_jump_beyond_the_gate():
    kf = RandomWalkKalman(1e-8, reset_sigmas=3.0)
    for _ in range(20):
        kf.update(0.17, 1e-6)
    total = kf.variance + 1e-8 + 1e-6
    small = 0.17 - 2.9 * math.sqrt(total)
    assert 0.17 > kf.update(small, 1e-6) > small  # inside the gate: smoothed
    kf.update(0.06, 1e-6)  # dry to snow, hundreds of sigmas: taken at once
    assert kf.mean == 0.06 and kf.variance == 1e-6


def test_kalman_policy_filters_per_wheel_and_restarts_after_a_fallback():
    policy = SetpointPolicy(params("kalman", kalman_process_std=1e-3, kalman_reset_sigmas=100.0))
    first = policy.choose(est(0, 0.15, sigma=1e-3), None, 0.0, wheel=0)
    assert first.setpoint == 0.15 and first.mode == MODE_REGULATING
    # The same estimate answered again (every plant step) is not a new measurement.
    assert policy.choose(est(0, 0.15, sigma=1e-3), None, 0.001, wheel=0).setpoint == 0.15
    second = policy.choose(est(10, 0.16, sigma=1e-3), None, 0.010, wheel=0).setpoint
    gain = (1e-6 + 1e-6) / (1e-6 + 1e-6 + 1e-6)
    assert second == pytest.approx(0.15 + gain * 0.01)
    assert policy.choose(est(10, 0.10, sigma=1e-3), None, 0.010, wheel=1).setpoint == 0.10  # own state per wheel
    assert policy.choose(None, None, 0.02, wheel=0).mode == MODE_FALLBACK
    assert policy.choose(est(30, 0.12, sigma=1e-3), None, 0.030, wheel=0).setpoint == 0.12  # restarted


def test_uncertainty_aware_trusts_by_the_ood_score_and_is_conservative_while_flagged():
    p = params("uncertainty_aware", confidence_sigmas=1.0, conservative_setpoint=0.06, release_time=0.0)
    policy = SetpointPolicy(p)
    bound = 0.17 - 0.01
    assert policy.choose(est(0, 0.17, 0.01), None, 0.0).setpoint == pytest.approx(bound)
    assert policy.choose(est(10, 0.17, 0.01, ood=0.5), None, 0.01).setpoint == pytest.approx(
        0.06 + 0.5 * (bound - 0.06)
    )
    assert policy.choose(est(20, 0.17, 0.01, ood=1.0), None, 0.02).setpoint == 0.06
    assert policy.choose(est(30, 0.17, 0.01, ood=0.0, flagged=True), None, 0.03).setpoint == 0.06
    assert policy.choose(est(40, 0.05, 0.01, flagged=True), None, 0.04).setpoint == 0.05  # below lambda_c: as is


def test_uncertainty_aware_releases_after_a_significant_drop_for_the_release_time():
    p = params(
        "uncertainty_aware", confidence_sigmas=0.0, change_sigmas=3.0, release_time=0.05, conservative_setpoint=0.06
    )
    policy = SetpointPolicy(p)
    assert policy.choose(est(0, 0.17, 0.002), None, 0.0).setpoint == 0.17
    # A drop of 0.005 is within 3 combined sigmas (0.0085): no release.
    assert policy.choose(est(10, 0.165, 0.002), None, 0.010).setpoint == 0.165
    # Dry to wet: 0.035 is far beyond: lambda_c for 50 ms, then the estimate again.
    assert policy.choose(est(20, 0.13, 0.002), None, 0.020).setpoint == 0.06
    assert policy.choose(est(20, 0.13, 0.002), None, 0.069).setpoint == 0.06
    assert policy.choose(est(70, 0.13, 0.002), None, 0.070).setpoint == 0.13


SPECIAL = (math.nan, math.inf, -math.inf, 0.0, -0.0, 1e-300, 1e300, -1e300, 5e-324, 1e154, -1.0, 2.0)


@pytest.mark.parametrize("policy", POLICIES)
def test_adversarial_estimate_streams_keep_every_setpoint_finite_and_in_range(policy):
    p = params(policy)
    rng = np.random.default_rng(sum(map(ord, policy)) + 7)
    chooser = SetpointPolicy(p)
    for k in range(2000):
        pick = rng.random()
        lam = float(rng.choice(SPECIAL)) if pick < 0.2 else float(rng.uniform(0.0, 0.4))
        sigma = float(rng.choice(SPECIAL)) if rng.random() < 0.2 else float(10.0 ** rng.uniform(-6, 3))
        ood = float(rng.choice(SPECIAL)) if rng.random() < 0.2 else float(rng.uniform(-1, 3))
        stream = SlipEstimate(int(rng.integers(0, k + 2)), k * DT - float(rng.uniform(0, 0.06)), 0, lam, sigma,
                              sigma, int(rng.integers(0, 6)), ood, bool(k % 2))  # fmt: skip
        truth = float(rng.choice(SPECIAL)) if rng.random() < 0.3 else float(rng.uniform(0.0, 0.4))
        d = chooser.choose(stream, truth, k * DT, wheel=int(k % 3 == 0))
        assert math.isfinite(d.setpoint) and p.min_setpoint <= d.setpoint <= p.max_setpoint, (k, stream, d)
        assert d.mode in (MODE_REGULATING, MODE_FALLBACK) and d.reason


@pytest.mark.parametrize("policy", ESTIMATE_POLICIES)
def test_flags_flipping_every_step_never_break_the_torque_bounds(policy):
    config = load_controller_config(policy=policy)
    actuator = load_actuator()
    controller = Controller(config, load_aircraft(), actuator)
    rng = np.random.default_rng(3)
    for k in range(1000):
        t = k * DT
        m = Measurement(k, t, 40.0, (float(rng.uniform(0, 160)), float(rng.uniform(0, 160))), (3000.0, 3000.0))
        sigma = float(rng.choice((1e-4, 0.5, 1e300, math.nan)))
        ests = [SlipEstimate(k, t, w, float(rng.choice((0.06, 0.17, 0.9))), sigma, sigma, STATUS_OK,
                             float(k % 2) * 5.0, bool(k % 2)) for w in (0, 1)]  # fmt: skip
        out = controller.command(m, ests)
        cap = min(config.pilot.demand(t), actuator.max_torque)
        assert all(math.isfinite(x) and 0.0 <= x <= cap for x in out.torque), (k, out)


def test_rls_policy_refuses_an_mlp_estimator_and_unknown_policies_are_refused():
    from ebrake_estimator.pipeline import EstimatorPipeline, EstimatorSettings, load_predictor

    settings = EstimatorSettings()
    pipeline = EstimatorPipeline(
        load_predictor(samples=settings.samples, window=settings.window), load_aircraft(), settings
    )
    with pytest.raises(ValueError, match="policy 'rls' needs an estimator of kind 'rls', got 'mlp'"):
        run_closed_loop("Dry", load_controller_config(policy="rls"), pipeline)
    with pytest.raises(ValueError, match="policy must be one of mlp, oracle, fixed, uncertainty_aware, kalman, rls"):
        load_controller_config(policy="bayes")
    with pytest.raises(ValueError, match=r"SetpointParams.release_time must be a finite number in \[0, 1\] s"):
        params("uncertainty_aware", release_time=2.0)


def test_default_conservative_setpoint_keeps_most_of_the_peak_friction_on_every_family_road() -> None:
    from ebrake_common.friction import ROADS
    from ebrake_controller.parameters import load_controller_config

    lam_c = load_controller_config(policy="uncertainty_aware").setpoint.conservative_setpoint
    # The policy brakes at lambda_c when it does not trust the estimate: whatever the road, little friction lost.
    for name, curve in ROADS.items():
        assert curve.mu(lam_c) >= 0.975 * curve.peak_friction, (name, lam_c, curve.mu(lam_c) / curve.peak_friction)
