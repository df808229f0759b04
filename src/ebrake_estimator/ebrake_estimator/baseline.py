"""Model-based baseline for lambda*: least squares on the linear-in-parameters friction curve of de Castro et al.

The Burckhardt curve is approximated as mu(lambda) ~ theta . phi(lambda) with
the fixed regressor phi = [1, lambda, exp(-4.99 lambda), exp(-18.43 lambda),
exp(-65.62 lambda)] (the authors' benchmark), so the parameters enter
linearly and the fit is least squares. lambda* is the argmax of the fitted
curve over the slip range the data covered: outside it the fit is
extrapolation (fitted on [0, 0.3] the dry curve's fit rises again towards
lambda = 1), and inside it the fitted curve can only peak where the true
curve is within twice the fit error of its peak.

Here: :func:`baseline_estimate_window` / :func:`baseline_estimate_windows`, a
batch least-squares fit on each window the MLP sees, for side-by-side figures.
The recursive least squares with forgetting on the same regressor (the
authors' benchmark) is ``ebrake_estimator.rls``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ebrake_estimator.mc_dropout import McEstimate

EXPONENTS = (4.99, 18.43, 65.62)
"""Decay rates of the exponential regressors, dimensionless (de Castro et al.)."""

N_PARAMS = 2 + len(EXPONENTS)


def regressor(slip: ArrayLike) -> np.ndarray:
    """phi(lambda) = [1, lambda, exp(-4.99 lambda), exp(-18.43 lambda), exp(-65.62 lambda)], shape (..., 5)."""
    lam = np.asarray(slip, dtype=float)
    return np.stack([np.ones_like(lam), lam, *(np.exp(-rate * lam) for rate in EXPONENTS)], axis=-1)


def argmax_on_range(theta: ArrayLike, low: ArrayLike, high: ArrayLike, grid_points: int = 201) -> np.ndarray:
    """Slip maximizing theta . phi(lambda) over [low, high], per row.

    A uniform grid of ``grid_points`` over each range, refined by the parabola
    through the best grid point and its neighbours (an interior maximum is
    then located to far better than the grid step).

    Parameters
    ----------
    theta : array_like, shape (B, 5) or (5,)
        Curve parameters.
    low, high : array_like, shape (B,) or scalar
        Slip range per row, dimensionless, low <= high.
    grid_points : int
        Grid size, >= 3.

    Returns
    -------
    np.ndarray, shape (B,) or scalar
        Optimal slip of each fitted curve.
    """
    if grid_points < 3:
        raise ValueError(f"grid_points must be >= 3, got {grid_points}")
    th = np.atleast_2d(np.asarray(theta, dtype=float))
    lo = np.broadcast_to(np.asarray(low, dtype=float), th.shape[:1])
    hi = np.broadcast_to(np.asarray(high, dtype=float), th.shape[:1])
    step = (hi - lo) / (grid_points - 1)
    grid = lo[:, None] + step[:, None] * np.arange(grid_points)
    values = np.einsum("bgk,bk->bg", regressor(grid), th)
    best = np.argmax(values, axis=1)
    rows = np.arange(th.shape[0])
    inner = np.clip(best, 1, grid_points - 2)
    left, mid, right = (values[rows, inner + d] for d in (-1, 0, 1))
    curvature = left - 2.0 * mid + right
    interior = (best == inner) & (curvature < 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        offset = np.where(interior, 0.5 * (left - right) / curvature, 0.0)
    result = grid[rows, best] + offset * step
    return result if np.ndim(theta) == 2 else result[0]


def baseline_estimate_windows(windows: ArrayLike, grid_points: int = 201) -> np.ndarray:
    """Least-squares lambda* of many windows, each fitted on its own pairs.

    Parameters
    ----------
    windows : array_like, shape (B, 2 n)
        Interleaved pairs [lambda_1, mu_1, ...] (the MLP's input layout), n >= 1.
    grid_points : int
        Grid size of the argmax, >= 3.

    Returns
    -------
    np.ndarray, shape (B,)
        Optimal slip per window, dimensionless; NaN for a window with a
        non-finite entry. With fewer than 5 distinct slips the fit is the
        minimum-norm least-squares solution.
    """
    w = np.asarray(windows, dtype=float)
    if w.ndim != 2 or w.shape[1] < 2 or w.shape[1] % 2:
        raise ValueError(f"windows must have shape (B, 2 n), got {w.shape}")
    slip, mu = w[:, 0::2], w[:, 1::2]
    finite = np.all(np.isfinite(w), axis=1)
    result = np.full(w.shape[0], np.nan)
    if not np.any(finite):
        return result
    slip, mu = slip[finite], mu[finite]
    # Batched SVD pseudo-inverse: stable for the nearly collinear exponential columns.
    theta = np.einsum("bkn,bn->bk", np.linalg.pinv(regressor(slip)), mu)
    result[finite] = argmax_on_range(theta, slip.min(axis=1), slip.max(axis=1), grid_points)
    return result


def baseline_estimate_window(window: ArrayLike, grid_points: int = 201) -> float:
    """Least-squares lambda* of one window (2 n,) of interleaved pairs; see :func:`baseline_estimate_windows`."""
    w = np.asarray(window, dtype=float)
    if w.ndim != 1:
        raise ValueError(f"window must have shape (2 n,), got {w.shape}")
    return float(baseline_estimate_windows(w[None, :], grid_points)[0])


@dataclass(frozen=True)
class BaselinePredictorConfig:
    """What the estimator pipeline reads of a predictor's configuration.

    Parameters
    ----------
    samples : int
        Reported sample count (the baseline draws none; kept so S is the same field for both kinds).
    """

    samples: int


class BaselinePredictor:
    """The window least-squares baseline behind the MC-dropout predictor's interface.

    The baseline has no uncertainty model: its sigma is reported as 0, so consumers must not
    read confidence into it (the estimator node says so at startup).

    Parameters
    ----------
    window : int
        Pairs n per window, >= 1.
    samples : int
        Value reported as the sample count, >= 1.
    """

    def __init__(self, window: int = 15, samples: int = 500) -> None:
        if window < 1 or samples < 1:
            raise ValueError(f"BaselinePredictor.window and .samples must be >= 1, got {window}, {samples}")
        self.inputs = 2 * window
        self.config = BaselinePredictorConfig(samples)

    def reseed(self, seed: int) -> None:
        """No randomness: nothing to reseed (the pipeline calls it for every predictor)."""

    def predict(self, window: ArrayLike) -> McEstimate:
        """Least-squares lambda* of ``window``, with sigma = 0."""
        w = np.asarray(window, dtype=float)
        return McEstimate(
            mean=baseline_estimate_window(w), sigma=0.0, mc_variance=0.0, window_slip=float(np.mean(w[0::2]))
        )
