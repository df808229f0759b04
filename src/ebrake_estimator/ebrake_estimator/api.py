"""Python API of the optimal-slip estimator, without ROS: load the committed estimator, predict for windows.

    from ebrake_estimator.api import load_estimator

    estimator = load_estimator()                  # the committed artifact, S = 500
    out = estimator.predict(windows)              # windows: (B, n, 2) of (slip, friction), or (B, 2 n)
    out.mean, out.sigma, out.ood_score, out.out_of_distribution

Each call draws fresh dropout masks from the estimator's seeded stream, so a run of calls is a
function of the seed; ``reset(seed)`` restarts it. Neither torch nor scipy is imported.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from ebrake_estimator.ensemble import EnsemblePredictor
from ebrake_estimator.estimate import OOD_FLAG
from ebrake_estimator.estimator_artifact import DEFAULT_ESTIMATOR, EstimatorArtifact, load_estimator_artifact

SLIP_RANGE = (-0.01, 1.01)
"""Accepted slip of a pair, dimensionless: [0, 1] with a margin for measurement noise."""
FRICTION_RANGE = (-0.05, 2.0)
"""Accepted friction of a pair, dimensionless: [0, 2] with a margin for measurement noise near zero slip."""


@dataclass(frozen=True)
class Prediction:
    """Estimates for B windows, arrays of shape (B,).

    Attributes
    ----------
    mean : np.ndarray
        Optimal slip lambda*, dimensionless.
    sigma : np.ndarray
        Calibrated predictive standard deviation of lambda*, dimensionless.
    ood_score : np.ndarray
        Out-of-distribution score, dimensionless (0 in distribution, flagged when >= 1).
    out_of_distribution : np.ndarray
        bool, ``ood_score >= 1``.
    window_slip : np.ndarray
        Mean slip of each window's pairs, dimensionless.
    """

    mean: np.ndarray
    sigma: np.ndarray
    ood_score: np.ndarray
    out_of_distribution: np.ndarray
    window_slip: np.ndarray


def checked_windows(windows: ArrayLike, window: int) -> np.ndarray:
    """Windows as a float64 (B, 2 n) interleaved array, or ValueError naming the field, the window and the range.

    Parameters
    ----------
    windows : array_like
        (B, n, 2) pairs of (slip, friction), or (B, 2 n) interleaved [slip_1, friction_1, ...].
    window : int
        Pairs per window n.
    """
    x = np.asarray(windows, dtype=np.float64)
    if x.ndim == 3 and x.shape[1:] == (window, 2):
        x = x.reshape(x.shape[0], 2 * window)
    if x.ndim != 2 or x.shape[1] != 2 * window:
        raise ValueError(f"windows must have shape (B, {window}, 2) or (B, {2 * window}), got {x.shape}")
    for name, column, (lo, hi) in (("slip", x[:, 0::2], SLIP_RANGE), ("friction", x[:, 1::2], FRICTION_RANGE)):
        bad = ~(np.isfinite(column) & (column >= lo) & (column <= hi))
        if bad.any():
            row, pair = (int(v) for v in np.argwhere(bad)[0])
            raise ValueError(
                f"windows[{row}] pair {pair} {name} = {column[row, pair]!r} must be a finite number in "
                f"[{lo}, {hi}] ({int(bad.any(axis=1).sum())} windows refused)"
            )
    return x


class Estimator:
    """A loaded estimator: mean, sigma and out-of-distribution score for batches of windows.

    Parameters
    ----------
    artifact : EstimatorArtifact
        The loaded runtime artifact.
    samples : int
        Total MC-dropout passes S per window, a multiple of the number of members.
    seed : int
        Seed of the dropout masks, >= 0.
    """

    def __init__(self, artifact: EstimatorArtifact, samples: int = 500, seed: int = 0) -> None:
        self.artifact = artifact
        self._predictor = EnsemblePredictor(
            artifact.members, artifact.calibration, samples=samples, seed=seed, ood=artifact.ood
        )

    @property
    def window(self) -> int:
        """Pairs n per window."""
        return self.artifact.window

    @property
    def method(self) -> str:
        """``mc_dropout`` or ``ensemble``."""
        return self.artifact.method

    def reset(self, seed: int) -> None:
        """Restart the dropout masks from ``seed`` (>= 0)."""
        self._predictor.reseed(seed)

    def predict(self, windows: ArrayLike) -> Prediction:
        """Estimates for a batch of windows (see :func:`checked_windows` for the layouts and the accepted ranges).

        Raises
        ------
        ValueError
            For another shape, or a NaN, infinite or out-of-range value (nothing is computed then).
        """
        x = checked_windows(windows, self.window)
        est = self._predictor.predict_batch(x)
        score = est.ood_score if est.ood_score is not None else np.zeros(est.mean.shape)
        return Prediction(
            mean=est.mean,
            sigma=est.sigma,
            ood_score=score,
            out_of_distribution=score >= OOD_FLAG,
            window_slip=est.window_slip,
        )


def load_estimator(path: str | Path = DEFAULT_ESTIMATOR, samples: int = 500, seed: int = 0) -> Estimator:
    """Load a runtime artifact (the committed one by default).

    Raises
    ------
    ebrake_estimator.artifact_error.ArtifactError
        Missing, corrupt or incompatible artifact (the message names the path and the reason).
    ValueError
        ``samples`` not a multiple of the artifact's members.
    """
    return Estimator(load_estimator_artifact(path), samples=samples, seed=seed)
