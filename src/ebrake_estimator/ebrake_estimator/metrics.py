"""Accuracy and uncertainty-quality metrics for optimal-slip estimates."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from scipy import special, stats

LOW_SLIP = 0.08
"""Window slip below which the paper reports larger uncertainty (section IV-A), dimensionless."""


def rmse(estimate: ArrayLike, truth: ArrayLike) -> float:
    """Root mean square error, in the units of the inputs (NaN for no samples)."""
    e = np.asarray(estimate, dtype=float) - np.asarray(truth, dtype=float)
    return float(np.sqrt(np.mean(e**2))) if e.size else float("nan")


def gaussian_nll(mean: ArrayLike, std: ArrayLike, truth: ArrayLike) -> float:
    """Mean negative log-likelihood of ``truth`` under N(mean, std^2), nats per sample.

    Slip is dimensionless, so the value is comparable across runs but shifts with
    the unit (a density in 1/slip): lower is better, negative is normal here.
    """
    m, s, t = (np.asarray(v, dtype=float) for v in (mean, std, truth))
    return float(np.mean(0.5 * np.log(2.0 * math.pi * s**2) + 0.5 * ((t - m) / s) ** 2))


def z_score(level: float) -> float:
    """Half-width in standard deviations of the central Gaussian interval with probability ``level``."""
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    return float(math.sqrt(2.0) * special.erfinv(level))


def coverage(mean: ArrayLike, std: ArrayLike, truth: ArrayLike, level: float = 0.95) -> float:
    """Fraction of ``truth`` inside the central Gaussian interval mean +- z(level) std."""
    m, s, t = (np.asarray(v, dtype=float) for v in (mean, std, truth))
    return float(np.mean(np.abs(t - m) <= z_score(level) * s))


RELIABILITY_LEVELS = tuple(round(0.05 * k, 2) for k in range(1, 20))
"""Nominal probabilities of the reliability diagram: 0.05, 0.10, ..., 0.95."""


def reliability(
    mean: ArrayLike, std: ArrayLike, truth: ArrayLike, levels: ArrayLike = RELIABILITY_LEVELS
) -> tuple[np.ndarray, np.ndarray]:
    """Nominal vs observed coverage of central intervals (the reliability diagram's points)."""
    nominal = np.asarray(levels, dtype=float)
    observed = np.array([coverage(mean, std, truth, float(level)) for level in nominal])
    return nominal, observed


def spearman(a: ArrayLike, b: ArrayLike) -> float:
    """Spearman rank correlation of ``a`` and ``b`` (NaN when either is constant)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.size < 2 or np.ptp(a) == 0.0 or np.ptp(b) == 0.0:
        return float("nan")
    return float(stats.spearmanr(a, b).statistic)


def summarize(
    estimate: ArrayLike, truth: ArrayLike, slip: ArrayLike, std: ArrayLike | None = None, level: float = 0.95
) -> dict[str, dict[str, float]]:
    """Metrics overall and split by window slip (below / at or above :data:`LOW_SLIP`).

    Parameters
    ----------
    estimate, truth : array_like
        Estimated and true optimal slip, dimensionless, shape (N,).
    slip : array_like
        Mean slip of each window, dimensionless, shape (N,).
    std : array_like, optional
        Predictive standard deviation, dimensionless; adds NLL, coverage, the
        Spearman correlation of std with |error| and the mean std.
    level : float
        Nominal probability of the coverage interval.

    Returns
    -------
    dict
        ``{"all" | "low_slip" | "high_slip": {"n", "rmse", ["nll", "coverage", "spearman", "mean_std"]}}``
        plus ``"std_ratio_low_high"`` (mean std at low over high slip) when ``std`` is given.
    """
    est, tru, slp = (np.asarray(v, dtype=float) for v in (estimate, truth, slip))
    sd = None if std is None else np.asarray(std, dtype=float)
    out: dict[str, dict[str, float]] = {}
    for name, mask in (("all", np.ones(est.shape, bool)), ("low_slip", slp < LOW_SLIP), ("high_slip", slp >= LOW_SLIP)):
        row = {"n": float(mask.sum()), "rmse": rmse(est[mask], tru[mask])}
        if sd is not None and mask.any():
            row["nll"] = gaussian_nll(est[mask], sd[mask], tru[mask])
            row["coverage"] = coverage(est[mask], sd[mask], tru[mask], level)
            row["spearman"] = spearman(sd[mask], np.abs(est[mask] - tru[mask]))
            row["mean_std"] = float(np.mean(sd[mask]))
        out[name] = row
    if sd is not None:
        low, high = out["low_slip"].get("mean_std", math.nan), out["high_slip"].get("mean_std", math.nan)
        out["std_ratio_low_high"] = {"value": low / high if high > 0 else math.nan}
    return out
