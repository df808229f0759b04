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
    The lower confidence bound of the estimate, lambda^ - z sigma, floored at the
    conservative lambda_c and weighted by the trust 1 - ood_score: lambda_c + trust
    (max(lambda^ - z sigma, lambda_c) - lambda_c), so lambda_c while the estimate is flagged
    out of distribution (an estimate already below lambda_c is used as is, never raised
    toward it). After a detected drop of the estimate (lambda^_prev - lambda^ > z_c
    sqrt(sigma_prev^2 + sigma^2), a significant change to a lower-lambda* surface) the set
    point is held at or below lambda_c for ``release_time``: the brake releases at once
    instead of tracking the estimate down over the next ticks.
``kalman``
    The estimate filtered per wheel by a random-walk Kalman filter with the estimator's
    sigma^2 as measurement variance and a jump reset (kalman.py); restarted after any
    fallback.
``rls``
    The plain estimate, as ``mlp``, of the model-based recursive-least-squares estimator
    (estimator kind ``rls``): the baseline set-point source.
``probe``
    The ``mlp`` estimate, to which the controller adds a square dither and an offset that
    moves only where the tire's answer to the dither says, beyond its own noise, that the
    friction still rises or already falls there (:mod:`ebrake_controller.slope_probe`).

Rationale and measurements of each in docs/controller.md.

An estimate is never used when it is missing, not OK/DEGRADED, non-finite, outside (0, 1),
stamped in the future or older than ``max_estimate_age`` in sim time; the wheel then runs
at ``fallback_setpoint`` in MODE_FALLBACK with the reason. A usable value is clipped to
[min_setpoint, max_setpoint].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ebrake_controller.interfaces import MODE_FALLBACK, MODE_REGULATING, USABLE_STATUSES, SlipEstimate
from ebrake_controller.kalman import RandomWalkKalman

POLICIES = ("mlp", "oracle", "fixed", "uncertainty_aware", "kalman", "rls", "probe")
ESTIMATE_POLICIES = ("mlp", "uncertainty_aware", "kalman", "rls", "probe")
"""The policies whose set point comes from the estimator (they need its estimates)."""
ESTIMATOR_KIND = {"mlp": "mlp", "uncertainty_aware": "mlp", "kalman": "mlp", "rls": "rls", "probe": "mlp"}
"""The estimator kind each estimate policy reads (the sigma-using ones need the MC-dropout MLP)."""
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
    change_sigmas : float
        z_c of the ``uncertainty_aware`` change detector, in (0, 100].
    release_time : float
        How long ``uncertainty_aware`` holds the set point at or below lambda_c after a
        detected drop, s, in [0, 1] (0: no release).
    kalman_process_std : float
        sqrt(q), the ``kalman`` random-walk step per estimate, 1, in (0, 0.1].
    kalman_reset_sigmas : float
        g of the ``kalman`` jump reset, in innovation standard deviations, in (0, 100].
    """

    policy: str
    fixed_setpoint: float
    fallback_setpoint: float
    conservative_setpoint: float
    min_setpoint: float
    max_setpoint: float
    max_estimate_age: float
    confidence_sigmas: float
    change_sigmas: float = 3.0
    release_time: float = 0.0
    kalman_process_std: float = 0.0005
    kalman_reset_sigmas: float = 3.0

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
        bounded = (("change_sigmas", 0.0, 100.0, ""), ("release_time", None, 1.0, " s"),
                   ("kalman_process_std", 0.0, 0.1, ""), ("kalman_reset_sigmas", 0.0, 100.0, ""))  # fmt: skip
        for name, low, high, unit in bounded:
            value = getattr(self, name)
            ok = _real(value) and (value >= 0.0 if low is None else value > low) and value <= high
            if not ok:
                interval = f"[0, {high:g}]" if low is None else f"({low:g}, {high:g}]"
                raise ValueError(f"{owner}.{name} must be a finite number in {interval}{unit}, got {value!r}")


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


@dataclass
class _Track:
    """What a stateful policy remembers about one wheel's estimate stream."""

    kalman: RandomWalkKalman
    step: int | None = None
    """Step of the last estimate taken (None: none yet, or restarted)."""
    previous: tuple[float, float] | None = None
    """(lambda^, sigma) of the last estimate taken."""
    release_until: float = -math.inf
    """Sim time until which a detected drop holds the set point at or below lambda_c, s."""
    value: float = math.nan
    """The policy's last set point from an estimate, 1."""


