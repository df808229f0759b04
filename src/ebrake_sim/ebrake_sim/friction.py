"""Burckhardt tire-road friction model and the paper's reference roads."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike


@dataclass(frozen=True)
class Burckhardt:
    """Static Burckhardt friction curve mu(lambda) = b1 (1 - exp(-b2 lambda)) - b3 lambda.

    The paper's eq. (4) prints the exponent without its minus sign; the
    model of Burckhardt (1993) and Kiencke & Nielsen has it, and only with it
    does the curve have the single peak the paper describes.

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
    def optimal_slip(self) -> float:
        """Slip lambda* at the friction peak: ln(b1 b2 / b3) / b2 (1 when b3 = 0 or no interior peak)."""
        if self.b3 == 0.0 or self.b1 * self.b2 <= self.b3:
            return 1.0 if self.b3 == 0.0 else 0.0
        return min(math.log(self.b1 * self.b2 / self.b3) / self.b2, 1.0)

    @property
    def peak_friction(self) -> float:
        """Friction mu* at the peak, dimensionless."""
        return float(self.mu(self.optimal_slip))


ROADS: dict[str, Burckhardt] = {
    "dry": Burckhardt(1.2801, 23.99, 0.52),
    "wet": Burckhardt(0.857, 33.822, 0.347),
    "snow": Burckhardt(0.1946, 94.129, 0.0646),
}
"""The paper's reference roads (section II-A): asphalt dry, asphalt wet, snow."""


def road(name: str) -> Burckhardt:
    """Reference road by name (``dry``, ``wet`` or ``snow``, case-insensitive)."""
    try:
        return ROADS[name.lower()]
    except KeyError:
        raise ValueError(f"surface must be one of {sorted(ROADS)}, got {name!r}") from None
