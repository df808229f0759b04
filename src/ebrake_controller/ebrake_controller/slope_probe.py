r"""Set-point probe: a square dither of the slip set point that asks the tire whether the estimate is on the peak.

At the optimal slip lambda* the friction curve is flat, d mu / d lambda = 0. Regulated near its
set point, a wheel's window of (slip, friction) pairs spans about 0.0002 of slip
(docs/estimator.md): one point of the curve, through which the estimator's training family has
exactly one curve. Off that family the estimate is then wrong by 0.03-0.05 with a tiny sigma,
and no term of the out-of-distribution score can see it, because the window holds no evidence
against it. The probe makes the tire answer the one question the set point needs: is the curve
still rising here, or already falling?

Per wheel it adds +-``amplitude`` lambda_b to the base set point lambda_b, switching every
``half_period``. Over each half, after its first ``settle`` fraction (the slip and the actuator
following), it averages the measured slip and the tire torque r F^_x of the observer (the load
F_z changes little within a period, so torque stands for friction). Each completed half is
compared with the mean of the two halves around it, which cancels a linear drift of speed and
load:

.. math::

    \Delta T = T_{mid} - (T_{before} + T_{after}) / 2, \qquad
    \Delta\lambda = \lambda_{mid} - (\lambda_{before} + \lambda_{after}) / 2,

with the standard error of Delta T from each half's scatter about its own linear trend. Only a
significant difference (|Delta T| > ``significance`` standard errors) moves the offset added to
the set point, by ``step`` lambda_b toward rising friction (up if Delta T and Delta lambda have one
sign, else down); an insignificant one leaves it: where the tire cannot tell, the estimate
stands. The offset is bounded by ``max_offset`` and cleared when the wheel stops regulating or
the base set point jumps by more than ``jump`` (another surface: the estimate's news, not the
probe's, comes first).

Amplitude and step are fractions of the base set point because the cost and the signal of a
dither both scale with lambda*: mu'' at the peak goes as 1 / lambda*^2, so a dither a lambda*
loses about |mu''| (a lambda*)^2 / 2, the same fraction of mu* on every road of one shape (dry
asphalt, a = 0.06: 0.1 %).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ebrake_controller.interfaces import WHEELS

TIME_TOLERANCE = 1e-9
"""Slack, s, in comparing sim times k dt with the half period (both are sums of floats)."""


def _in(value: object, low: float, high: float, closed_low: bool) -> bool:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    return ok and (value >= low if closed_low else value > low) and value <= high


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
        Fraction of each half not averaged (the slip and the actuator following), 1, in [0, 0.9].
    step : float
        Change of the offset per significant slope, as a fraction of the base set point, 1, in (0, 0.5].
    max_offset : float
        Bound of |offset|, 1 (slip), in [0, 0.3].
    significance : float
        z: standard errors the torque difference must exceed to move the offset, in (0, 20].
    jump : float
        A change of the base set point by more than this clears the offset (a new surface), 1, in (0, 1].
    """

    amplitude: float = 0.06
    half_period: float = 0.05
    settle: float = 0.5
    step: float = 0.04
    max_offset: float = 0.1
    significance: float = 3.0
    jump: float = 0.02

    def __post_init__(self) -> None:
        limits = (
            ("amplitude", 0.0, 0.5, False, "(0, 0.5]"),
            ("half_period", 0.0, 1.0, False, "(0, 1] s"),
            ("settle", 0.0, 0.9, True, "[0, 0.9]"),
            ("step", 0.0, 0.5, False, "(0, 0.5]"),
            ("max_offset", 0.0, 0.3, True, "[0, 0.3]"),
            ("significance", 0.0, 20.0, False, "(0, 20]"),
            ("jump", 0.0, 1.0, False, "(0, 1]"),
        )
        for name, low, high, closed, allowed in limits:
            value = getattr(self, name)
            if not _in(value, low, high, closed):
                raise ValueError(f"ProbeParams.{name} must be a finite number in {allowed}, got {value!r}")


