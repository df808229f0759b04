"""Recursive least squares with forgetting on the authors' regressor: the model-based baseline for lambda*.

The friction curve is fitted as mu(lambda) ~ theta . phi(lambda) with phi = [1, lambda,
exp(-4.99 lambda), exp(-18.43 lambda), exp(-65.62 lambda)] (``baseline.regressor``), by RLS with
forgetting factor 0.999 per pair and P0 = 20 I (the authors' benchmark). lambda* is the argmax of
the fitted curve over the slip range the pairs covered (``baseline.argmax_on_range``): outside it
the fit is extrapolation.

Guards against a fit that cannot name a peak:

- INVALID: non-finite parameters, or no slip range yet; lambda* is NaN;
- DEGRADED: the maximum of the fitted curve is at an end of the covered slip range (the data
  do not straddle a peak, lambda* is only known to lie beyond), or the fitted curve is not
  concave there; lambda* is that end.

sigma is a delta-method standard deviation from the RLS covariance: with s^2 the
forgetting-weighted mean square of the a-priori residuals, Cov(theta) ~ s^2 P, and lambda*
solving theta . phi'(lambda) = 0 moves by g = -phi'(lambda*) / (theta . phi''(lambda*)) per unit
of theta, so sigma = sqrt(s^2 g^T P g). It is approximate (it ignores the bias of the regressor
against the true curve, which dominates on exact data); where the peak is at a range end sigma
is the width of the covered range.

Two modes: :class:`RlsTracker`, one wheel's streaming fit (the estimator kind ``rls``, through
:class:`RlsPredictor`), and :func:`rls_window_estimates`, a fresh RLS run over each window's pairs
in order, for the offline tables.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ebrake_common.checks import check_int, check_number
from ebrake_estimator.baseline import EXPONENTS, N_PARAMS, regressor
from ebrake_estimator.estimate import STATUS_DEGRADED, STATUS_INVALID, STATUS_OK
from ebrake_estimator.mc_dropout import McEstimate

_RATES = np.array(EXPONENTS)


@dataclass(frozen=True)
class RlsConfig:
    """Recursive least squares settings.

    Parameters
    ----------
    forgetting : float
        Forgetting factor per pair, in (0, 1] (0.999: memory of about 1,000 pairs, 1 s at 1 kHz).
    initial_covariance : float
        P0 = value x I, finite, > 0 (the authors' 20).
    max_covariance_trace : float
        Ceiling on trace(P), finite, > 0: with forgetting and poor excitation (slip held at a set
        point) P grows as forgetting^-k in the unexcited directions and the next excursion would
        throw the parameters off; P is scaled back when its trace exceeds this. Default: the
        trace of P0 (5 x 20).
    grid_points : int
        Grid size of the argmax, >= 3.
    """

    forgetting: float = 0.999
    initial_covariance: float = 20.0
    max_covariance_trace: float = 100.0
    grid_points: int = 201

    def __post_init__(self) -> None:
        check_number("RlsConfig", "forgetting", self.forgetting, low=0.0, high=1.0, low_open=True)
        check_number("RlsConfig", "initial_covariance", self.initial_covariance, low=0.0, low_open=True)
        check_number("RlsConfig", "max_covariance_trace", self.max_covariance_trace, low=0.0, low_open=True)
        check_int("RlsConfig", "grid_points", self.grid_points, low=3)


@dataclass(frozen=True, slots=True)
class RlsEstimate:
    """lambda* of an RLS fit.

    Attributes
    ----------
    optimal_slip : float
        Argmax of the fitted curve over the covered slip range, dimensionless; NaN when INVALID.
    sigma : float
        Delta-method standard deviation (module docstring), dimensionless; NaN when INVALID.
    status : int
        STATUS_OK, STATUS_DEGRADED (peak at a range end or fit not concave) or STATUS_INVALID.
    """

    optimal_slip: float
    sigma: float
    status: int


def _judge(theta: np.ndarray, p: np.ndarray, s2: float, low: float, high: float, grid: int) -> RlsEstimate:
    """lambda*, sigma and status of one fit over [low, high] (see the module docstring)."""
    if not (np.all(np.isfinite(theta)) and math.isfinite(low) and math.isfinite(high) and low <= high):
        return RlsEstimate(math.nan, math.nan, STATUS_INVALID)
    star = _argmax(theta, low, high, grid)
    decay = np.array([math.exp(-rate * star) for rate in EXPONENTS])
    d1 = np.concatenate(([0.0, 1.0], -_RATES * decay))
    curvature = float((theta[2:] * (_RATES**2 * decay)).sum())
    step = (high - low) / (grid - 1)
    at_end = star - low <= step or high - star <= step
    if at_end or not curvature < 0.0:
        return RlsEstimate(star, high - low, STATUS_DEGRADED)
    g = d1 / curvature
    return RlsEstimate(star, math.sqrt(max(s2 * float((g * (p * g).sum(axis=1)).sum()), 0.0)), STATUS_OK)


def _argmax(theta: np.ndarray, low: float, high: float, points: int) -> float:
    """``baseline.argmax_on_range`` for one fit, in scalar ``math``: numpy's vector exp and einsum may
    round an element differently with its position in memory, and the estimator node must give
    the in-process numbers bit for bit."""
    t0, t1, t2, t3, t4 = (float(v) for v in theta)
    a, b, c = EXPONENTS
    exp = math.exp
    step = (high - low) / (points - 1)
    values = []
    for i in range(points):
        lam = low + step * i
        values.append(t0 + t1 * lam + t2 * exp(-a * lam) + t3 * exp(-b * lam) + t4 * exp(-c * lam))
    best = max(range(points), key=values.__getitem__)
    inner = min(max(best, 1), points - 2)
    left, mid, right = values[inner - 1], values[inner], values[inner + 1]
    curvature = left - 2.0 * mid + right
    offset = 0.5 * (left - right) / curvature if best == inner and curvature < 0.0 else 0.0
    return low + step * best + offset * step


class RlsTracker:
    """Streaming RLS fit of one wheel's (slip, friction) pairs, and its lambda*.

    The argmax runs over the slip range of the recent pairs: an envelope that jumps to a new
    extreme at once and shrinks towards the current slip by the forgetting factor per pair, the
    weight RLS gives old pairs.

    Parameters
    ----------
    config : RlsConfig
        Forgetting, initial covariance, covariance ceiling, grid.
    """

    def __init__(self, config: RlsConfig = RlsConfig()) -> None:
        if not isinstance(config, RlsConfig):
            raise ValueError(f"RlsTracker.config must be an RlsConfig, got {type(config).__name__}")
        self._config = config
        self.reset()

    @property
    def config(self) -> RlsConfig:
        """Settings in use."""
        return self._config

    @property
    def theta(self) -> np.ndarray:
        """Curve parameters (5,), a copy."""
        return self._theta.copy()

    @property
    def covariance(self) -> np.ndarray:
        """Parameter covariance P (5, 5), a copy."""
        return self._p.copy()

    @property
    def count(self) -> int:
        """Pairs taken since the last reset."""
        return self._count

    @property
    def rejected(self) -> int:
        """Pairs refused (not finite) since the last reset."""
        return self._rejected

    def reset(self) -> None:
        """Forget all pairs: theta = 0, P = P0."""
        self._theta = np.zeros(N_PARAMS)
        self._p = self._config.initial_covariance * np.eye(N_PARAMS)
        self._phi = np.ones(N_PARAMS)
        self._count = 0
        self._rejected = 0
        self._residual_sum = 0.0
        self._residual_weight = 0.0
        self._low = math.inf
        self._high = -math.inf

    def update(self, slip: float, mu: float) -> bool:
        """Take one (slip, friction) pair, dimensionless; return False (and count it refused) if it is not finite."""
        if not (math.isfinite(slip) and math.isfinite(mu)):
            self._rejected += 1
            return False
        f = self._config.forgetting
        phi = self._phi
        phi[1] = slip
        for i, rate in enumerate(EXPONENTS, start=2):
            phi[i] = math.exp(-rate * slip)
        # Products as numpy sums, not `@`: a BLAS call may round differently from one process to another
        # (threads, dispatch), and the estimator node must give the in-process numbers bit for bit.
        p_phi = (self._p * phi).sum(axis=1)
        denom = f + float((phi * p_phi).sum())
        error = mu - float((phi * self._theta).sum())
        self._theta += p_phi * (error / denom)
        self._residual_sum = f * self._residual_sum + error * error
        self._residual_weight = f * self._residual_weight + 1.0
        # P p_phi p_phi^T / denom is symmetric to the last bit (a_i a_j = a_j a_i), so P stays symmetric.
        p = self._p
        p -= np.multiply.outer(p_phi, p_phi) * (1.0 / denom)
        p *= min(1.0 / f, self._config.max_covariance_trace / float(p.trace()))
        self._high = slip + f * max(self._high - slip, 0.0)
        self._low = slip - f * max(slip - self._low, 0.0)
        self._count += 1
        return True

    def curve(self, slip: ArrayLike) -> np.ndarray:
        """Fitted friction theta . phi(slip), dimensionless."""
        return regressor(slip) @ self._theta

    def estimate(self) -> RlsEstimate:
        """lambda*, sigma and status of the current fit (INVALID before the first pair)."""
        s2 = self._residual_sum / self._residual_weight if self._residual_weight > 0.0 else math.nan
        return _judge(self._theta, self._p, s2, self._low, self._high, self._config.grid_points)

    def optimal_slip(self) -> float:
        """lambda* of the current fit over the recent slip range; NaN before the first pair."""
        return self.estimate().optimal_slip


@dataclass(frozen=True)
class RlsWindowFit:
    """Offline RLS results for a batch of windows.

    Attributes
    ----------
    optimal_slip, sigma : np.ndarray, shape (N,)
        As :class:`RlsEstimate`, per window.
    status : np.ndarray of int, shape (N,)
        STATUS_OK, STATUS_DEGRADED or STATUS_INVALID per window.
    theta : np.ndarray, shape (N, 5)
        Fitted parameters.
    """

    optimal_slip: np.ndarray
    sigma: np.ndarray
    status: np.ndarray
    theta: np.ndarray


def _checked_windows(windows: ArrayLike) -> np.ndarray:
    w = np.asarray(windows, dtype=float)
    if w.ndim != 2 or w.shape[1] < 2 or w.shape[1] % 2:
        raise ValueError(f"windows must have shape (N, 2 n), interleaved [slip_1, mu_1, ...], got {w.shape}")
    bad = np.argwhere(~np.isfinite(w))
    if bad.size:
        row, col = (int(v) for v in bad[0])
        field = "slip" if col % 2 == 0 else "mu"
        raise ValueError(
            f"windows[{row}, {col}] ({field} of pair {col // 2}) must be a finite number, got {float(w[row, col])!r}"
            f" ({len(bad)} non-finite entries in all)"
        )
    return w


def rls_window_fit(windows: ArrayLike, config: RlsConfig = RlsConfig()) -> RlsWindowFit:
    """A fresh RLS run over each window's pairs in order (oldest first), batched over the windows.

    Parameters
    ----------
    windows : array_like, shape (N, 2 n)
        Interleaved pairs [lambda_1, mu_1, ...], the layout of ``WindowSet.x``; every entry finite.
    config : RlsConfig
        Forgetting, P0, covariance ceiling, grid.

    Returns
    -------
    RlsWindowFit
        lambda*, sigma and status per window; the argmax runs over each window's [min, max] slip.

    Raises
    ------
    ValueError
        A wrong shape, or a non-finite entry (the message names the window, the pair and the field).
    """
    w = _checked_windows(windows)
    slip, mu = w[:, 0::2], w[:, 1::2]
    n_win = w.shape[0]
    f = config.forgetting
    theta = np.zeros((n_win, N_PARAMS))
    p = np.broadcast_to(config.initial_covariance * np.eye(N_PARAMS), (n_win, N_PARAMS, N_PARAMS)).copy()
    residual_sum = np.zeros(n_win)
    residual_weight = 0.0
    for j in range(slip.shape[1]):
        phi = regressor(slip[:, j])
        p_phi = np.einsum("bij,bj->bi", p, phi)
        denom = f + np.einsum("bi,bi->b", phi, p_phi)
        error = mu[:, j] - np.einsum("bi,bi->b", phi, theta)
        theta += p_phi * (error / denom)[:, None]
        residual_sum = f * residual_sum + error * error
        residual_weight = f * residual_weight + 1.0
        p -= np.einsum("bi,bj->bij", p_phi, p_phi) / denom[:, None, None]
        trace = np.einsum("bii->b", p)
        p *= np.minimum(1.0 / f, config.max_covariance_trace / trace)[:, None, None]
    low, high = slip.min(axis=1), slip.max(axis=1)
    s2 = residual_sum / residual_weight
    results = [_judge(theta[b], p[b], float(s2[b]), float(low[b]), float(high[b]), config.grid_points)
               for b in range(n_win)]  # fmt: skip
    return RlsWindowFit(
        optimal_slip=np.array([r.optimal_slip for r in results]),
        sigma=np.array([r.sigma for r in results]),
        status=np.array([r.status for r in results], dtype=int),
        theta=theta,
    )


def rls_window_estimates(windows: ArrayLike, config: RlsConfig = RlsConfig()) -> np.ndarray:
    """lambda* per window of an (N, 2 n) interleaved batch, by RLS (see :func:`rls_window_fit`), shape (N,).

    A DEGRADED window (its pairs do not straddle a peak) gives the end of its slip range; use
    :func:`rls_window_fit` for the statuses.
    """
    return rls_window_fit(windows, config).optimal_slip


@dataclass(frozen=True)
class RlsPredictorConfig:
    """What the estimator pipeline reads of a predictor's configuration.

    Parameters
    ----------
    samples : int
        Reported sample count (RLS draws none; kept so S is the same field for every kind).
    """

    samples: int


class RlsPredictor:
    """The streaming RLS as an estimator kind: the pipeline feeds each wheel's tracker every valid pair.

    Parameters
    ----------
    window : int
        Pairs n of the pipeline's windows, >= 1 (an estimate is formed once n pairs have come).
    samples : int
        Value reported as the sample count, >= 1.
    config : RlsConfig
        RLS settings.
    """

    streaming = True

    def __init__(self, window: int = 15, samples: int = 500, config: RlsConfig = RlsConfig()) -> None:
        check_int("RlsPredictor", "window", window, low=1)
        check_int("RlsPredictor", "samples", samples, low=1)
        self.inputs = 2 * window
        self.config = RlsPredictorConfig(samples)
        self.rls = config

    def reseed(self, seed: int) -> None:
        """No randomness: nothing to reseed (the pipeline calls it for every predictor)."""

    def trackers(self, count: int) -> list[RlsTracker]:
        """``count`` fresh trackers, one per wheel."""
        return [RlsTracker(self.rls) for _ in range(count)]

    def predict(self, window: ArrayLike) -> McEstimate:
        """lambda* of one window by a fresh RLS run (the offline mode), with its delta-method sigma."""
        w = np.asarray(window, dtype=float)
        fit = rls_window_fit(w[None, :], self.rls)
        return McEstimate(
            mean=float(fit.optimal_slip[0]),
            sigma=float(fit.sigma[0]),
            mc_variance=0.0,
            window_slip=float(np.mean(w[0::2])),
        )