class SetpointPolicy:
    """Chooses each wheel's set point from the policy, the latest estimate and (oracle) the truth.

    Stateful for ``kalman`` and ``uncertainty_aware`` (per wheel: the filter, the previous
    estimate, the release deadline); a new estimate is one with a new ``step``.

    Parameters
    ----------
    params : SetpointParams
        Policy and limits.
    """

    def __init__(self, params: SetpointParams) -> None:
        self.params = params
        q = params.kalman_process_std**2
        self._tracks = [_Track(RandomWalkKalman(q, params.kalman_reset_sigmas)) for _ in range(2)]

    def clip(self, value: float) -> float:
        """``value`` clipped to [min_setpoint, max_setpoint], 1."""
        p = self.params
        return min(max(value, p.min_setpoint), p.max_setpoint)

    def _fallback(self, reason: str, track: _Track | None = None) -> SetpointDecision:
        if track is not None:
            track.kalman.reset()
            track.step, track.previous = None, None
        return SetpointDecision(self.params.fallback_setpoint, MODE_FALLBACK, reason)

    def choose(
        self, estimate: SlipEstimate | None, true_optimal_slip: float | None, now: float, wheel: int = 0
    ) -> SetpointDecision:
        """Set point of one wheel at sim time ``now`` (s).

        Parameters
        ----------
        estimate : SlipEstimate or None
            Latest estimate received for this wheel.
        true_optimal_slip : float or None
            Ground-truth lambda* under this wheel (``oracle`` only), 1.
        now : float
            Sim time of the measurement being answered, s.
        wheel : int
            0 left, 1 right: whose state a stateful policy uses.
        """
        p = self.params
        if p.policy == "fixed":
            return SetpointDecision(p.fixed_setpoint, MODE_REGULATING, "fixed set point")
        if p.policy == "oracle":
            if true_optimal_slip is None or not (_real(true_optimal_slip) and 0.0 < true_optimal_slip < 1.0):
                return self._fallback(f"oracle: no usable ground truth ({true_optimal_slip!r})")
            return SetpointDecision(self.clip(true_optimal_slip), MODE_REGULATING, "oracle (ground truth)")
        track = self._tracks[1 if wheel == 1 else 0]
        problem = estimate_problem(estimate, now, p.max_estimate_age)
        if problem is not None or estimate is None:
            return self._fallback(problem or "no estimate received", track)
        if p.policy in ("mlp", "rls", "probe"):
            return SetpointDecision(self.clip(estimate.optimal_slip), MODE_REGULATING, f"{p.policy} estimate")
        sigma = estimate.sigma
        if not (_real(sigma) and sigma >= 0.0 and math.isfinite(sigma * sigma)):
            return self._fallback(f"estimate sigma {sigma!r} not a finite number >= 0", track)
        lam = estimate.optimal_slip
        new = estimate.step != track.step
        if p.policy == "kalman":
            if new:
                track.step = estimate.step
                track.value = track.kalman.update(lam, sigma * sigma)
            return SetpointDecision(self.clip(track.value), MODE_REGULATING, "kalman-filtered estimate")
        if new:
            if track.previous is not None:
                lam_p, sigma_p = track.previous
                if lam_p - lam > p.change_sigmas * math.hypot(sigma_p, sigma):
                    track.release_until = now + p.release_time
            track.step, track.previous = estimate.step, (lam, sigma)
        ood = estimate.ood_score
        trust = 0.0 if estimate.out_of_distribution or not _real(ood) else min(max(1.0 - ood, 0.0), 1.0)
        lam_c = p.conservative_setpoint
        if lam <= lam_c:
            target, reason = lam, "uncertainty-aware: estimate below lambda_c"
        else:
            target = lam_c + trust * max(lam - p.confidence_sigmas * sigma - lam_c, 0.0)
            reason = "uncertainty-aware: out of distribution, lambda_c" if trust == 0.0 else "uncertainty-aware bound"
        if now < track.release_until:
            target, reason = min(target, lam_c), "uncertainty-aware: release after a detected drop"
        return SetpointDecision(self.clip(target), MODE_REGULATING, reason)
