"""The MMSE floor of scripts/estimator_bound.py: its posterior mean against windows whose answer is known."""

import numpy as np
from estimator_bound import posterior_mean

from ebrake_estimator.curve_family import curve_with_optimal_slip
from ebrake_estimator.dataset import WindowSet

PAIRS = 15


def windows_of(lam_star: float, slips: list[np.ndarray]) -> WindowSet:
    curve = curve_with_optimal_slip(lam_star)
    x = np.empty((len(slips), 2 * PAIRS), dtype=np.float32)
    for i, lam in enumerate(slips):
        x[i, 0::2], x[i, 1::2] = lam, curve.mu(lam)
    n = len(slips)
    slip = np.array([s.mean() for s in slips], dtype=np.float32)
    return WindowSet(x, np.full(n, lam_star, dtype=np.float32), np.zeros(n, np.int32), np.zeros(n, bool), slip)


def test_a_window_across_the_peak_is_pinned_to_its_curve() -> None:
    stars = np.linspace(0.05, 0.17, 241)
    curves = [curve_with_optimal_slip(float(s)) for s in stars]
    for truth in (0.07, 0.1, 0.13):
        window = windows_of(truth, [np.linspace(truth - 0.05, truth + 0.05, PAIRS)])
        estimate = posterior_mean(window, stars, curves, noise_mu=0.01, noise_slip=0.001)
        assert abs(estimate[0] - truth) < 2 * (stars[1] - stars[0]), (truth, estimate)


def test_an_uninformative_window_gives_the_prior_mean() -> None:
    # At zero slip every Burckhardt curve gives mu = 0: the likelihood is flat and the posterior is the prior.
    stars = np.linspace(0.05, 0.17, 61)
    curves = [curve_with_optimal_slip(float(s)) for s in stars]
    window = windows_of(0.1, [np.zeros(PAIRS)])
    estimate = posterior_mean(window, stars, curves, noise_mu=0.01, noise_slip=0.0)
    assert abs(estimate[0] - stars.mean()) < 1e-9
