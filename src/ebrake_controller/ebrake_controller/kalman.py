"""Random-walk Kalman filter on a stream of optimal-slip estimates, with a jump reset.

State lambda*_k = lambda*_{k-1} + w_k, w ~ N(0, q) (the surface may drift); measurement
z_k = lambda^_k + v_k with v ~ N(0, r_k), r_k = sigma_k^2 the estimator's own predictive
variance. Per estimate:

    P- = P + q,   S = P- + r,   K = P- / S,   x = x + K (z - x),   P = (1 - K) P-.

A surface change is a jump, which a random walk of small q would follow only over many
ticks. When the innovation is improbable under the model, (z - x)^2 > g^2 S, the filter
restarts at the measurement (x = z, P = r): the jump is accepted at once instead of being
smoothed away. Rationale and the choice of r = sigma^2 (not the cube): docs/controller.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass
class RandomWalkKalman:
    """One wheel's filter; ``update`` takes each new estimate.

    Parameters
    ----------
    process_variance : float
        q, variance of the random-walk step per update, 1, > 0.
    reset_sigmas : float
        g of the jump gate, in innovation standard deviations, > 0 (inf: never reset).
    """

    process_variance: float
    reset_sigmas: float
    mean: float = field(default=math.nan, init=False)
    """Filtered lambda*, 1 (NaN before the first update)."""
    variance: float = field(default=math.nan, init=False)
    """Its variance P, 1."""

    def reset(self) -> None:
        """Forget the state: the next update starts from its measurement."""
        self.mean = self.variance = math.nan

    def update(self, measurement: float, variance: float) -> float:
        """Filtered lambda* after ``measurement`` of ``variance`` (finite, >= 0; the caller checks)."""
        if not math.isfinite(self.mean):
            self.mean, self.variance = measurement, variance
            return self.mean
        predicted = self.variance + self.process_variance
        total = predicted + variance
        innovation = measurement - self.mean
        if innovation * innovation > self.reset_sigmas * self.reset_sigmas * total:
            self.mean, self.variance = measurement, variance
            return self.mean
        gain = predicted / total
        self.mean += gain * innovation
        self.variance = (1.0 - gain) * predicted
        return self.mean
