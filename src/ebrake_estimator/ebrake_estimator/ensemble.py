"""A deep ensemble of MC-dropout networks: mean and sigma over all passes, and the out-of-distribution score.

K members (networks trained from different seeds) each run S / K MC-dropout passes with their
own mask stream. The estimate is the mean of all S passes and its MC variance the variance of
all S passes (by the law of total variance: the mean within-member variance plus the
between-member variance of the members' means), so with K = 1 it is the paper's MC dropout
exactly. The calibration (``calibration.Calibration``) and the out-of-distribution score
(``ood.OodModel``) apply on top.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from ebrake_estimator.calibration import Calibration
from ebrake_estimator.mc_dropout import McBatchEstimate, McDropoutConfig, McDropoutPredictor, McEstimate
from ebrake_estimator.mlp_weights import MlpWeights
from ebrake_estimator.ood import OodModel


class EnsemblePredictor:
    """MC dropout over K member networks, with a calibrated sigma and an out-of-distribution score.

    Parameters
    ----------
    members : sequence of MlpWeights
        The member networks, K >= 1, all with the same input width.
    calibration : Calibration
        Turns the MC variance of all passes into the predictive variance.
    samples : int
        Total passes S, a multiple of K (S / K per member).
    seed : int
        Seed of the mask streams, >= 0 (member k uses seed K + k; with K = 1 the seed itself).
    ood : OodModel, optional
        Out-of-distribution score; without it the score is 0.
    """

    def __init__(
        self,
        members: Sequence[MlpWeights],
        calibration: Calibration,
        samples: int = 500,
        seed: int = 0,
        ood: OodModel | None = None,
    ) -> None:
        k = len(members)
        if k < 1:
            raise ValueError("EnsemblePredictor needs at least one member")
        if samples < k or samples % k:
            raise ValueError(f"samples must be a positive multiple of the {k} members, got {samples}")
        if len({m.inputs for m in members}) != 1:
            raise ValueError(f"members must share one input width, got {[m.inputs for m in members]}")
        self._calibration = calibration
        self._ood = ood
        self._config = McDropoutConfig(
            samples=samples,
            seed=seed,
            observation_variance=calibration.sigma_obs,
            variance_scale=calibration.mc_scale,
            slip_edges=calibration.slip_edges,
            band_scales=calibration.band_scales,
        )
        self._members = [McDropoutPredictor(m, McDropoutConfig(samples=samples // k)) for m in members]
        self.reseed(seed)

    @property
    def config(self) -> McDropoutConfig:
        """Total passes, seed and the calibration's variance terms."""
        return self._config

    @property
    def inputs(self) -> int:
        """Window length 2 n the predictor takes."""
        return self._members[0].inputs

    @property
    def members(self) -> int:
        """Number K of member networks."""
        return len(self._members)

    def reseed(self, seed: int) -> None:
        """Restart every member's mask stream from ``seed`` (>= 0)."""
        if seed < 0:
            raise ValueError(f"seed must be >= 0, got {seed}")
        k = len(self._members)
        for i, member in enumerate(self._members):
            member.reseed(seed * k + i if k > 1 else seed)

    def _combine(
        self, means: np.ndarray, variances: np.ndarray, window: np.ndarray, window_slip: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        mean = means.mean(axis=1)
        mc_variance = (variances + (means - mean[:, None]) ** 2).mean(axis=1)
        sigma = self._calibration.std(mc_variance, window_slip)
        ood = self._ood.score(window, means, window_slip) if self._ood is not None else np.zeros(mean.shape)
        return mean, sigma, mc_variance, ood

    def predict(self, window: ArrayLike) -> McEstimate:
        """Estimate for one raw interleaved window (2 n,); ValueError for another shape or a non-finite value."""
        parts = [member.predict(window) for member in self._members]
        means = np.array([[p.mean for p in parts]])
        variances = np.array([[p.mc_variance for p in parts]])
        slip = np.array([parts[0].window_slip])
        x = np.asarray(window, dtype=np.float64)[None, :]
        mean, sigma, mc_variance, ood = self._combine(means, variances, x, slip)
        return McEstimate(
            mean=float(mean[0]),
            sigma=float(sigma[0]),
            mc_variance=float(mc_variance[0]),
            window_slip=float(slip[0]),
            ood_score=float(ood[0]),
        )

    def predict_batch(self, windows: ArrayLike) -> McBatchEstimate:
        """Estimates for raw interleaved windows (B, 2 n), S fresh passes each (members in turn, each in row order)."""
        parts = [member.predict_batch(windows) for member in self._members]
        means = np.stack([p.mean for p in parts], axis=1)
        variances = np.stack([p.mc_variance for p in parts], axis=1)
        slip = parts[0].window_slip
        mean, sigma, mc_variance, ood = self._combine(means, variances, np.asarray(windows, np.float64), slip)
        return McBatchEstimate(
            mean=mean,
            sigma=sigma,
            mc_variance=mc_variance,
            window_slip=slip,
            ood_score=ood,
        )

    def member_means(self, windows: ArrayLike) -> np.ndarray:
        """Each member's MC-dropout mean (B, K) for raw windows (B, 2 n) (for fitting the disagreement term)."""
        return np.stack([member.predict_batch(windows).mean for member in self._members], axis=1)
