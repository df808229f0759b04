"""Burckhardt tire-road friction model, the paper's reference roads and the standard Burckhardt table."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ebrake_common.friction_law import ScalarSource

SCALAR_SOURCE = ScalarSource(
    mu="""\
if {lam} >= 0.0:
    {aux} = exp({nb2} * {lam})
    {mu} = {b1} * (1.0 - {aux}) - {b3} * {lam}
else:
    {aux} = exp(-({nb2} * {lam}))
    {mu} = {b1} * ({aux} - 1.0) - {b3} * {lam}""",
    abs_slope="""\
{slope} = {b12} * {aux} - {b3}
if {slope} < 0.0:
    {slope} = -{slope}""",
    coefficients=("b1", "nb2", "b3", "b12"),
)
"""The scalar Burckhardt law, odd in lambda: mu = b1 (1 - exp(-b2 lambda)) - b3 lambda for lambda >= 0, and
|d mu / d lambda| = |b1 b2 exp(-b2 |lambda|) - b3| from the exponential kept in ``aux`` (nb2 = -b2, b12 = b1 b2)."""


@dataclass(frozen=True)
class Burckhardt:
    """Static Burckhardt friction curve mu(lambda) = b1 (1 - exp(-b2 lambda)) - b3 lambda.

    The paper's eq. (4) prints the exponent without its minus sign; the
    model of Burckhardt (1993) and Kiencke & Nielsen has it, and only with it
    does the curve have the single peak the paper describes.

    The curve is concave, zero at lambda = 0, and peaks at lambda* = ln(b1 b2 / b3) / b2. A curve
    is accepted only if it is physical on slip [0, 1]: it rises from zero (b3 < b1 b2; otherwise
    the friction is negative for every slip > 0), it stays non-negative up to lambda = 1
    (mu(1) = b1 (1 - exp(-b2)) - b3 >= 0), and its peak is inside (0, 1). The one exception is
    b3 = 0 (the table's ice): the friction then rises up to lambda = 1, which is taken as its
    lambda* (:attr:`has_interior_peak` is False).

    Parameters
    ----------
    b1 : float
        Asymptotic friction level, dimensionless, > 0.
    b2 : float
        Initial slope shape, dimensionless, > 0.
    b3 : float
        Linear decay with slip, dimensionless, >= 0.
    """

    b1: float
    b2: float
    b3: float

    def __post_init__(self) -> None:
        for name, low in (("b1", 0.0), ("b2", 0.0)):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= low:
                raise ValueError(f"Burckhardt.{name} must be a finite number > {low}, got {value!r}")
        if not math.isfinite(self.b3) or self.b3 < 0.0:
            raise ValueError(f"Burckhardt.b3 must be a finite number >= 0, got {self.b3!r}")
        b1, b2, b3 = self.b1, self.b2, self.b3
        if b3 >= b1 * b2:
            raise ValueError(
                f"Burckhardt.b3 must be < b1 b2 = {b1 * b2!r} (else the friction is negative for every slip > 0),"
                f" got {b3!r}"
            )
        end = b1 * (1.0 - math.exp(-b2)) - b3
        if end < 0.0:
            raise ValueError(
                f"Burckhardt.b3 must be <= b1 (1 - exp(-b2)) = {b1 * (1.0 - math.exp(-b2))!r} (friction >= 0 up"
                f" to slip 1), got {b3!r}"
            )
        if b3 > 0.0 and b3 <= b1 * b2 * math.exp(-b2):
            raise ValueError(
                f"Burckhardt.b3 must be > b1 b2 exp(-b2) = {b1 * b2 * math.exp(-b2)!r} (a friction peak inside"
                f" slip (0, 1)) or exactly 0 (rising up to slip 1, as on ice), got {b3!r}"
            )

    def mu(self, slip: ArrayLike) -> np.ndarray | float:
        """Friction coefficient at slip ``slip`` (dimensionless, 0..1)."""
        lam = np.asarray(slip, dtype=float)
        value = self.b1 * (1.0 - np.exp(-self.b2 * lam)) - self.b3 * lam
        return float(value) if value.ndim == 0 else value

    def dmu_dslip(self, slip: ArrayLike) -> np.ndarray | float:
        """Slope d mu / d lambda at ``slip`` (dimensionless)."""
        lam = np.asarray(slip, dtype=float)
        value = self.b1 * self.b2 * np.exp(-self.b2 * lam) - self.b3
        return float(value) if value.ndim == 0 else value

    @property
    def has_interior_peak(self) -> bool:
        """True unless b3 = 0 (friction rising up to slip 1)."""
        return self.b3 > 0.0

    @property
    def optimal_slip(self) -> float:
        """Slip lambda* at the friction peak: ln(b1 b2 / b3) / b2, or 1 when b3 = 0."""
        if self.b3 == 0.0:
            return 1.0
        return math.log(self.b1 * self.b2 / self.b3) / self.b2

    @property
    def peak_friction(self) -> float:
        """Friction mu* at the peak, dimensionless."""
        return float(self.mu(self.optimal_slip))

    def scalar_source(self) -> tuple[ScalarSource, tuple[float, float, float, float]]:
        """:data:`SCALAR_SOURCE` and its coefficients (b1, -b2, b3, b1 b2), for code that writes it inline."""
        return SCALAR_SOURCE, (self.b1, -self.b2, self.b3, self.b1 * self.b2)

    def scalar_functions(self) -> tuple[Callable[[float], float], Callable[[float], float]]:
        """(mu, |d mu / d lambda|) of one float, mu odd in lambda (see ``FrictionLaw``): :data:`SCALAR_SOURCE`."""
        return SCALAR_SOURCE.functions(self.scalar_source()[1])


ROADS: dict[str, Burckhardt] = {
    "dry": Burckhardt(1.2801, 23.99, 0.52),
    "wet": Burckhardt(0.857, 33.822, 0.347),
    "snow": Burckhardt(0.1946, 94.129, 0.0646),
}
"""The paper's reference roads (section II-A): asphalt dry, asphalt wet, snow."""

TABLE_ROADS: dict[str, Burckhardt] = {
    "asphalt_dry": Burckhardt(1.2801, 23.99, 0.52),
    "asphalt_wet": Burckhardt(0.857, 33.822, 0.347),
    "concrete_dry": Burckhardt(1.1973, 25.168, 0.5373),
    "cobblestone_dry": Burckhardt(1.3713, 6.4565, 0.6691),
    "cobblestone_wet": Burckhardt(0.4004, 33.708, 0.1204),
    "snow": Burckhardt(0.1946, 94.129, 0.0646),
    "ice": Burckhardt(0.05, 306.39, 0.0),
}
"""The standard Burckhardt table (Kiencke & Nielsen, *Automotive Control Systems*, 2nd ed., Springer 2005).

Asphalt dry and wet and snow are the paper's ``dry``, ``wet``, ``snow``. Ice has c3 = 0: its
friction rises up to slip 1 with no interior peak, so its lambda* is 1 (the end of the slip
range) and :attr:`Burckhardt.has_interior_peak` is False; leave it out of any lambda* statistic.
"""


def road(name: str) -> Burckhardt:
    """A named road (case-insensitive): a paper road (``dry``, ``wet``, ``snow``) or a ``TABLE_ROADS`` name."""
    key = name.lower()
    found = ROADS.get(key) or TABLE_ROADS.get(key)
    if found is None:
        raise ValueError(f"surface must be one of {sorted(set(ROADS) | set(TABLE_ROADS))}, got {name!r}")
    return found
