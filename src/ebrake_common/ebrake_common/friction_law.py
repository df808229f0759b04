"""What every tire-road friction law offers, and the grid argmax that checks a law's peak.

A law is a static curve mu(lambda) of the longitudinal slip lambda in [0, 1] (dimensionless).
The estimator's evaluation and the plant take any object with this interface:
:class:`~ebrake_common.friction.Burckhardt`, :class:`~ebrake_sim.magic_formula.Pacejka`,
:class:`~ebrake_sim.kiencke.Kiencke`. A law may also offer ``scalar_source()``, its scalar mu and
slope as statements (:class:`ScalarSource`) with their coefficients, which the plant writes inline
(Burckhardt does); the plant calls any other law's ``scalar_functions``.
"""

from __future__ import annotations

import functools
import math
import textwrap
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

GRID_POINTS = 4001
"""Points of the slip grid on [0, 1] that :func:`grid_peak` and the laws' physical checks use."""


@runtime_checkable
class FrictionLaw(Protocol):
    """A static friction curve mu(lambda) with a single peak on slip [0, 1]."""

    def mu(self, slip: ArrayLike) -> np.ndarray | float:
        """Friction coefficient at ``slip`` (dimensionless, numpy-vectorised)."""
        ...

    def dmu_dslip(self, slip: ArrayLike) -> np.ndarray | float:
        """Slope d mu / d lambda at ``slip`` (dimensionless, numpy-vectorised)."""
        ...

    @property
    def optimal_slip(self) -> float:
        """Slip lambda* of the friction peak, in (0, 1]."""
        ...

    @property
    def peak_friction(self) -> float:
        """Friction mu* = mu(lambda*), dimensionless."""
        ...

    @property
    def has_interior_peak(self) -> bool:
        """False for a law that rises up to lambda = 1 (ice), whose lambda* is the end of the range."""
        ...

    def scalar_functions(self) -> tuple[Callable[[float], float], Callable[[float], float]]:
        """(mu, |d mu / d lambda|) of one float, for the plant's inner loop.

        mu is extended to negative slip as an odd function, mu(-lambda) = -mu(lambda) (a wheel
        faster than the ground); both use only :mod:`math`.
        """
        ...


@dataclass(frozen=True)
class ScalarSource:
    """A law's scalar mu and |d mu / d lambda| as Python statements, for code that writes them inline.

    The plant's generated right-hand side (``plant_rhs``) writes these statements where it evaluates
    the friction instead of calling a function (CPython's calls are costly next to this arithmetic),
    and :meth:`functions` compiles the same statements into the law's ``scalar_functions``, so the
    scalar law is written once. The statements name the slip
    ``{lam}``, their outputs ``{mu}`` and ``{slope}``, a value the first set may keep for the second
    ``{aux}``, and each coefficient ``{name}``; they may call ``exp`` (:func:`math.exp`).

    Attributes
    ----------
    mu : str
        Statements that set ``{mu}`` to mu({lam}), odd in lambda, and may set ``{aux}``.
    abs_slope : str
        Statements that, after those of ``mu`` at the same slip, set ``{slope}`` to
        |d mu / d lambda| at ``{lam}``.
    coefficients : tuple of str
        Names of the coefficients the statements read.
    """

    mu: str
    abs_slope: str
    coefficients: tuple[str, ...]

    def functions(self, values: tuple[float, ...]) -> tuple[Callable[[float], float], Callable[[float], float]]:
        """(mu, |d mu / d lambda|) of one float, with the coefficients ``values`` (in ``coefficients`` order)."""
        return _compile(self)(math.exp, *values)


@functools.cache
def _compile(source: ScalarSource) -> Callable[..., tuple[Callable[[float], float], Callable[[float], float]]]:
    """The factory ``make(exp, *coefficients) -> (mu, abs_slope)`` of ``source``'s statements."""
    names = {"lam": "lam", "mu": "mu", "slope": "slope", "aux": "aux"} | {c: c for c in source.coefficients}
    mu = textwrap.indent(source.mu.format(**names), " " * 8)
    slope = textwrap.indent(source.abs_slope.format(**names), " " * 8)
    text = (
        f"def make({', '.join(('exp', *source.coefficients))}):\n"
        f"    def mu_of(lam):\n{mu}\n        return mu\n"
        f"    def abs_slope_of(lam):\n{mu}\n{slope}\n        return slope\n"
        "    return mu_of, abs_slope_of\n"
    )
    namespace: dict = {}
    exec(compile(text, f"<scalar law {', '.join(source.coefficients)}>", "exec"), namespace)
    return namespace["make"]


def grid_peak(mu: Callable[[np.ndarray], np.ndarray], points: int = GRID_POINTS) -> tuple[float, float]:
    """Argmax and maximum of a vectorised ``mu`` over slip [0, 1], refined by a parabola.

    A uniform grid of ``points`` values, then the vertex of the parabola through the best grid point
    and its neighbours (an interior maximum is then located far below the grid step); a maximum at
    an end of the range is returned there.

    Parameters
    ----------
    mu : callable
        Friction as a function of an array of slips, dimensionless.
    points : int
        Grid size, >= 3.

    Returns
    -------
    tuple of float
        (lambda*, mu*), dimensionless.
    """
    if points < 3:
        raise ValueError(f"grid_peak.points must be an integer >= 3, got {points!r}")
    grid = np.linspace(0.0, 1.0, points)
    values = np.asarray(mu(grid), dtype=float)
    best = int(np.argmax(values))
    if best in (0, points - 1):
        return float(grid[best]), float(values[best])
    left, mid, right = values[best - 1 : best + 2]
    curvature = left - 2.0 * mid + right
    offset = 0.5 * (left - right) / curvature if curvature < 0.0 else 0.0
    slip = float(grid[best] + offset * (grid[1] - grid[0]))
    return slip, float(np.asarray(mu(np.array([slip])))[0])
