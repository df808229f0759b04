"""Validation of the estimator's ``FrictionEstimate`` messages before their estimate reaches the core.

An estimate whose wheel or step no estimator can send is dropped; one whose status, stamp or
values are wrong becomes an INVALID estimate of its tick, so that wheel falls back from that
step on (docs/faults.md). Either way the caller gets the reason, to log and count.
"""

from __future__ import annotations

import math

from ebrake_common.plant_step import StepClock, step_problem
from ebrake_estimator.estimate import STATUS_INVALID, USABLE_STATUSES, SlipEstimate

STATUS_MAX = STATUS_INVALID
"""Highest FrictionEstimate.STATUS_* value."""
STAMP_SLACK_S = 1e-6
"""Tolerance of an estimate's stamp against its tick's time and the wheel's newest stamp, s."""

Rejection = tuple[str, object, str]
"""Why an input was rejected: the field, its value and the reason."""


class EstimateCheck:
    """Checks each estimate against what the estimator can send; keeps each wheel's newest tick and stamp.

    Parameters
    ----------
    step_clock : StepClock
        Stamps and sim times of the plant steps (the simulator's ``rate_hz``).
    decimation : int
        Estimator tick spacing in plant steps: an estimate at most this far ahead of the newest
        measurement can be real.
    """

    def __init__(self, step_clock: StepClock, decimation: int) -> None:
        self._step_clock = step_clock
        self._decimation = decimation
        self.newest_tick = [-1, -1]
        """Per wheel, the tick of the newest estimate taken (valid or INVALID; -1: none)."""
        self.newest_stamp = [-math.inf, -math.inf]
        """Per wheel, the newest stamp of a valid estimate, sim s."""

    def check(self, msg, newest_measured: int, max_age: float) -> tuple[SlipEstimate | None, Rejection | None]:
        """The estimate a ``FrictionEstimate`` message gives the core, and why it was rejected.

        Parameters
        ----------
        msg : FrictionEstimate
            The message (or any object with its fields).
        newest_measured : int
            Newest plant step of an accepted measurement (-1: none).
        max_age : float
            Oldest estimate still used, sim s before its tick (``max_estimate_age``).

        Returns
        -------
        estimate : SlipEstimate or None
            The estimate; STATUS_INVALID if its status, stamp or values are wrong; None if it is
            dropped (a wheel other than 0 or 1, a step ahead of the measurements or out of sequence).
        rejection : (field, value, reason) or None
            Why it was dropped or made INVALID; None if it is taken as sent.
        """
        wheel, k, status = msg.wheel, msg.step, msg.status
        if wheel not in (0, 1):
            return None, ("wheel", wheel, "not 0 (left) or 1 (right)")
        if k > newest_measured + self._decimation:
            return None, ("step", k, f"ahead of the newest measurement (step {newest_measured})")
        if (why := step_problem(k, self.newest_tick[wheel])) is not None:
            return None, ("step", k, f"wheel {wheel}: {why}")
        stamp = self._step_clock.snap(msg.header.stamp.sec, msg.header.stamp.nanosec)
        tick_time = self._step_clock.time(k)
        problem = None
        if status > STATUS_MAX:
            problem = ("status", status, "not a FrictionEstimate STATUS_* value")
        elif stamp > tick_time + STAMP_SLACK_S:
            problem = ("header.stamp", stamp, f"{stamp - tick_time:.6g} s after its tick {k}: in the future")
        elif status in USABLE_STATUSES:
            if stamp < tick_time - max_age:
                problem = ("header.stamp", stamp, f"{tick_time - stamp:.6g} s before its tick {k}: stale")
            elif stamp < self.newest_stamp[wheel] - STAMP_SLACK_S:
                problem = ("header.stamp", stamp, f"jumps back from {self.newest_stamp[wheel]:.6g} s")
            elif not 0.0 < msg.optimal_slip < 1.0:
                problem = ("optimal_slip", msg.optimal_slip, "not a finite slip in (0, 1)")
            elif not 0.0 <= msg.sigma <= 1.0:
                problem = ("sigma", msg.sigma, "not a finite slip deviation in [0, 1]")
            elif not 0.0 <= msg.normalized_sigma < math.inf:
                problem = ("normalized_sigma", msg.normalized_sigma, "not a finite number >= 0")
            elif not 0.0 <= msg.ood_score < math.inf:
                problem = ("ood_score", msg.ood_score, "not a finite number >= 0")
            elif not 0.0 <= msg.peak_low < msg.peak_high <= 1.0:
                bound = f"not a bound with 0 <= peak_low < peak_high = {msg.peak_high} <= 1"
                problem = ("peak_low", msg.peak_low, bound)
        self.newest_tick[wheel] = k
        if problem is not None:
            invalid = SlipEstimate(k, tick_time, wheel, math.nan, math.nan, math.nan, STATUS_INVALID)
            return invalid, (problem[0], problem[1], f"wheel {wheel}: {problem[2]}")
        self.newest_stamp[wheel] = max(self.newest_stamp[wheel], stamp)
        estimate = SlipEstimate(
            k,
            stamp,
            wheel,
            msg.optimal_slip,
            msg.sigma,
            msg.normalized_sigma,
            status,
            ood_score=msg.ood_score,
            out_of_distribution=msg.out_of_distribution,
            peak_low=msg.peak_low,
            peak_high=msg.peak_high,
            contradicted=msg.contradicted,
        )
        return estimate, None
