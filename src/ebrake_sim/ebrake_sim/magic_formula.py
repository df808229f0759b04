"""Pacejka's magic formula for the longitudinal friction curve, and its typical coefficients per road."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ebrake_common.checks import check_number

MAX_PEAK = 2.0
"""Largest accepted peak friction D, dimensionless (tire-road friction stays well below it)."""


@dataclass(frozen=True)
class Pacejka:
    """Magic formula mu(lambda) = D sin(C atan(B lambda - E (B lambda - atan(B lambda)))).

    Pacejka, *Tire and Vehicle Dynamics* (3rd ed., Butterworth-Heinemann 2012), ch. 4. With
    x = B lambda and phi(x) = x - E (x - atan x), increasing in x for E <= 1, the friction
    peaks where C atan(phi) = pi / 2, so mu* = D and lambda* solves phi(B lambda*) =
    tan(pi / (2 C)); for E = 0 that is B lambda* = tan(pi / (2 C)). lambda* is found by
    bisection on phi (to the last bit), at construction.

    Accepted only if physical on slip [0, 1]: a peak inside (0, 1) (C > 1 and lambda* < 1) and
    no negative friction up to slip 1 (C atan(phi(B)) <= pi).

    Parameters
    ----------
    stiffness : float
        Stiffness factor B, dimensionless, > 0.
    shape : float
        Shape factor C, dimensionless, > 1 (C <= 1 gives no peak).
    peak : float
        Peak factor D = mu*, dimensionless, in (0, MAX_PEAK].
    curvature : float
        Curvature factor E, dimensionless, <= 1 (E > 1 makes phi non-monotone).
    """

    stiffness: float
    shape: float
    peak: float
    curvature: float

    def __post_init__(self) -> None:
        owner = "Pacejka"
        check_number(owner, "stiffness", self.stiffness, low=0.0, low_open=True)
        check_number(owner, "shape", self.shape, low=1.0, low_open=True)
        check_number(owner, "peak", self.peak, low=0.0, high=MAX_PEAK, low_open=True)
        check_number(owner, "curvature", self.curvature, high=1.0)
        target = math.tan(math.pi / (2.0 * self.shape))
        at_end = self._phi(self.stiffness)
        if at_end <= target:
            raise ValueError(
                f"Pacejka.stiffness must put the friction peak inside slip (0, 1): B lambda - E (B lambda -"
                f" atan(B lambda)) must reach tan(pi / (2 C)) = {target!r} before slip 1, got {at_end!r} at slip 1"
                f" (B = {self.stiffness!r}, C = {self.shape!r}, E = {self.curvature!r})"
            )
        if self.shape > 2.0 and at_end > math.tan(math.pi / self.shape):
            raise ValueError(
                f"Pacejka.shape must keep the friction >= 0 up to slip 1 (C atan(phi(B)) <= pi), got C ="
                f" {self.shape!r} with phi(B) = {at_end!r}"
            )
        object.__setattr__(self, "_optimal_slip", self._solve_peak(target))

    def _phi(self, x: float) -> float:
        return x - self.curvature * (x - math.atan(x))

    def _solve_peak(self, target: float) -> float:
        lo, hi = 0.0, 1.0
        while True:
            mid = 0.5 * (lo + hi)
            if mid <= lo or mid >= hi:
                return hi
            if self._phi(self.stiffness * mid) < target:
                lo = mid
            else:
                hi = mid

    def mu(self, slip: ArrayLike) -> np.ndarray | float:
        """Friction coefficient at ``slip`` (dimensionless, 0..1)."""
        x = self.stiffness * np.asarray(slip, dtype=float)
        value = self.peak * np.sin(self.shape * np.arctan(x - self.curvature * (x - np.arctan(x))))
        return float(value) if value.ndim == 0 else value

    def dmu_dslip(self, slip: ArrayLike) -> np.ndarray | float:
        """Slope d mu / d lambda at ``slip`` (dimensionless)."""
        b, c, e = self.stiffness, self.shape, self.curvature
        x = b * np.asarray(slip, dtype=float)
        phi = x - e * (x - np.arctan(x))
        dphi = 1.0 - e + e / (1.0 + x * x)
        value = self.peak * np.cos(c * np.arctan(phi)) * c / (1.0 + phi * phi) * dphi * b
        return float(value) if value.ndim == 0 else value

    @property
    def has_interior_peak(self) -> bool:
        """Always True (checked at construction)."""
        return True

    @property
    def optimal_slip(self) -> float:
        """Slip lambda* at the peak, where phi(B lambda*) = tan(pi / (2 C))."""
        return self._optimal_slip  # type: ignore[attr-defined]

    @property
    def peak_friction(self) -> float:
        """Friction at the peak, D (the sine reaches 1 there), dimensionless."""
        return float(self.mu(self.optimal_slip))

    def scalar_functions(self) -> tuple[Callable[[float], float], Callable[[float], float]]:
        """(mu, |d mu / d lambda|) of one float, mu odd in lambda (see ``FrictionLaw``)."""
        b, c, d, e = self.stiffness, self.shape, self.peak, self.curvature
        atan, sin, cos = math.atan, math.sin, math.cos

        def mu(lam: float) -> float:
            x = b * lam  # every term is odd in x, so the formula is odd in lambda as written
            return d * sin(c * atan(x - e * (x - atan(x))))

        def abs_slope(lam: float) -> float:
            x = b * lam
            phi = x - e * (x - atan(x))
            slope = d * cos(c * atan(phi)) * c / (1.0 + phi * phi) * (1.0 - e + e / (1.0 + x * x)) * b
            return slope if slope >= 0.0 else -slope

        return mu, abs_slope


MAGIC_FORMULA_ROADS: dict[str, Pacejka] = {
    "mf_dry": Pacejka(10.0, 1.9, 1.0, 0.97),
    "mf_wet": Pacejka(12.0, 2.3, 0.82, 1.0),
    "mf_snow": Pacejka(5.0, 2.0, 0.3, 1.0),
    "mf_ice": Pacejka(4.0, 2.0, 0.1, 1.0),
}
"""Typical magic-formula coefficients (B, C, D, E) per surface: dry tarmac, wet tarmac, snow, ice.

From the MathWorks Simscape Driveline documentation, *Tire-Road Interaction (Magic Formula)*
block, table of typical coefficients (after Pacejka). The estimator never saw this law.
"""