@dataclass(frozen=True, slots=True)
class _Half:
    """Averages of one dither half: slip, 1; tire torque, N m; the variance of that mean, N^2 m^2."""

    slip: float
    torque: float
    torque_var: float


class _WheelProbe:
    """Dither phase, running sums of the current half, the last three halves and the offset of one wheel."""

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        self.start = math.nan
        self.sign = 1.0
        self.base = math.nan
        self.offset = 0.0
        self.z = math.nan
        self.halves: list[_Half] = []
        self._clear_sums()

    def _clear_sums(self) -> None:
        self.n = 0
        self.sum_slip = self.sum_t = self.sum_t2 = self.sum_u = self.sum_u2 = self.sum_ut = 0.0

    def add(self, u: float, slip: float, torque: float) -> None:
        """One sample at ``u`` s into the half."""
        self.n += 1
        self.sum_slip += slip
        self.sum_t += torque
        self.sum_t2 += torque * torque
        self.sum_u += u
        self.sum_u2 += u * u
        self.sum_ut += u * torque

    def close_half(self) -> None:
        """End the current half: keep its averages (none if it had under 3 samples) and restart the sums."""
        n = self.n
        if n >= 3:
            mean = self.sum_t / n
            # Scatter about the half's own linear trend: a drift of speed and load is not noise.
            s_uu = self.sum_u2 - self.sum_u * self.sum_u / n
            s_ut = self.sum_ut - self.sum_u * self.sum_t / n
            s_tt = self.sum_t2 - self.sum_t * mean
            residual = max(s_tt - (s_ut * s_ut / s_uu if s_uu > 0.0 else 0.0), 0.0) / (n - 2)
            self.halves = [*self.halves[-2:], _Half(self.sum_slip / n, mean, residual / n)]
        else:
            self.halves = []
        self._clear_sums()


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
        """Torque difference over its standard error at the last comparison of ``wheel`` (NaN: none yet)."""
        return self._wheels[wheel].z

    def stop(self, wheel: int) -> None:
        """The wheel is not regulating (fallback, released, pilot, locked): forget its halves and offset."""
        self._wheels[wheel].clear()

    def setpoint(self, wheel: int, time: float, base: float, slip: float, torque: float) -> float:
        """Set point of ``wheel`` at sim time ``time`` (s): ``base`` + offset + dither, 1 (not clipped).

        ``slip`` (measured, 1) and ``torque`` (tire torque r F^_x, N m) are this step's, the answer of
        the tire to the set points so far; non-finite ones are left out of the averages.
        """
        p = self.params
        w = self._wheels[wheel]
        if math.isfinite(w.base) and abs(base - w.base) > p.jump:
            w.clear()
        w.base = base
        elapsed = time - w.start
        if not math.isfinite(w.start):
            w.start = time
        elif elapsed >= p.half_period - TIME_TOLERANCE:
            w.close_half()
            self._compare(w)
            w.start, w.sign = time, -w.sign
        elif elapsed >= p.settle * p.half_period - TIME_TOLERANCE and math.isfinite(slip) and math.isfinite(torque):
            w.add(elapsed, slip, torque)
        return base + w.offset + w.sign * p.amplitude * base

    def _compare(self, w: _WheelProbe) -> None:
        """Compare the middle of the last three halves with its neighbours; move the offset if significant."""
        if len(w.halves) < 3:
            return
        p = self.params
        before, mid, after = w.halves
        d_slip = mid.slip - 0.5 * (before.slip + after.slip)
        if abs(d_slip) < 0.25 * p.amplitude * w.base:
            return  # the slip did not follow the dither: nothing was probed
        d_torque = mid.torque - 0.5 * (before.torque + after.torque)
        se = math.sqrt(mid.torque_var + 0.25 * (before.torque_var + after.torque_var))
        w.z = d_torque / se if se > 0.0 else math.copysign(math.inf, d_torque)
        if abs(w.z) > p.significance:
            up = (d_torque > 0.0) == (d_slip > 0.0)
            step = p.step * w.base if up else -p.step * w.base
            w.offset = min(max(w.offset + step, -p.max_offset), p.max_offset)
