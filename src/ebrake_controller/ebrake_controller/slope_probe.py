r"""Set-point probe: a square dither of the slip set point that asks the tire whether the estimate is on the peak.

At the optimal slip lambda* the friction curve is flat, d mu / d lambda = 0. Regulated near its
set point, a wheel's window of (slip, friction) pairs spans about 0.0002 of slip
(docs/estimator.md): one point of the curve, through which the estimator's training family has
exactly one curve. Off that family the estimate is then wrong by 0.03-0.05 with a tiny sigma,
and no term of the out-of-distribution score can see it, because the window holds no evidence
against it. The probe makes the tire answer the one question the set point needs: is the curve
still rising here, or already falling?

Per wheel it adds +-``amplitude`` lambda_b to the base set point lambda_b, switching every
``half_period``. From each half, after its first ``settle`` fraction (the slip and the actuator
following), it keeps the samples of measured slip lambda and of the tire torque T = r F^_x of the
observer (the load F_z changes little within a few halves, so torque stands for friction). Over
the last three halves it fits, by least squares,

.. math::

    T = c_0 + c_1 t + g \lambda,

where the time term takes up a linear drift of speed and load, and the slip term sees both the
dither and the slip's own excursions. Only a slope beyond ``significance`` standard errors
(from the fit's residuals) moves the offset added to the set point, by ``step`` lambda_b toward
rising friction (the sign of g); an insignificant one leaves it: where the tire cannot tell, the
estimate stands. The offset is bounded by ``max_offset`` and cleared when the wheel stops
regulating or the base set point jumps by more than ``jump`` (another surface: the estimate's
news, not the probe's, comes first).

Amplitude and step are fractions of the base set point because the cost and the signal of a
dither both scale with lambda*: mu'' at the peak goes as 1 / lambda*^2, so a dither a lambda*
loses about |mu''| (a lambda*)^2 / 2, the same fraction of mu* on every road of one shape (dry
asphalt, a = 0.06: 12.4 x 0.0102^2 / 2 = 6e-4, 0.05 % of mu*; the slow brake's transients cost more, see
docs/controller.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ebrake_common.checks import check_number
from ebrake_common.slope_fit import slope_and_z
from ebrake_controller.interfaces import WHEELS

TIME_TOLERANCE = 1e-9
"""Slack, s, in comparing sim times k dt with the half period (both are sums of floats)."""


@dataclass(frozen=True)
class ProbeParams:
    """Dither and decision settings of the ``probe`` policy.

    Parameters
    ----------
    amplitude : float
        Dither amplitude (half of peak to peak) as a fraction of the base set point, 1, in (0, 0.5].
    half_period : float
        Time between two switches of the dither, s, in (0, 1].
    settle : float
        Fraction of each half left out of the fit (the slip and the actuator following), 1, in [0, 0.9].
    step : float
        Change of the offset per significant slope, as a fraction of the base set point, 1, in (0, 0.5].
    max_offset : float
        Bound of |offset|, 1 (slip), in [0, 0.3].
    significance : float
        z: standard errors the fitted slope must exceed to move the offset, in (0, 20].
    jump : float
        A change of the base set point by more than this clears the offset (a new surface), 1, in (0, 1].
    """

    amplitude: float = 0.06
    half_period: float = 0.08
    settle: float = 0.5
    step: float = 0.06
    max_offset: float = 0.1
    significance: float = 3.0
    jump: float = 0.02

    def __post_init__(self) -> None:
        owner = "ProbeParams"
        check_number(owner, "amplitude", self.amplitude, low=0.0, high=0.5, low_open=True)
        check_number(owner, "half_period", self.half_period, low=0.0, high=1.0, low_open=True, unit="s")
        check_number(owner, "settle", self.settle, low=0.0, high=0.9)
        check_number(owner, "step", self.step, low=0.0, high=0.5, low_open=True)
        check_number(owner, "max_offset", self.max_offset, low=0.0, high=0.3)
        check_number(owner, "significance", self.significance, low=0.0, high=20.0, low_open=True)
        check_number(owner, "jump", self.jump, low=0.0, high=1.0, low_open=True)


class _WheelProbe:
    """Dither phase, running sums of the current half, the last three halves and the offset of one wheel."""

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        self.start = math.nan
        self.origin = math.nan
        self.sign = 1.0
        self.base = math.nan
        self.offset = 0.0
        self.z = math.nan
        self.halves: list[tuple[float, ...]] = []
        """Sums of the last (up to) three halves: count, and of u (s), lambda (1), T (N m) and their products."""
        self._sums = [0.0] * 10

    def add(self, u: float, lam: float, torque: float) -> None:
        """One sample at ``u`` s since the first half began."""
        s = self._sums
        s[0] += 1.0
        s[1] += u
        s[2] += lam
        s[3] += torque
        s[4] += u * u
        s[5] += u * lam
        s[6] += lam * lam
        s[7] += u * torque
        s[8] += lam * torque
        s[9] += torque * torque

    def close_half(self) -> None:
        """End the current half: keep its sums (none kept if it had under 3 samples) and restart them."""
        self.halves = [*self.halves[-2:], tuple(self._sums)] if self._sums[0] >= 3 else []
        self._sums = [0.0] * 10


class SlopeProbe:
    """Adds the dither and the slope-driven offset to each wheel's base set point.

    Parameters
    ----------
    params : ProbeParams
        Dither and decision settings.
    """

    def __init__(self, params: ProbeParams) -> None:
        self.params = params
        self._wheels = [_WheelProbe() for _ in range(WHEELS)]

    def offset(self, wheel: int) -> float:
        """Offset the probe adds to the base set point of ``wheel`` (0 left, 1 right), 1."""
        return self._wheels[wheel].offset

    def last_z(self, wheel: int) -> float:
        """Slope g over its standard error at the last fit of ``wheel`` (NaN: none yet)."""
        return self._wheels[wheel].z

    def stop(self, wheel: int) -> None:
        """The wheel is not regulating (fallback, released, pilot, locked): forget its halves and offset."""
        self._wheels[wheel].clear()

    def setpoint(self, wheel: int, time: float, base: float, slip: float, torque: float) -> float:
        """Set point of ``wheel`` at sim time ``time`` (s): ``base`` + offset + dither, 1 (not clipped).

        ``slip`` (measured, 1) and ``torque`` (tire torque r F^_x, N m) are this step's, the answer of
        the tire to the set points so far; non-finite ones are left out of the fit.
        """
        p = self.params
        w = self._wheels[wheel]
        if math.isfinite(w.base) and abs(base - w.base) > p.jump:
            w.clear()
        w.base = base
        elapsed = time - w.start
        if not math.isfinite(w.start):
            w.start = w.origin = time
        elif elapsed >= p.half_period - TIME_TOLERANCE:
            w.close_half()
            self._compare(w)
            w.start, w.sign = time, -w.sign
        elif elapsed >= p.settle * p.half_period - TIME_TOLERANCE and math.isfinite(slip) and math.isfinite(torque):
            w.add(time - w.origin, slip, torque)
        return base + w.offset + w.sign * p.amplitude * base

    def _compare(self, w: _WheelProbe) -> None:
        """Fit T = c0 + c1 u + g lambda over the last three halves; move the offset if g is significant."""
        if len(w.halves) < 3:
            return
        p = self.params
        n, u, lam, t, uu, ul, ll, ut, lt, tt = (sum(column) for column in zip(*w.halves, strict=True))
        s_uu, s_ul, s_ll = uu - u * u / n, ul - u * lam / n, ll - lam * lam / n
        s_ut, s_lt, s_tt = ut - u * t / n, lt - lam * t / n, tt - t * t / n
        if not s_ll > 0.0 or math.sqrt(s_ll / n) < 0.25 * p.amplitude * w.base:
            return  # the slip did not follow the dither: nothing was probed
        fit = slope_and_z(n, s_uu, s_ul, s_ll, s_ut, s_lt, s_tt)
        if fit is None:
            return
        g, w.z = fit
        if abs(w.z) > p.significance:
            step = math.copysign(p.step * w.base, g)
            w.offset = min(max(w.offset + step, -p.max_offset), p.max_offset)
