r"""Tire evidence on the optimal slip: bounds on lambda* from the slope of friction against slip.

The network's window of 15 pairs spans about 0.0002 of slip when the wheel is regulated: one
point of the curve, through which the training family has one curve, so off that family the
estimate is wrong with a tiny sigma (docs/estimator.md). A longer record of the same
reconstructed pairs can say more when the slip moves, as it does under the controller's ``probe``
dither or in a transient: on a unimodal friction curve, friction that rises with slip over a slip
range means the peak lies above the range's lower edge, friction that falls means it lies below
its upper edge. Neither statement needs the curve's law, which is what makes them hold off the
family.

Per wheel the pairs of the last ``horizon`` seconds are averaged in blocks of ``block`` seconds
(the reconstruction's matched low-pass correlates pairs over its 2 tau = 20 ms lag, so block means
are the nearly independent samples), and the block means are fitted, by least squares,

.. math::

    \mu = c_0 + c_1 t + g \lambda,

the time term taking up a slow drift of friction with speed and load. When the block slips
spread by at least ``min_spread`` and ``|g|`` exceeds ``significance`` standard errors, the fit
gives a bound: g > 0, lambda* > the lowest block slip; g < 0, lambda* < the highest. Bounds are
kept for ``memory`` seconds and forgotten at once when the estimate jumps by more than ``jump``
(another surface, whose news also empties the record), when the friction moves by more than
``level_change`` from where the bound was found (another surface the estimate follows in smaller
steps; blocks at another level are left out of the fit), or when a new bound contradicts a kept one.
The estimate is *contradicted* when it lies outside the kept bounds by more than ``margin`` of
itself: the tire says the peak is elsewhere, whatever sigma says. (A bound is an edge of block
slips, a dither's edge when the probe runs: an estimate just beside it is within that resolution.)

A false significant slope near the peak does no harm: the peak is then inside the spanned range,
which the bound (an edge of that range) still contains. A slope can only mislead when it is both
significant and of the wrong sign, which a unimodal curve with the peak outside the range makes
unlikely, or when friction changes within the horizon faster than the time term follows (a
surface change: the estimate's jump, one tick after the window fills, clears the bounds).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from ebrake_common.checks import check_number
from ebrake_common.slope_fit import slope_and_z

PARAMETER_TABLE = (
    ("horizon", "record of pairs fitted at each tick, s", 0.0, 2.0),
    ("block", "blocks the pairs are averaged over, s (at most horizon / 4)", 0.0, 0.5),
    ("significance", "standard errors the friction slope must exceed to bound lambda*, 1", 0.0, 20.0),
    ("min_spread", "standard deviation of the block slips below which the fit says nothing, 1", 0.0, 0.1),
    ("memory", "how long a bound on lambda* is kept, s", 0.0, 10.0),
    ("jump", "change of the estimate between ticks that forgets the bounds and the record, 1", 0.0, 1.0),
    ("level_change", "relative change of friction that forgets a bound (another surface), 1", 0.0, 1.0),
    ("margin", "fraction of the estimate by which it must lie outside the bounds to be contradicted, 1", 0.0, 1.0),
)
"""The node's ``evidence.*`` parameters: field of :class:`PeakEvidenceParams`, description, declared range."""


@dataclass(frozen=True)
class PeakEvidenceParams:
    """Horizon, blocks and decision rule of the tire evidence on lambda*.

    Parameters
    ----------
    horizon : float
        Length of the record fitted at each tick, s, in (0, 2]. The default 0.24 s is three
        half-periods of the controller's probe dither.
    block : float
        Length of the blocks the pairs are averaged over, s, in (0, horizon / 4].
    significance : float
        z: standard errors the fitted slope must exceed to give a bound, in (0, 20].
    min_spread : float
        Standard deviation of the block slips below which the fit says nothing, 1, in (0, 0.1].
    memory : float
        How long a bound is kept, s, in (0, 10].
    jump : float
        A change of the estimate by more than this between ticks forgets the bounds, 1, in (0, 1].
    level_change : float
        A bound is forgotten when the newest block's friction differs from the friction at which it
        was found by more than this fraction (another surface, which the estimate may follow in
        steps smaller than ``jump``), 1, in (0, 1].
    margin : float
        How far outside the bounds, as a fraction of itself, the estimate must lie to be
        contradicted, 1, in [0, 1).
    """

    horizon: float = 0.24
    block: float = 0.02
    significance: float = 3.0
    min_spread: float = 0.002
    memory: float = 2.0
    jump: float = 0.02
    level_change: float = 0.2
    margin: float = 0.05

    def __post_init__(self) -> None:
        owner = "PeakEvidenceParams"
        check_number(owner, "horizon", self.horizon, low=0.0, high=2.0, low_open=True, unit="s")
        check_number(owner, "block", self.block, low=0.0, high=self.horizon / 4.0, low_open=True, unit="s")
        check_number(owner, "significance", self.significance, low=0.0, high=20.0, low_open=True)
        check_number(owner, "min_spread", self.min_spread, low=0.0, high=0.1, low_open=True)
        check_number(owner, "memory", self.memory, low=0.0, high=10.0, low_open=True, unit="s")
        check_number(owner, "jump", self.jump, low=0.0, high=1.0, low_open=True)
        check_number(owner, "level_change", self.level_change, low=0.0, high=1.0, low_open=True)
        check_number(owner, "margin", self.margin, low=0.0, high=1.0, high_open=True)


