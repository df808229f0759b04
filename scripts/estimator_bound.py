#!/usr/bin/env python3
"""The smallest lambda* RMSE any estimator can reach on the reference-road windows, for a training range.

    .venv/bin/python scripts/estimator_bound.py                       # committed range, braking windows
    .venv/bin/python scripts/estimator_bound.py --ranges 0.05:0.17 0.05:0.18

A window of 15 noisy (lambda, mu) pairs does not pin down lambda*: at low slip
the curves of the exploration path nearly coincide. For a prior that is uniform
in lambda* over the path curves of a training range, and the dataset's own noise
model (Gaussian noise of std ``noise_mu`` on mu and ``noise_slip`` on lambda, the
latter carried to mu through the curve's slope), the posterior mean of lambda*
given the window is the estimator with the least mean squared error (the MMSE
estimator). Its RMSE on the windows of a reference road is therefore a floor
under what the MLP, trained on that range, can reach there: an approximate one,
since the prior is a grid of ``--curves`` curves and the slip noise is
linearized. Prints the floor overall and by window slip for dry, wet and snow.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ebrake_common.friction import Burckhardt
from ebrake_estimator.curve_family import curve_with_optimal_slip
from ebrake_estimator.dataset import DATASET_CONFIGS, WindowSet, road_windows

SLIP_BINS = ((0.0, 0.01), (0.01, 0.02), (0.02, 0.04), (0.04, 0.08), (0.08, 1.01))
"""Window-slip bins of the printout, the evaluation's bins below 0.08."""
SLOPE_STEP = 1e-6
"""Slip step of the central difference for d mu / d lambda, 1."""


def posterior_mean(
    windows: WindowSet, stars: np.ndarray, curves: list[Burckhardt], noise_mu: float, noise_slip: float
) -> np.ndarray:
    """MMSE estimate of lambda* for each window under a uniform prior on the given curves.

    Parameters
    ----------
    windows : WindowSet
        Windows to estimate, (N, 2 n) interleaved pairs.
    stars : np.ndarray
        (M,) lambda* of each prior curve, 1.
    curves : list of Burckhardt
        The M prior curves.
    noise_mu, noise_slip : float
        Standard deviations of the noise on mu and on lambda, 1 (> 0 in total for every pair).

    Returns
    -------
    np.ndarray
        (N,) posterior mean of lambda*, 1.
    """
    lam = windows.x[:, 0::2].astype(np.float64)
    mu = windows.x[:, 1::2].astype(np.float64)
    log_likelihood = np.empty((len(windows), len(curves)))
    for j, curve in enumerate(curves):
        slope = (curve.mu(lam + SLOPE_STEP) - curve.mu(lam - SLOPE_STEP)) / (2.0 * SLOPE_STEP)
        variance = noise_mu**2 + (slope * noise_slip) ** 2
        residual = mu - curve.mu(lam)
        log_likelihood[:, j] = -0.5 * (residual**2 / variance + np.log(variance)).sum(axis=1)
    # Subtracting each row's maximum keeps exp() in range; the posterior is unchanged.
    log_likelihood -= log_likelihood.max(axis=1, keepdims=True)
    weights = np.exp(log_likelihood)
    return (weights @ stars) / weights.sum(axis=1)


def bound(low: float, high: float, road: str, curves: int, stride: int, dataset: str) -> dict[str, float]:
    """RMSE of the posterior mean on ``road``'s windows, overall and per SLIP_BINS label."""
    config = DATASET_CONFIGS[dataset]
    stars = np.linspace(low, high, curves)
    prior = [curve_with_optimal_slip(float(s)) for s in stars]
    windows = road_windows(road, config).every(stride)
    error = posterior_mean(windows, stars, prior, config.noise_mu, config.noise_slip) - windows.target
    figures = {"all": float(np.sqrt(np.mean(error**2)))}
    for lo, hi in SLIP_BINS:
        inside = (windows.slip >= lo) & (windows.slip < hi)
        figures[f"[{lo:g}, {min(hi, 1.0):g})"] = float(np.sqrt(np.mean(error[inside] ** 2)))
    return figures


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", choices=sorted(DATASET_CONFIGS), default="braking", help="window sampler")
    parser.add_argument("--ranges", nargs="*", default=None, help="lambda* ranges low:high (default: the dataset's)")
    parser.add_argument("--curves", type=int, default=300, help="prior curves per range")
    parser.add_argument("--stride", type=int, default=10, help="use every stride-th road window")
    args = parser.parse_args(argv)
    config = DATASET_CONFIGS[args.dataset]
    ranges = [(config.lam_star_min, config.lam_star_max)]
    if args.ranges:
        try:
            ranges = [tuple(float(v) for v in text.split(":")) for text in args.ranges]
        except ValueError:
            parser.error("--ranges entries must be low:high, e.g. 0.05:0.17")
    print(f"MMSE floor of lambda* RMSE, {args.dataset} windows (every {args.stride}th), {args.curves} prior curves")
    for low, high in ranges:
        for road in ("dry", "wet", "snow"):
            figures = bound(low, high, road, args.curves, args.stride, args.dataset)
            cells = "  ".join(f"{name} {value:.4f}" for name, value in figures.items())
            print(f"  range {low:.3f}-{high:.3f}  {road:4s}  {cells}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
