"""scripts/eval_reconstruction.py on short braked landings, against bounds derived from the plant and the filter."""

from __future__ import annotations

import math

import numpy as np
from eval_reconstruction import braked_landing, evaluate_landing, lag_samples

from ebrake_common.actuator import load_actuator
from ebrake_common.aircraft import load_aircraft
from ebrake_estimator.reconstruction import ReconstructionConfig

AIRCRAFT = load_aircraft()


def test_noise_free_derivative_only_pairs_match_truth_within_the_filter_bound() -> None:
    """Ideal sensors, no low-pass of v, w, T_b: slip is exact, friction errs only through J D[w].

    mu_hat - mu = J (D[w] - w') / (r F_z(v)), and for the first-order-hold filter
    |D[w] - w'| <= (2 tau + h) sup|w''| (docs/estimator.md; tests/test_reconstruction.py).
    sup|w''| comes from the truth: eq. (1) gives w' = (r mu F_z - T_b) / J at every sample,
    and each difference quotient is a step average of w''. Within a step only the actuator
    term varies fast: its slope decays as exp(-t / t_a) under the held command, so the
    instantaneous |T_b'| exceeds its step average by at most (h / t_a) / (1 - exp(-h / t_a)).
    """
    landing = braked_landing("Dry", seed=0, sensor_noise=False, max_time=1.0, aircraft=AIRCRAFT)
    config = ReconstructionConfig(filter_signals=False)
    evaluation = evaluate_landing(landing, config, AIRCRAFT)
    valid = evaluation.batch.valid
    assert valid.any()
    np.testing.assert_allclose(evaluation.batch.slip[valid], landing.slip[valid], rtol=0.0, atol=1e-12)

    r, J, h = AIRCRAFT.wheel_radius, AIRCRAFT.wheel_inertia, landing.dt
    load = np.array([AIRCRAFT.normal_load(v) for v in landing.speed])
    w_dot = (r * landing.friction * load[:, None] - landing.torque) / J
    a = h / load_actuator().time_constant
    within_step = a / (1.0 - math.exp(-a))
    w_ddot_sup = within_step * np.max(np.abs(np.diff(w_dot, axis=0))) / h
    bound = J * (2.0 * config.time_constant + h) * w_ddot_sup / (r * load.min())
    error = np.abs(evaluation.batch.mu[valid] - landing.friction[valid])
    assert error.max() <= bound, (error.max(), bound)


def test_matched_pairs_lag_the_truth_by_two_tau() -> None:
    """Default reconstruction with sensor noise: the truth delayed by the documented 2 tau fits better than at
    the same instant (the matched pair is the motion low-passed by L(s) = 1 / (tau s + 1)^2, which delays a
    ramp by 2 tau)."""
    landing = braked_landing("Dry", seed=1, max_time=2.0, aircraft=AIRCRAFT)
    evaluation = evaluate_landing(landing, ReconstructionConfig(), AIRCRAFT)
    lag = evaluation.lag
    assert lag == lag_samples(ReconstructionConfig(), landing.dt) == round(0.02 / landing.dt)
    sums = evaluation.sums()
    same_slip, same_mu = sums.rmse(0)
    delayed_slip, delayed_mu = sums.rmse(lag)
    assert delayed_slip < same_slip
    assert delayed_mu < same_mu


def test_every_sample_is_a_pair_or_a_counted_rejection() -> None:
    """No lock on a dry oracle landing: the only warm-up is the first warmup / dt samples of each wheel."""
    landing = braked_landing("Dry", seed=0, max_time=1.0, aircraft=AIRCRAFT)
    config = ReconstructionConfig()
    evaluation = evaluate_landing(landing, config, AIRCRAFT)
    rejected = evaluation.rejected()
    assert int(evaluation.batch.valid.sum()) + sum(rejected.values()) == evaluation.batch.reason.size
    assert rejected["locked"] == 0
    assert rejected["warmup"] == 2 * math.ceil(config.warmup / landing.dt - 1e-9)
