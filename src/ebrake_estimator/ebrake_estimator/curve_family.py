"""The Burckhardt curves the estimator trains on: the paper's path through the three reference roads, and the
cube over a physical parameterisation (peak friction, optimal slip, shape)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ebrake_common.friction import ROADS, Burckhardt


def log_params(curve: Burckhardt) -> np.ndarray:
    """(ln b1, ln b2, ln b3) of ``curve``."""
    return np.log([curve.b1, curve.b2, curve.b3])


PATH_RECIPE: dict[str, Any] = {
    "roads": {name: asdict(ROADS[name]) for name in ("snow", "wet", "dry")},
    "below_snow": 0.5,
    "past_dry": 1.0,
    "corner": (2.0, 6.0, 0.7),
}
"""What the path knots are computed from: decimal inputs only, identical on every machine.

The knots themselves go through ``exp``/``log``, whose last bits depend on the CPU's
dispatch path, so provenance hashes this recipe and never the knots.
"""


def _path_knots() -> tuple[Burckhardt, ...]:
    snow, wet, dry = (log_params(ROADS[name]) for name in ("snow", "wet", "dry"))
    # Below snow the path goes on along the snow->wet direction (half a segment back, lambda* 0.040,
    # mu* 0.09: icy snow). Above dry it goes on along wet->dry for one more segment (lambda* 0.219,
    # mu* 1.70: stickier than any runway), so that dry lies inside the family and not at its edge, and
    # the family stays monotone in friction at every slip up to there. Then it turns towards the upper
    # corner of the authors' diagonal (2.0, 6.0, 0.7), which keeps mu* at 1.66 at lambda* 0.3 instead
    # of the mu* of 2.7 that the wet->dry direction reaches there.
    icy = snow - PATH_RECIPE["below_snow"] * (wet - snow)
    sticky = dry + PATH_RECIPE["past_dry"] * (dry - wet)
    knots = (icy, snow, wet, dry, sticky, np.log(PATH_RECIPE["corner"]))
    return tuple(Burckhardt(*(float(v) for v in np.exp(k))) for k in knots)


PATH_KNOTS: tuple[Burckhardt, ...] = _path_knots()
"""Knots of the exploration path, piecewise linear in (ln b1, ln b2, ln b3).

Icy snow, snow, wet, dry, "sticky" (one wet->dry segment past dry) and the high
corner. The optimal slip grows monotonically along the path from 0.040 to 0.474,
so every lambda* in that range names exactly one curve on it; up to the sticky
knot (lambda* 0.219) friction also grows along the path at every slip.
"""


def path_curve(position: float) -> Burckhardt:
    """Curve at ``position`` along the exploration path.

    Parameters
    ----------
    position : float
        Path coordinate in [0, len(PATH_KNOTS) - 1]; integer values are the knots
        (1 = snow, 2 = wet, 3 = dry, 4 = sticky).
    """
    last = len(PATH_KNOTS) - 1
    if not 0.0 <= position <= last:
        raise ValueError(f"path position must be in [0, {last}], got {position}")
    segment = min(int(position), last - 1)
    frac = position - segment
    lo, hi = log_params(PATH_KNOTS[segment]), log_params(PATH_KNOTS[segment + 1])
    return Burckhardt(*(float(v) for v in np.exp(lo + frac * (hi - lo))))


def curve_with_optimal_slip(lam_star: float) -> Burckhardt:
    """The path curve whose optimal slip is ``lam_star`` (bisection on the monotone path).

    Parameters
    ----------
    lam_star : float
        Optimal slip, dimensionless, within the path's range (0.040 .. 0.474).
    """
    lo, hi = 0.0, float(len(PATH_KNOTS) - 1)
    lo_star, hi_star = path_curve(lo).optimal_slip, path_curve(hi).optimal_slip
    if not lo_star <= lam_star <= hi_star:
        raise ValueError(f"lam_star must be in [{lo_star:.4f}, {hi_star:.4f}] on the path, got {lam_star}")
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if path_curve(mid).optimal_slip < lam_star:
            lo = mid
        else:
            hi = mid
    return path_curve(0.5 * (lo + hi))


EXCLUDED_ROADS: tuple[tuple[str, float, float, float], ...] = (
    ("asphalt_dry", 1.2801, 23.99, 0.52),
    ("asphalt_wet", 0.857, 33.822, 0.347),
    ("concrete_dry", 1.1973, 25.168, 0.5373),
    ("cobblestone_dry", 1.3713, 6.4565, 0.6691),
    ("cobblestone_wet", 0.4004, 33.708, 0.1204),
    ("snow", 0.1946, 94.129, 0.0646),
)
"""Roads of the standard Burckhardt table (Kiencke & Nielsen) kept out of the cube's curves, (name, b1, b2, b3).

