"""Slip set-point policies, and the gate that keeps an unusable estimate out of the loop.

Policies (``SetpointParams.policy``):

``mlp``
    The estimator's MC-dropout mean of lambda* (the paper, section IV-B).
``oracle``
    The true lambda* of the surface under the wheel, from ground truth. Evaluation only:
    no aircraft knows it; it is the yardstick the other policies are measured against.
``fixed``
    A constant set point, what a conventional anti-skid tuned for one surface does.
``uncertainty_aware``
    The lower confidence bound of the estimate, lambda^ - z sigma = lambda^ (1 - z nu) with
    nu the normalized sigma, floored at the conservative lambda_c: the estimate shrinks
    toward lambda_c as its sigma grows (an estimate already below lambda_c is used as is,
    never raised toward it). Rationale and measurements in docs/controller.md.

An estimate is never used when it is missing, not OK/DEGRADED, non-finite, outside (0, 1),
stamped in the future or older than ``max_estimate_age`` in sim time; the wheel then runs
at ``fallback_setpoint`` in MODE_FALLBACK with the reason. A usable value is clipped to
[min_setpoint, max_setpoint].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ebrake_controller.interfaces import MODE_FALLBACK, MODE_REGULATING, USABLE_STATUSES, SlipEstimate

POLICIES = ("mlp", "oracle", "fixed", "uncertainty_aware")
ESTIMATE_POLICIES = ("mlp", "uncertainty_aware")
"""The policies whose set point comes from the estimator (they need its estimates)."""
STATUS_NAMES = {0: "WARMING_UP", 1: "OK", 2: "DEGRADED", 3: "STALE", 4: "INVALID"}
TIME_TOLERANCE = 1e-6
"""Sim-time slack, s, in both age checks: before an estimate stamped after the measurement counts as from the
future, and before one exactly max_estimate_age old counts as stale. Sim times are k dt in floating point (and
nanosecond message stamps), so a difference of 50 steps comes out 1e-17 s either side of 0.05 s; without the slack
about 40 % of the steps would call an estimate exactly max_estimate_age old stale."""


def _real(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class SetpointParams:
    """Policy selection and set-point limits.

    Parameters
    ----------
    policy : str
        One of ``POLICIES``.
    fixed_setpoint : float
        Set point of the ``fixed`` policy, 1, in [min_setpoint, max_setpoint].
    fallback_setpoint : float
        Set point used when the policy's is unusable, 1, in [min_setpoint, max_setpoint]
        (controller.yaml: 0.06, the smallest lambda* of the reference roads, see
        docs/controller.md).
    conservative_setpoint : float
        lambda_c the ``uncertainty_aware`` policy shrinks toward, 1, in [min_setpoint, max_setpoint].
    min_setpoint, max_setpoint : float
        Clip range of any set point, 1, 0 < min < max < 1.
    max_estimate_age : float
        Oldest estimate (sim time since its stamp) still used, s, in (0, 10].
    confidence_sigmas : float
        z of the ``uncertainty_aware`` lower bound lambda^ - z sigma, in [0, 5] (0: the
        plain estimate; 1: a one-sided 84 % bound for a Gaussian predictive law).
    """

    policy: str
    fixed_setpoint: float
    fallback_setpoint: float
    conservative_setpoint: float
    min_setpoint: float
    max_setpoint: float
    max_estimate_age: float
    confidence_sigmas: float

    def __post_init__(self) -> None:
        owner = "SetpointParams"
        if self.policy not in POLICIES:
            raise ValueError(f"{owner}.policy must be one of {', '.join(POLICIES)}, got {self.policy!r}")
        lo, hi = self.min_setpoint, self.max_setpoint
        if not (_real(lo) and 0.0 < lo < 1.0):
            raise ValueError(f"{owner}.min_setpoint must be a finite number in (0, 1), got {lo!r}")
        if not (_real(hi) and lo < hi < 1.0):
            raise ValueError(f"{owner}.max_setpoint must be a finite number in (min_setpoint={lo}, 1), got {hi!r}")
        for name in ("fixed_setpoint", "fallback_setpoint", "conservative_setpoint"):
            value = getattr(self, name)
            if not (_real(value) and lo <= value <= hi):
                raise ValueError(
                    f"{owner}.{name} must be a finite number in [{lo}, {hi}] (min/max_setpoint), got {value!r}"
                )
        if not (_real(self.max_estimate_age) and 0.0 < self.max_estimate_age <= 10.0):
            raise ValueError(
                f"{owner}.max_estimate_age must be a finite number in (0, 10] s, got {self.max_estimate_age!r}"
            )
        if not (_real(self.confidence_sigmas) and 0.0 <= self.confidence_sigmas <= 5.0):
            raise ValueError(
                f"{owner}.confidence_sigmas must be a finite number in [0, 5], got {self.confidence_sigmas!r}"
            )


@dataclass(frozen=True, slots=True)
class SetpointDecision:
    """The set point of one wheel at one step.

    Attributes
    ----------
    setpoint : float
        Slip set point, 1, in [min_setpoint, max_setpoint].
    mode : int
        MODE_REGULATING (the policy's own) or MODE_FALLBACK.
    reason : str
        Where the set point comes from, or why the fallback is in use.
    """

    setpoint: float
    mode: int
    reason: str


def estimate_problem(estimate: SlipEstimate | None, now: float, max_age: float) -> str | None:
    """Why ``estimate`` must not become a set point at sim time ``now`` (s), or None if it may."""
    if estimate is None:
        return "no estimate received"
    if estimate.status not in USABLE_STATUSES:
        return f"estimate status {STATUS_NAMES.get(estimate.status, estimate.status)}"
    if not (_real(estimate.optimal_slip) and _real(estimate.time)):
        return "estimate not finite"
    if not 0.0 < estimate.optimal_slip < 1.0:
        return f"estimate {estimate.optimal_slip:.4g} outside (0, 1)"
    age = now - estimate.time
    if age < -TIME_TOLERANCE:
        return f"estimate stamped {-age * 1e3:.1f} ms in the future"
    if age > max_age + TIME_TOLERANCE:
        return f"estimate stale ({age * 1e3:.1f} ms > {max_age * 1e3:.0f} ms)"
    return None


class SetpointPolicy:
    """Chooses each wheel's set point from the policy, the latest estimate and (oracle) the truth.

    Parameters
    ----------
    params : SetpointParams
        Policy and limits.
    """

    def __init__(self, params: SetpointParams) -> None:
        self.params = params

    def _clip(self, value: float) -> float:
        p = self.params
        return min(max(value, p.min_setpoint), p.max_setpoint)

    def _fallback(self, reason: str) -> SetpointDecision:
        return SetpointDecision(self.params.fallback_setpoint, MODE_FALLBACK, reason)

    def choose(self, estimate: SlipEstimate | None, true_optimal_slip: float | None, now: float) -> SetpointDecision:
        """Set point of one wheel at sim time ``now`` (s).

        Parameters
        ----------
        estimate : SlipEstimate or None
            Latest estimate received for this wheel.
        true_optimal_slip : float or None
            Ground-truth lambda* under this wheel (``oracle`` only), 1.
        now : float
            Sim time of the measurement being answered, s.
        """
        p = self.params
        if p.policy == "fixed":
            return SetpointDecision(p.fixed_setpoint, MODE_REGULATING, "fixed set point")
        if p.policy == "oracle":
            if true_optimal_slip is None or not (_real(true_optimal_slip) and 0.0 < true_optimal_slip < 1.0):
                return self._fallback(f"oracle: no usable ground truth ({true_optimal_slip!r})")
            return SetpointDecision(self._clip(true_optimal_slip), MODE_REGULATING, "oracle (ground truth)")
        problem = estimate_problem(estimate, now, p.max_estimate_age)
        if problem is not None or estimate is None:
            return self._fallback(problem or "no estimate received")
        if p.policy == "mlp":
            return SetpointDecision(self._clip(estimate.optimal_slip), MODE_REGULATING, "mlp estimate")
        sigma = estimate.sigma
        if not (_real(sigma) and sigma >= 0.0):
            return self._fallback(f"estimate sigma {sigma!r} not a finite number >= 0")
        lam, lam_c = estimate.optimal_slip, p.conservative_setpoint
        target = lam if lam <= lam_c else max(lam - p.confidence_sigmas * sigma, lam_c)
        return SetpointDecision(self._clip(target), MODE_REGULATING, "uncertainty-aware lower bound")
