"""Predictive uncertainty of the MLP (eqs. 11-12): MC dropout, observation noise Sigma, recalibration.

:class:`Calibration` is on the estimator node's runtime path, which must not load torch or scipy; the
fits and the plain-torch MC-dropout reference import them when called.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    import torch

    from ebrake_estimator.model import SlipMLP

SIGMA_FLOOR = 1e-8
"""Smallest observation-noise variance Sigma accepted, slip^2 (a std of 1e-4 in slip)."""


SLIP_BAND_EDGES = (0.01, 0.02, 0.04, 0.08, 0.15, 0.3)
"""Inner edges of the window-slip bands of :func:`conformal_bands` (the evaluation report's bins)."""


def checked_bands(
    owner: str, slip_edges: tuple[float, ...], band_scales: tuple[float, ...]
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Window-slip band edges and variance scales as float tuples, or ValueError naming ``owner``'s field.

    Edges strictly increasing in (0, 1); scales empty or len(edges) + 1 finite values > 0.
    """
    edges, scales = tuple(float(e) for e in slip_edges), tuple(float(b) for b in band_scales)
    if any(not 0.0 < e < 1.0 for e in edges) or any(b <= a for a, b in zip(edges[:-1], edges[1:], strict=True)):
        raise ValueError(f"{owner}.slip_edges must be strictly increasing in (0, 1), got {edges!r}")
    if scales and len(scales) != len(edges) + 1:
        raise ValueError(
            f"{owner}.band_scales must be empty or hold len(slip_edges) + 1 = {len(edges) + 1} values, "
            f"got {len(scales)}"
        )
    if any(not math.isfinite(b) or b <= 0.0 for b in scales):
        raise ValueError(f"{owner}.band_scales must be finite numbers > 0, got {scales!r}")
    return edges, scales


def band_scale(slip_edges: tuple[float, ...], band_scales: tuple[float, ...], slip: ArrayLike) -> np.ndarray:
    """Variance multiplier of each window slip in ``slip`` (dimensionless): its band's scale, 1 without bands."""
    s = np.asarray(slip, dtype=float)
    if not band_scales:
        return np.ones(s.shape)
    return np.asarray(band_scales)[np.searchsorted(slip_edges, s, side="right")]


@dataclass(frozen=True)
class Calibration:
    """Predictive variance = band scale x (``mc_scale`` x MC-dropout variance + ``sigma_obs``) (eq. 12 with scales).

    Parameters
    ----------
    sigma_obs : float
        Observation-noise variance Sigma, slip^2 (dimensionless), >= SIGMA_FLOOR.
    mc_scale : float
        Multiplier on the MC-dropout variance, dimensionless, >= 0 (1 is eq. 12 as printed).
    method : str
        How the values were obtained (``residual``, ``max_likelihood``,
        ``max_likelihood+conformal`` or ``...+bands``), for the record.
    slip_edges : tuple of float
        Inner edges of the window-slip bands, strictly increasing in (0, 1); the
        window slip is the mean slip of the window's pairs. Empty: one band.
    band_scales : tuple of float
        Variance multiplier of each band (len(slip_edges) + 1 values, finite,
        > 0), or empty for none. Band i holds slips in [edge[i-1], edge[i]).
    """

    sigma_obs: float
    mc_scale: float = 1.0
    method: str = "residual"
    slip_edges: tuple[float, ...] = ()
    band_scales: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if not math.isfinite(self.sigma_obs) or self.sigma_obs < SIGMA_FLOOR:
            raise ValueError(f"Calibration.sigma_obs must be a finite number >= {SIGMA_FLOOR}, got {self.sigma_obs!r}")
        if not math.isfinite(self.mc_scale) or self.mc_scale < 0.0:
            raise ValueError(f"Calibration.mc_scale must be a finite number >= 0, got {self.mc_scale!r}")
        # Stored artifacts hand back lists; keep the dataclass hashable and immutable.
        edges, scales = checked_bands("Calibration", self.slip_edges, self.band_scales)
        object.__setattr__(self, "slip_edges", edges)
        object.__setattr__(self, "band_scales", scales)

    def band_scale(self, slip: ArrayLike) -> np.ndarray:
        """Variance multiplier for windows of mean slip ``slip`` (dimensionless): 1 without bands."""
        return band_scale(self.slip_edges, self.band_scales, slip)

    def variance(self, mc_variance: ArrayLike, slip: ArrayLike | None = None) -> np.ndarray:
        """Predictive variance, slip^2, for the MC-dropout variance ``mc_variance`` (slip^2).

        ``slip`` (the windows' mean slip) is required when the calibration has bands.
        """
        base = self.mc_scale * np.asarray(mc_variance, dtype=float) + self.sigma_obs
        if not self.band_scales:
            return base
        if slip is None:
            raise ValueError("this calibration has slip bands: pass the windows' mean slip")
        return self.band_scale(slip) * base

    def std(self, mc_variance: ArrayLike, slip: ArrayLike | None = None) -> np.ndarray:
        """Predictive standard deviation, slip (dimensionless); ``slip`` as for :meth:`variance`."""
        return np.sqrt(self.variance(mc_variance, slip))


def mc_dropout(
    model: SlipMLP, x: np.ndarray | torch.Tensor, samples: int = 500, batch_size: int = 512, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """MC-dropout mean (eq. 11) and variance (eq. 12 without Sigma) over ``samples`` stochastic passes.

    Plain-torch reference implementation: the first Linear+ReLU precedes any
    dropout, so it runs once per window; the rest of the body and the head run
    ``samples`` times with dropout active.

    Parameters
    ----------
    model : SlipMLP
        Trained network (its mode is restored afterwards).
    x : array (N, 2 n)
        Raw windows, interleaved pairs.
    samples : int
        Number S of stochastic passes, >= 2.
    batch_size : int
        Windows per chunk; memory grows as batch_size x samples x hidden.
    seed : int
        Seed of the dropout masks (a private generator; global RNG state is restored).

    Returns
    -------
    mean, variance : np.ndarray
        float64 (N,), slip and slip^2.
    """
    import torch

    if samples < 2:
        raise ValueError(f"samples must be >= 2, got {samples}")
    was_training = model.training
    if model.config.sort_pairs:
        from ebrake_estimator.mlp_weights import sorted_pairs

        x = sorted_pairs(np.asarray(x))
    xt = torch.as_tensor(x, dtype=torch.float32)
    means, variances = [], []
    with torch.no_grad(), torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        model.train()
        for i in range(0, xt.shape[0], batch_size):
            z = (xt[i : i + batch_size] - model.input_mean) / model.input_std
            first = model.body[1](model.body[0](z))
            repeated = first.unsqueeze(0).expand(samples, *first.shape)
            out = model.head(model.body[2:](repeated)).squeeze(-1).double()
            means.append(out.mean(dim=0))
            variances.append(out.var(dim=0, unbiased=False))
    model.train(was_training)
    return torch.cat(means).numpy(), torch.cat(variances).numpy()


def residual_sigma(
    mean: ArrayLike, mc_variance: ArrayLike, truth: ArrayLike, floor: float = SIGMA_FLOOR
) -> Calibration:
    """Sigma as the residual variance not explained by MC dropout: mean(e^2) - mean(var_mc), floored.

    This is the moment estimate that makes the mean predictive variance of eq. (12)
    equal the mean squared error on the data it is fitted on (validation).
    """
    m, v, t = (np.asarray(a, dtype=float) for a in (mean, mc_variance, truth))
    return Calibration(sigma_obs=max(float(np.mean((t - m) ** 2) - np.mean(v)), floor), mc_scale=1.0, method="residual")


def fit_max_likelihood(
    mean: ArrayLike, mc_variance: ArrayLike, truth: ArrayLike, floor: float = SIGMA_FLOOR
) -> Calibration:
    """Sigma and the MC-variance scale that maximize the Gaussian likelihood of ``truth``.

    Fitted on validation data; the variance model s var_mc + Sigma keeps the
    input dependence of MC dropout while letting the data set how much of the
    error it explains (s) and how much is input-independent (Sigma).
    """
    from scipy import optimize

    m, v, t = (np.asarray(a, dtype=float) for a in (mean, mc_variance, truth))
    e2 = (t - m) ** 2
    start = residual_sigma(m, v, t, floor)

    def nll(params: np.ndarray) -> float:
        var = np.exp(params[0]) * v + floor + np.exp(params[1])
        return float(np.mean(np.log(var) + e2 / var))

    result = optimize.minimize(
        nll,
        x0=np.log([1.0, start.sigma_obs]),
        method="Nelder-Mead",
        options={"xatol": 1e-6, "fatol": 1e-10, "maxiter": 2000},
    )
    scale, sigma = float(np.exp(result.x[0])), floor + float(np.exp(result.x[1]))
    return Calibration(sigma_obs=sigma, mc_scale=scale, method="max_likelihood")


def conformal_rescale(
    calibration: Calibration, mean: ArrayLike, mc_variance: ArrayLike, truth: ArrayLike, level: float = 0.95
) -> Calibration:
    """Scale a calibration's whole variance so that ``level`` of ``truth`` falls inside its Gaussian interval.

    Split-conformal recalibration of the normalized error |e| / sigma: the
    factor is the finite-sample ``level`` quantile of that score over z(level),
    which keeps the variance shape (MC part vs Sigma) of ``calibration`` and,
    for windows exchangeable with the ones it is fitted on, gives at least
    ``level`` marginal coverage. Needed because the errors are heavier-tailed
    than Gaussian (large at low slip), so the maximum-likelihood variance alone
    under-covers.
    """
    from ebrake_estimator.metrics import z_score

    m, t = np.asarray(mean, dtype=float), np.asarray(truth, dtype=float)
    score = np.abs(t - m) / calibration.std(mc_variance)
    n = score.size
    rank = min(math.ceil((n + 1) * level), n)
    factor = (float(np.partition(score, rank - 1)[rank - 1]) / z_score(level)) ** 2
    return Calibration(
        sigma_obs=max(factor * calibration.sigma_obs, SIGMA_FLOOR),
        mc_scale=factor * calibration.mc_scale,
        method=f"{calibration.method}+conformal",
    )


def conformal_bands(
    calibration: Calibration,
    mean: ArrayLike,
    mc_variance: ArrayLike,
    truth: ArrayLike,
    slip: ArrayLike,
    edges: tuple[float, ...] = SLIP_BAND_EDGES,
    level: float = 0.95,
) -> Calibration:
    """Group-wise split-conformal scales: ``level`` coverage within each window-slip band, not only overall.

    The score |e| / sigma of ``calibration`` (bands ignored) gets its
    finite-sample ``level`` quantile within each band of window slip; the band's
    variance multiplier is (quantile / z(level))^2. For windows exchangeable with
    those it is fitted on (validation), each band then covers at least
    ``level``, and so does the whole set. Needed because a window's ambiguity
    grows as its slip falls (many curves fit a low-slip window) while MC
    dropout measures the network's uncertainty, not the data's: one global
    scale over-covers at high slip and under-covers at low slip.

    Raises
    ------
    ValueError
        When a band holds too few windows for the quantile (fewer than
        level / (1 - level), 19 at 0.95); the message names the band.
    """
    from ebrake_estimator.metrics import z_score

    base = Calibration(calibration.sigma_obs, calibration.mc_scale, calibration.method)
    m, t, s = (np.asarray(a, dtype=float) for a in (mean, truth, slip))
    score = np.abs(t - m) / base.std(mc_variance)
    band = np.searchsorted(edges, s, side="right")
    bounds = (0.0, *edges, math.inf)
    scales = []
    for i in range(len(edges) + 1):
        in_band = score[band == i]
        n = in_band.size
        rank = math.ceil((n + 1) * level)
        if rank > n:
            raise ValueError(
                f"window-slip band [{bounds[i]}, {bounds[i + 1]}) holds {n} windows, too few for a "
                f"{level} quantile (needs {math.ceil(level / (1.0 - level))})"
            )
        scales.append((float(np.partition(in_band, rank - 1)[rank - 1]) / z_score(level)) ** 2)
    return Calibration(
        sigma_obs=base.sigma_obs,
        mc_scale=base.mc_scale,
        method=f"{calibration.method}+bands",
        slip_edges=tuple(edges),
        band_scales=tuple(scales),
    )