Decimal settings, so they go into the provenance hash as written; ``ebrake_common.friction.TABLE_ROADS`` holds
the same roads (a test keeps the two equal). Ice (b3 = 0) has no interior peak and no lambda*, so it is
not a training target and needs no hole: it is an out-of-distribution probe of the evaluation.
"""


def physical_curve(peak_friction: float, optimal_slip: float, shape: float) -> Burckhardt:
    """The Burckhardt curve with peak friction mu*, optimal slip lambda* and shape x = b2 lambda*.

    From d mu / d lambda = 0 at lambda*: b3 = b1 b2 exp(-x), and mu* = b1 (1 - (1 + x) exp(-x)),
    so b1 = mu* / (1 - (1 + x) exp(-x)), b2 = x / lambda*, b3 = b1 b2 exp(-x).

    Parameters
    ----------
    peak_friction : float
        mu*, dimensionless, > 0.
    optimal_slip : float
        lambda*, dimensionless, in (0, 1).
    shape : float
        x = b2 lambda* (how sharp the peak is), dimensionless, > 0.
    """
    if not (math.isfinite(peak_friction) and peak_friction > 0.0):
        raise ValueError(f"peak_friction must be a finite number > 0, got {peak_friction!r}")
    if not 0.0 < optimal_slip < 1.0:
        raise ValueError(f"optimal_slip must be in (0, 1), got {optimal_slip!r}")
    if not (math.isfinite(shape) and shape > 0.0):
        raise ValueError(f"shape must be a finite number > 0, got {shape!r}")
    b1 = peak_friction / (1.0 - (1.0 + shape) * math.exp(-shape))
    b2 = shape / optimal_slip
    return Burckhardt(b1, b2, b1 * b2 * math.exp(-shape))


def physical_coordinates(curve: Burckhardt) -> tuple[float, float, float]:
    """(mu*, lambda*, x = b2 lambda*) of a curve with an interior peak (the inverse of :func:`physical_curve`)."""
    lam = curve.optimal_slip
    return curve.peak_friction, lam, curve.b2 * lam


@dataclass(frozen=True)
class CubeConfig:
    """Region of the friction cube the ``cube`` dataset draws its curves from.

    Curves are drawn log-uniformly in the physical coordinates (mu*, lambda*, x = b2 lambda*) of
    :func:`physical_curve` and kept only when valid: an interior peak in (0, 1) (true by
    construction), friction when locked mu(1) at least ``locked_ratio_min`` of mu* (real tires
    keep 0.5-0.9 of their peak when sliding; the table roads keep 0.6-0.8), and not within
    ``exclusion_radius`` of an excluded road.

    Parameters
    ----------
    peak_friction_min, peak_friction_max : float
        Range of mu*, dimensionless, 0 < min < max.
    optimal_slip_min, optimal_slip_max : float
        Range of lambda*, dimensionless, 0 < min < max < 1.
    shape_min, shape_max : float
        Range of x = b2 lambda*, dimensionless, 0 < min < max (the table roads span 2.6-5.7).
    locked_ratio_min : float
        Smallest accepted mu(1) / mu*, in [0, 1).
    excluded : tuple of (name, b1, b2, b3)
        Curves around which no curve is drawn (the table roads of :data:`EXCLUDED_ROADS`).
    exclusion_radius : float
        Half-width of the hole around each excluded curve: a curve is dropped when all three of
        |ln mu* - ln mu*_road|, |ln lambda* - ln lambda*_road|, |ln x - ln x_road| are below it, >= 0.
    """

    peak_friction_min: float = 0.1
    peak_friction_max: float = 1.6
    optimal_slip_min: float = 0.04
    optimal_slip_max: float = 0.5
    shape_min: float = 2.0
    shape_max: float = 7.0
    locked_ratio_min: float = 0.3
    excluded: tuple[tuple[str, float, float, float], ...] = EXCLUDED_ROADS
    exclusion_radius: float = 0.1

    def __post_init__(self) -> None:
        owner = "CubeConfig"
        ranges = (
            ("peak_friction_min", "peak_friction_max", math.inf),
            ("optimal_slip_min", "optimal_slip_max", 1.0),
            ("shape_min", "shape_max", math.inf),
        )
        for lo, hi, upper in ranges:
            a, b = getattr(self, lo), getattr(self, hi)
            if not (math.isfinite(a) and 0.0 < a < b < upper and math.isfinite(b)):
                raise ValueError(f"{owner}.{lo} and .{hi} must satisfy 0 < min < max < {upper}, got {a!r}, {b!r}")
        if not 0.0 <= self.locked_ratio_min < 1.0:
            raise ValueError(f"{owner}.locked_ratio_min must be in [0, 1), got {self.locked_ratio_min!r}")
        if not (math.isfinite(self.exclusion_radius) and self.exclusion_radius >= 0.0):
            raise ValueError(f"{owner}.exclusion_radius must be a finite number >= 0, got {self.exclusion_radius!r}")
        excluded = []
        for entry in self.excluded:
            try:
                name, b1, b2, b3 = entry
                curve = Burckhardt(float(b1), float(b2), float(b3))
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{owner}.excluded entries must be (name, b1, b2, b3), got {entry!r}: {exc}") from None
            if curve.b3 <= 0.0:
                raise ValueError(f"{owner}.excluded[{name!r}] has no interior peak (b3 = 0): nothing to exclude")
            excluded.append((str(name), float(b1), float(b2), float(b3)))
        # Stored artifacts hand back lists; keep the dataclass hashable and immutable.
        object.__setattr__(self, "excluded", tuple(excluded))

    def excluded_curves(self) -> dict[str, Burckhardt]:
        """The excluded roads by name."""
        return {name: Burckhardt(b1, b2, b3) for name, b1, b2, b3 in self.excluded}

    def distance(self, coordinates: np.ndarray, curve: Burckhardt) -> np.ndarray:
        """Chebyshev distance in log (mu*, lambda*, x) from the (M, 3) rows ``coordinates`` to ``curve``."""
        centre = np.log(physical_coordinates(curve))
        return np.abs(np.log(coordinates) - centre).max(axis=-1)

    def valid(self, coordinates: np.ndarray) -> np.ndarray:
        """Which of the (M, 3) (mu*, lambda*, x) rows are kept: plausible locked friction, outside every hole."""
        mu_star, lam_star, shape = (coordinates[:, i] for i in range(3))
        b1 = mu_star / (1.0 - (1.0 + shape) * np.exp(-shape))
        b2 = shape / lam_star
        b3 = b1 * b2 * np.exp(-shape)
        locked = b1 * (1.0 - np.exp(-b2)) - b3
        keep = locked >= self.locked_ratio_min * mu_star
        for curve in self.excluded_curves().values():
            keep &= self.distance(coordinates, curve) >= self.exclusion_radius
        return keep

    def draw(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """``count`` valid (mu*, lambda*, x) rows, log-uniform in the box, by rejection."""
        lo = np.log([self.peak_friction_min, self.optimal_slip_min, self.shape_min])
        hi = np.log([self.peak_friction_max, self.optimal_slip_max, self.shape_max])
        kept: list[np.ndarray] = []
        total = 0
        while total < count:
            batch = np.exp(rng.uniform(lo, hi, (max(2 * (count - total), 64), 3)))
            batch = batch[self.valid(batch)]
            kept.append(batch)
            total += batch.shape[0]
        return np.concatenate(kept)[:count]
