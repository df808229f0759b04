"""What the estimator gives its consumers, free of ROS: the fields of FrictionEstimate they use.

The integer constants equal the ``FrictionEstimate.STATUS_*`` message constants (a test parses
the ``.msg`` file to keep them in step).
"""

from __future__ import annotations

from dataclasses import dataclass

STATUS_WARMING_UP = 0
"""Window not yet full: no estimate."""
STATUS_OK = 1
"""Estimate valid."""
STATUS_DEGRADED = 2
"""Estimate valid but its normalized sigma is above the degraded threshold."""
STATUS_STALE = 3
"""No valid (slip, friction) pair for longer than the stale time."""
STATUS_INVALID = 4
"""The model's output was not a finite slip in (0, 1)."""
OOD_FLAG = 1.0
"""``ood_score`` at and above which an estimate is out of distribution."""
USABLE_STATUSES = frozenset({STATUS_OK, STATUS_DEGRADED})
"""Statuses whose optimal slip may become a set point."""


@dataclass(frozen=True, slots=True)
class SlipEstimate:
    """One wheel's online optimal-slip estimate.

    Attributes
    ----------
    step : int
        Estimator tick (plant step k of the newest measurement taken).
    time : float
        Sim time stamp of the estimate (of its newest pair), s.
    wheel : int
        LEFT (0) or RIGHT (1).
    optimal_slip : float
        MC-dropout mean of lambda*, 1.
    sigma : float
        Predictive standard deviation of lambda*, 1.
    normalized_sigma : float
        sigma / optimal_slip, 1.
    status : int
        One of the STATUS_* constants.
    ood_score : float
        Out-of-distribution measure of the window, 1: 0 inside the training distribution, flagged
        when >= 1 (see docs/estimator.md, "Out-of-distribution measure"); 0 when no estimate is formed.
    out_of_distribution : bool
        ``ood_score >= 1``: the window lies outside what the estimator was trained on, so its
        optimal slip and sigma should not be trusted.
    peak_low, peak_high : float
        Bounds on lambda* from the tire's slope of friction against slip over the last few hundred
        ms, lambda* in (peak_low, peak_high), 1: 0 and 1 while the slip has not moved enough to
        say (docs/estimator.md, "Tire evidence").
    contradicted : bool
        ``optimal_slip`` lies outside (peak_low, peak_high): the tire says the peak is elsewhere,
        whatever sigma and the OOD score say.
    """

    step: int
    time: float
    wheel: int
    optimal_slip: float
    sigma: float
    normalized_sigma: float
    status: int
    ood_score: float = 0.0
    out_of_distribution: bool = False
    peak_low: float = 0.0
    peak_high: float = 1.0
    contradicted: bool = False