@dataclass(frozen=True)
class PeakBounds:
    """What the tire says about lambda* at one tick.

    Attributes
    ----------
    low, high : float
        Kept bounds, lambda* in (low, high), 1: 0 and 1 when the tire has said nothing.
    z : float
        Slope over its standard error of this tick's fit, NaN when the slip did not spread.
    contradicted : bool
        The estimate lies outside (low, high) by more than the margin.
    """

    low: float = 0.0
    high: float = 1.0
    z: float = math.nan
    contradicted: bool = False


class PeakEvidence:
    """One wheel's record of reconstructed pairs in blocks, and the bounds on lambda* they gave.

    Parameters
    ----------
    params : PeakEvidenceParams
        Horizon, blocks and decision rule.
    """

    def __init__(self, params: PeakEvidenceParams) -> None:
        self.params = params
        self.clear()

    def push(self, time: float, slip: float, friction: float) -> None:
        """One reconstructed pair at sim time ``time`` (s); pairs must come in time order."""
        if not math.isfinite(self._open_start):
            self._open_start = time
        elif time - self._open_start >= self.params.block - 1e-9:
            self._close_block()
            self._open_start = time
        s = self._open
        s[0] += 1.0
        s[1] += time
        s[2] += slip
        s[3] += friction

    def clear(self) -> None:
        """Forget the record and the bounds (a new run, or the wheel stopped giving pairs)."""
        self._blocks: deque[tuple[float, float, float]] = deque(maxlen=round(self.params.horizon / self.params.block))
        """Closed blocks, oldest first: mean time (s), mean slip, mean friction."""
        self._open = [0.0, 0.0, 0.0, 0.0]
        """Count and sums of time, slip and friction of the block being filled."""
        self._open_start = math.nan
        self._low: tuple[float, float, float] | None = None
        """(bound, sim time and block friction when it was found) of the kept lower bound, if any."""
        self._high: tuple[float, float, float] | None = None
        self._estimate = math.nan

    def update(self, time: float, estimate: float) -> PeakBounds:
        """Fit the record at sim time ``time`` (s), keep what it says, and judge ``estimate`` (lambda*, 1)."""
        p = self.params
        if math.isfinite(self._estimate) and math.isfinite(estimate) and abs(estimate - self._estimate) > p.jump:
            # Another surface by the estimator's news: the record and what it said belong to the old one.
            self._low = self._high = None
            self._blocks.clear()
        self._estimate = estimate
        level = self._blocks[-1][2] if self._blocks else math.nan
        for name in ("_low", "_high"):
            kept = getattr(self, name)
            if kept is not None and not (
                time - kept[1] <= p.memory and abs(level - kept[2]) <= p.level_change * abs(kept[2])
            ):
                setattr(self, name, None)
        z = self._fit(time)
        low = self._low[0] if self._low is not None else 0.0
        high = self._high[0] if self._high is not None else 1.0
        slack = p.margin * abs(estimate)
        contradicted = math.isfinite(estimate) and not low - slack < estimate < high + slack
        return PeakBounds(low, high, z, contradicted)

    def _close_block(self) -> None:
        n, t, lam, mu = self._open
        if n > 0:
            self._blocks.append((t / n, lam / n, mu / n))
        self._open = [0.0, 0.0, 0.0, 0.0]

    def _fit(self, time: float) -> float:
        """Fit mu = c0 + c1 t + g lambda over the blocks; keep a bound when g is significant; return z."""
        p = self.params
        if not self._blocks:
            return math.nan
        level = self._blocks[-1][2]
        # Blocks at another friction level are another surface's: they would fake a slope.
        blocks = [
            b for b in self._blocks if time - b[0] <= p.horizon and abs(b[2] - level) <= p.level_change * abs(level)
        ]
        n = len(blocks)
        if n < max(4, self._blocks.maxlen // 2):
            return math.nan
        ts, lams, mus = zip(*blocks, strict=True)
        t0, l0, m0 = sum(ts) / n, sum(lams) / n, sum(mus) / n
        s_tt = sum((t - t0) ** 2 for t in ts)
        s_ll = sum((x - l0) ** 2 for x in lams)
        if s_ll / n < p.min_spread**2:
            return math.nan
        s_tl = sum((t - t0) * (x - l0) for t, x in zip(ts, lams, strict=True))
        s_tm = sum((t - t0) * (m - m0) for t, m in zip(ts, mus, strict=True))
        s_lm = sum((x - l0) * (m - m0) for x, m in zip(lams, mus, strict=True))
        s_mm = sum((m - m0) ** 2 for m in mus)
        fit = slope_and_z(n, s_tt, s_tl, s_ll, s_tm, s_lm, s_mm)
        if fit is None:
            return math.nan
        g, z = fit
        if abs(z) > p.significance:
            self._keep(time, g > 0.0, min(lams) if g > 0.0 else max(lams), mus[-1])
        return z

    def _keep(self, time: float, is_low: bool, bound: float, level: float) -> None:
        """Keep a new bound found at friction ``level``; a kept bound on the other side that it contradicts goes."""
        if is_low:
            if self._high is not None and bound >= self._high[0]:
                self._high = None
            if self._low is None or bound >= self._low[0] or time - self._low[1] > self.params.memory / 2:
                self._low = (bound, time, level)
        else:
            if self._low is not None and bound <= self._low[0]:
                self._low = None
            if self._high is None or bound <= self._high[0] or time - self._high[1] > self.params.memory / 2:
                self._high = (bound, time, level)
