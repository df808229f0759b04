"""Kiencke's rational friction law mu(lambda) = k_s lambda / (c1 lambda^2 + c2 lambda + 1)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ebrake_common.checks import check_number
from ebrake_sim.magic_formula import MAX_PEAK


@dataclass(frozen=True)
class Kiencke:
    """Kiencke's model of the friction curve: mu(lambda) = k_s lambda / (c1 lambda^2 + c2 lambda + 1).

    U. Kiencke, *Realtime estimation of adhesion characteristic between tyres and road*, IFAC
    World Congress 1993; also Kiencke & Nielsen, *Automotive Control Systems*. k_s is the slope at
    zero slip. The peak is in closed form: lambda* = 1 / sqrt(c1), mu* = k_s / (2 sqrt(c1) + c2);
    :meth:`from_peak` builds the curve from (k_s, lambda*, mu*). Past the peak the friction falls
    as 1 / lambda, more slowly than a Burckhardt curve of the same peak.

    Accepted only if physical on slip [0, 1]: the peak inside (0, 1) (c1 > 1), a denominator that
    stays positive (c2 > -2 sqrt(c1), so mu >= 0), and mu* <= MAX_PEAK.

    Parameters
    ----------
    slope : float
        k_s, d mu / d lambda at zero slip, dimensionless, > 0.
    c1 : float
        Quadratic coefficient, dimensionless, > 1.
    c2 : float
        Linear coefficient, dimensionless, > -2 sqrt(c1).
    """

    slope: float
    c1: float
    c2: float

    def __post_init__(self) -> None:
        check_number("Kiencke", "slope", self.slope, low=0.0, low_open=True)
        check_number("Kiencke", "c1", self.c1, low=1.0, low_open=True)
        check_number("Kiencke", "c2", self.c2, low=-2.0 * math.sqrt(self.c1), low_open=True)
        if self.peak_friction > MAX_PEAK:
            raise ValueError(
                f"Kiencke.slope must give a peak friction k_s / (2 sqrt(c1) + c2) <= {MAX_PEAK}, got"
                f" {self.peak_friction!r} (k_s = {self.slope!r})"
            )

    @classmethod
    def from_peak(cls, slope: float, optimal_slip: float, peak_friction: float) -> Kiencke:
        """The curve with slope k_s at zero slip and its peak at (lambda*, mu*).

        Raises
        ------
        ValueError
            lambda* outside (0, 1), mu* outside (0, MAX_PEAK] or k_s <= 0; the message names the
            field (any such triple gives c2 = k_s / mu* - 2 / lambda* > -2 sqrt(c1)).
        """
        owner = "Kiencke.from_peak"
        check_number(owner, "optimal_slip", optimal_slip, low=0.0, high=1.0, low_open=True, high_open=True)
        check_number(owner, "peak_friction", peak_friction, low=0.0, high=MAX_PEAK, low_open=True)
        check_number(owner, "slope", slope, low=0.0, low_open=True)
        return cls(slope, 1.0 / optimal_slip**2, slope / peak_friction - 2.0 / optimal_slip)

    def mu(self, slip: ArrayLike) -> np.ndarray | float:
        """Friction coefficient at ``slip`` (dimensionless, 0..1)."""
        lam = np.asarray(slip, dtype=float)
        value = self.slope * lam / ((self.c1 * lam + self.c2) * lam + 1.0)
        return float(value) if value.ndim == 0 else value

    def dmu_dslip(self, slip: ArrayLike) -> np.ndarray | float:
        """Slope d mu / d lambda = k_s (1 - c1 lambda^2) / (c1 lambda^2 + c2 lambda + 1)^2."""
        lam = np.asarray(slip, dtype=float)
        den = (self.c1 * lam + self.c2) * lam + 1.0
        value = self.slope * (1.0 - self.c1 * lam * lam) / (den * den)
        return float(value) if value.ndim == 0 else value

    @property
    def has_interior_peak(self) -> bool:
        """Always True (c1 > 1)."""
        return True

    @property
    def optimal_slip(self) -> float:
        """lambda* = 1 / sqrt(c1)."""
        return 1.0 / math.sqrt(self.c1)

    @property
    def peak_friction(self) -> float:
        """mu* = k_s / (2 sqrt(c1) + c2), dimensionless."""
        return self.slope / (2.0 * math.sqrt(self.c1) + self.c2)

    def scalar_functions(self) -> tuple[Callable[[float], float], Callable[[float], float]]:
        """(mu, |d mu / d lambda|) of one float, mu odd in lambda (see ``FrictionLaw``)."""
        ks, c1, c2 = self.slope, self.c1, self.c2

        def mu(lam: float) -> float:
            a = lam if lam >= 0.0 else -lam
            value = ks * a / ((c1 * a + c2) * a + 1.0)
            return value if lam >= 0.0 else -value

        def abs_slope(lam: float) -> float:
            a = lam if lam >= 0.0 else -lam
            den = (c1 * a + c2) * a + 1.0
            slope = ks * (1.0 - c1 * a * a) / (den * den)
            return slope if slope >= 0.0 else -slope

        return mu, abs_slope


KIENCKE_ROADS: dict[str, Kiencke] = {
    "kiencke_dry": Kiencke.from_peak(25.0, 0.12, 1.0),
    "kiencke_wet": Kiencke.from_peak(20.0, 0.08, 0.6),
}
"""Two Kiencke curves for off-family tests, chosen (an assumption, not a published fit) with peaks
near those of dry and wet asphalt and a softer fall past the peak."""
