"""Predictive uncertainty of the MLP (eqs. 11-12): MC dropout, observation noise Sigma, recalibration."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from numpy.typing import ArrayLike
from scipy import optimize

from ebrake_estimator.metrics import z_score
from ebrake_estimator.model import SlipMLP

SIGMA_FLOOR = 1e-8
"""Smallest observation-noise variance Sigma accepted, slip^2 (a std of 1e-4 in slip)."""


@dataclass(frozen=True)
class Calibration:
    """Predictive variance = ``mc_scale`` x (MC-dropout variance) + ``sigma_obs`` (eq. 12 with a scale).

    Parameters
    ----------
    sigma_obs : float
        Observation-noise variance Sigma, slip^2 (dimensionless), >= SIGMA_FLOOR.
    mc_scale : float
        Multiplier on the MC-dropout variance, dimensionless, >= 0 (1 is eq. 12 as printed).
    method : str
        How the values were obtained (``residual``, ``max_likelihood`` or
        ``max_likelihood+conformal``), for the record.
    """

    sigma_obs: float
    mc_scale: float = 1.0
    method: str = "residual"

    def __post_init__(self) -> None:
        if not math.isfinite(self.sigma_obs) or self.sigma_obs < SIGMA_FLOOR:
            raise ValueError(f"Calibration.sigma_obs must be a finite number >= {SIGMA_FLOOR}, got {self.sigma_obs!r}")
        if not math.isfinite(self.mc_scale) or self.mc_scale < 0.0:
            raise ValueError(f"Calibration.mc_scale must be a finite number >= 0, got {self.mc_scale!r}")

    def variance(self, mc_variance: ArrayLike) -> np.ndarray:
        """Predictive variance, slip^2, for the MC-dropout variance ``mc_variance`` (slip^2)."""
        return self.mc_scale * np.asarray(mc_variance, dtype=float) + self.sigma_obs

    def std(self, mc_variance: ArrayLike) -> np.ndarray:
        """Predictive standard deviation, slip (dimensionless)."""
        return np.sqrt(self.variance(mc_variance))


@torch.no_grad()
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
    if samples < 2:
        raise ValueError(f"samples must be >= 2, got {samples}")
    was_training = model.training
    xt = torch.as_tensor(x, dtype=torch.float32)
    means, variances = [], []
    with torch.random.fork_rng(devices=[]):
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
