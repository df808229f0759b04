"""Training data for the optimal-slip MLP (section III-A): Burckhardt curves, windows, splits.

Curves explore the friction cube along one path through the three reference roads
(see :data:`PATH_KNOTS`), placed at evenly spaced optimal slips. Each curve is
sampled on a slip grid, copied once noise-free and once with additive white
Gaussian noise on the friction, and cut into windows of ``n`` pairs whose order is
shuffled inside the window. Train, validation and test sets are split by curve.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Literal

import numpy as np

from ebrake_common.friction import ROADS, Burckhardt
from ebrake_estimator.curve_family import (
    PATH_KNOTS,
    PATH_RECIPE,
    CubeConfig,
    curve_with_optimal_slip,
    log_params,
    physical_curve,
)

Split = Literal["train", "val", "test"]


@dataclass(frozen=True)
class DatasetConfig:
    """Settings of the windowed (slip, friction) dataset.

    Parameters
    ----------
    name : str
        Label of the configuration (``paper``, ``braking`` or a user name).
    lam_star_min, lam_star_max : float
        Range of optimal slips the curves are spread over, dimensionless, within
        the exploration path (0.0399 .. 0.4736), min < max. Up to the sticky
        knot (0.219) the family is monotone in friction at every slip; beyond
        it curves fold under their neighbours at low slip, so a window's level
        fits two different lambda* (see docs/estimator.md). ``paper`` stops at
        dry asphalt's 0.170, ``braking`` at 0.21, which puts dry inside the
        family: at the edge, the ambiguous low-slip windows of dry are pulled
        inward by any least-squares estimator.
    n_train, n_val, n_test : int
        Curves per split; the paper trains on 24. ``n_train >= 2``, the others >= 1.
        Ten validation curves, rather than a handful, so the calibration fitted on
        them transfers to other curves.
    spread : float
        Standard deviation of an independent Gaussian offset added to each of
        ln b1, ln b2, ln b3 of every curve (0 keeps the curves on the path), >= 0.
    sampler : {"consecutive", "span"}
        ``consecutive``: the paper's windows, every run of ``window`` consecutive
        points of a ``points`` grid on [0, 1]. ``span``: each window draws its
        slips uniformly inside a random slip interval (see ``span_min``).
    points : int
        Grid points on slip [0, 1] per curve (``consecutive``), >= window.
    window : int
        Pairs per window n, >= 2.
    noise_mu : float
        Standard deviation of the AWGN on friction in the noisy copy, dimensionless, >= 0.
    noise_slip : float
        Standard deviation of the AWGN on slip in the noisy copy, dimensionless, >= 0.
    windows_per_curve : int
        Windows per curve and copy for ``span`` (ignored by ``consecutive``), >= 1.
    slip_max : float
        Upper end of the window centres for ``span``, dimensionless, in (0, 1].
    span_min, span_max : float
        Range of the log-uniform slip width of a ``span`` window, 0 < min <= max <= 1.
    seed : int
        Seed of every random draw (curve offsets, noise, shuffles), >= 0.
    cube : CubeConfig or None
        When set, the curves are drawn over this region of the friction cube (``n_train``,
        ``n_val``, ``n_test`` curves, in that order from one stream) instead of placed along the
        path; ``lam_star_min``, ``lam_star_max`` and ``spread`` are then unused.
    """

    name: str = "paper"
    lam_star_min: float = 0.05
    lam_star_max: float = 0.17
    n_train: int = 24
    n_val: int = 10
    n_test: int = 10
    spread: float = 0.0
    sampler: Literal["consecutive", "span"] = "consecutive"
    points: int = 10_000
    window: int = 15
    noise_mu: float = 0.005
    noise_slip: float = 0.0
    windows_per_curve: int = 9_986
    slip_max: float = 0.4
    span_min: float = 0.0014
    span_max: float = 0.1
    seed: int = 0
    cube: CubeConfig | None = None

    def __post_init__(self) -> None:
        if isinstance(self.cube, dict):
            object.__setattr__(self, "cube", CubeConfig(**self.cube))
        lo, hi = PATH_KNOTS[0].optimal_slip, PATH_KNOTS[-1].optimal_slip
        if not lo <= self.lam_star_min < hi:
            raise ValueError(f"DatasetConfig.lam_star_min must be in [{lo:.4f}, {hi:.4f}), got {self.lam_star_min}")
        if not self.lam_star_min < self.lam_star_max <= hi:
            raise ValueError(
                f"DatasetConfig.lam_star_max must be in (lam_star_min = {self.lam_star_min}, {hi:.4f}], "
                f"got {self.lam_star_max}"
            )
        for field, low in (("n_train", 2), ("n_val", 1), ("n_test", 1), ("window", 2), ("windows_per_curve", 1)):
            if getattr(self, field) < low:
                raise ValueError(f"DatasetConfig.{field} must be >= {low}, got {getattr(self, field)}")
        if self.points < self.window:
            raise ValueError(f"DatasetConfig.points must be >= window ({self.window}), got {self.points}")
        if self.sampler not in ("consecutive", "span"):
            raise ValueError(f"DatasetConfig.sampler must be 'consecutive' or 'span', got {self.sampler!r}")
        for field in ("spread", "noise_mu", "noise_slip"):
            value = getattr(self, field)
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"DatasetConfig.{field} must be a finite number >= 0, got {value!r}")
        if not 0.0 < self.slip_max <= 1.0:
            raise ValueError(f"DatasetConfig.slip_max must be in (0, 1], got {self.slip_max}")
        if not 0.0 < self.span_min <= 1.0:
            raise ValueError(f"DatasetConfig.span_min must be in (0, 1], got {self.span_min}")
        if not self.span_min <= self.span_max <= 1.0:
            raise ValueError(f"DatasetConfig.span_max must be in [span_min = {self.span_min}, 1], got {self.span_max}")
        if self.seed < 0:
            raise ValueError(f"DatasetConfig.seed must be >= 0, got {self.seed}")

    @property
    def windows_per_copy(self) -> int:
        """Windows cut from one copy (noise-free or noisy) of one curve."""
        if self.sampler == "consecutive":
            return self.points - self.window + 1
        return self.windows_per_curve

    def split_size(self, split: Split) -> int:
        """Number of windows N in ``split``: curves x 2 copies x windows per copy."""
        return self.curves_in(split) * 2 * self.windows_per_copy

    def curves_in(self, split: Split) -> int:
        """Number of curves in ``split``."""
        return {"train": self.n_train, "val": self.n_val, "test": self.n_test}[split]

    def settings_hash(self) -> str:
        """SHA-256 of the settings and the path recipe: equal hashes mean the same data up to rounding.

        Only decimal inputs go in (this config and :data:`PATH_RECIPE`), never derived
        floating-point values, so the hash is the same on every CPU.
        """
        config = asdict(self)
        # Configurations without a cube hash as they did before the field existed.
        if config["cube"] is None:
            del config["cube"]
        payload = {"config": config, "path": PATH_RECIPE}
        return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


DATASET_CONFIGS: dict[str, DatasetConfig] = {
    "paper": DatasetConfig(),
    "braking": DatasetConfig(
        name="braking",
        lam_star_max=0.21,
        sampler="span",
        noise_mu=0.01,
        noise_slip=0.001,
        slip_max=0.4,
        span_min=0.0014,
        span_max=0.1,
    ),
    "cube": DatasetConfig(
        name="cube",
        n_train=2400,
        n_val=300,
        n_test=300,
        sampler="span",
        noise_mu=0.01,
        noise_slip=0.001,
        windows_per_curve=100,
        slip_max=0.4,
        span_min=0.0014,
        span_max=0.1,
        cube=CubeConfig(),
    ),
}
"""Named dataset configurations.

``paper``: section III-A, 24 training curves x 2 copies x 9,986 windows = 479,328.
``braking``: windows drawn from the slip range and widths the online estimator sees
(see docs/estimator.md), with noise on both slip and friction.
``cube``: the ``braking`` windows on 3,000 curves drawn over the friction cube (:class:`CubeConfig`),
the table roads' neighbourhoods left out; 2,400 x 2 x 100 = 480,000 training windows.
"""


def curve_splits(config: DatasetConfig) -> dict[Split, list[tuple[int, Burckhardt]]]:
    """Curves of each split as (curve id, curve), ordered by optimal slip on the path.

    All curves sit on one grid of evenly spaced optimal slips from
    ``lam_star_min`` to ``lam_star_max``. Held-out slots (validation and test,
    alternating) are spread evenly over the interior of the grid, so both ends
    are training curves and every held-out curve is an interpolation between
    training curves. With ``spread > 0`` each curve then gets its own random
    offset in log-parameter space, drawn from ``(seed, curve id)``.
    """
    if config.cube is not None:
        return _cube_splits(config, config.cube)
    total = config.n_train + config.n_val + config.n_test
    held = config.n_val + config.n_test
    held_slots = np.round(np.linspace(1, total - 2, held)).astype(int)
    if len(set(held_slots.tolist())) != held:
        raise ValueError(
            f"DatasetConfig.n_train must leave room between {held} held-out curves, got n_train={config.n_train}"
        )
    labels: list[Split] = ["train"] * total
    n_val = n_test = 0
    for rank, slot in enumerate(held_slots):
        # Alternate val/test but never overfill either split when their sizes differ.
        use_val = n_val < config.n_val and (rank % 2 == 0 or n_test >= config.n_test)
        labels[slot] = "val" if use_val else "test"
        n_val += use_val
        n_test += not use_val
    splits: dict[Split, list[tuple[int, Burckhardt]]] = {"train": [], "val": [], "test": []}
    for curve_id, (lam_star, label) in enumerate(
        zip(np.linspace(config.lam_star_min, config.lam_star_max, total), labels, strict=True)
    ):
        curve = curve_with_optimal_slip(float(lam_star))
        if config.spread > 0.0:
            rng = np.random.default_rng([config.seed, curve_id, 0])
            offset = config.spread * rng.standard_normal(3)
            curve = Burckhardt(*(float(v) for v in np.exp(log_params(curve) + offset)))
        splits[label].append((curve_id, curve))
    return splits


def _cube_splits(config: DatasetConfig, cube: CubeConfig) -> dict[Split, list[tuple[int, Burckhardt]]]:
    counts = {"train": config.n_train, "val": config.n_val, "test": config.n_test}
    rows = cube.draw(sum(counts.values()), np.random.default_rng([config.seed, 7]))
    splits: dict[Split, list[tuple[int, Burckhardt]]] = {"train": [], "val": [], "test": []}
    curve_id = 0
    for split, count in counts.items():
        for row in rows[curve_id : curve_id + count]:
            splits[split].append((curve_id, physical_curve(*(float(v) for v in row))))  # type: ignore[index]
            curve_id += 1
    return splits


@dataclass(frozen=True)
class WindowSet:
    """Windows with their targets.

    Attributes
    ----------
    x : np.ndarray
        float32 (N, 2 n), pairs interleaved [lambda_1, mu_1, lambda_2, mu_2, ...], raw values.
    target : np.ndarray
        float32 (N,), optimal slip lambda* of the window's curve (closed form).
    curve_id : np.ndarray
        int32 (N,), curve the window was cut from: its grid id, or a negative id for a reference road.
    noisy : np.ndarray
        bool (N,), True for windows from the noisy copy.
    slip : np.ndarray
        float32 (N,), mean slip of the window's pairs (order independent).
    """

    x: np.ndarray
    target: np.ndarray
    curve_id: np.ndarray
    noisy: np.ndarray
    slip: np.ndarray

    def __len__(self) -> int:
        return int(self.target.shape[0])

    def select(self, mask_or_index: np.ndarray) -> WindowSet:
        """Subset by boolean mask or integer index."""
        return WindowSet(*(getattr(self, f)[mask_or_index] for f in ("x", "target", "curve_id", "noisy", "slip")))

    def every(self, stride: int) -> WindowSet:
        """Every ``stride``-th window (neighbouring windows overlap in n - 1 pairs, so little is lost)."""
        if stride < 1:
            raise ValueError(f"stride must be >= 1, got {stride}")
        return self.select(np.arange(0, len(self), stride))

    @staticmethod
    def concatenate(parts: Sequence[WindowSet]) -> WindowSet:
        """Windows of ``parts`` one after another."""
        fields = ("x", "target", "curve_id", "noisy", "slip")
        return WindowSet(*(np.concatenate([getattr(p, f) for p in parts]) for f in fields))


def _window_slips(config: DatasetConfig, rng: np.random.Generator) -> np.ndarray:
    """Slip values (windows, n) of every window of one copy, in the order the network sees them."""
    n = config.window
    if config.sampler == "consecutive":
        grid = np.linspace(0.0, 1.0, config.points)
        starts = np.arange(config.windows_per_copy)
        # The paper feeds each window as a shuffled copy (section III-A): one permutation per window.
        order = rng.permuted(np.tile(np.arange(n), (starts.size, 1)), axis=1)
        return grid[starts[:, None] + order]
    m = config.windows_per_copy
    width = np.exp(rng.uniform(math.log(config.span_min), math.log(config.span_max), m))
    centre = rng.uniform(0.0, config.slip_max, m)
    lo = np.clip(centre - 0.5 * width, 0.0, 1.0 - width)
    # Independent uniform draws are already in random order, so no extra shuffle is needed.
    return lo[:, None] + width[:, None] * rng.uniform(0.0, 1.0, (m, n))


def curve_windows(curve: Burckhardt, config: DatasetConfig, curve_id: int = -1) -> WindowSet:
    """Noise-free and noisy windows of one curve (noise-free first).

    Parameters
    ----------
    curve : Burckhardt
        Friction curve; the target is its closed-form optimal slip.
    config : DatasetConfig
        Sampling, window and noise settings.
    curve_id : int
        Id stored with the windows (grid id >= 0, reference roads < 0); together with
        ``config.seed`` it selects the random stream, so a curve's windows do not
        depend on the other curves.
    """
    # Seed-sequence entropy must be non-negative: grid ids map to themselves, road ids above 2**31.
    stream = curve_id if curve_id >= 0 else 2**31 - curve_id
    rng = np.random.default_rng([config.seed, stream, 1])
    parts = []
    for noisy in (False, True):
        lam = _window_slips(config, rng)
        mu = np.asarray(curve.mu(lam))
        if noisy:
            # On the paper grid a point belongs to up to n windows; noise is drawn per grid point so
            # that overlapping windows share it, as when a whole noisy curve is cut into windows.
            if config.sampler == "consecutive":
                grid = np.linspace(0.0, 1.0, config.points)
                mu_noise = rng.normal(0.0, config.noise_mu, grid.size)
                lam_noise = rng.normal(0.0, config.noise_slip, grid.size)
                index = np.rint(lam * (config.points - 1)).astype(np.int64)
                mu = mu + mu_noise[index]
                lam = lam + lam_noise[index]
            else:
                mu = mu + rng.normal(0.0, config.noise_mu, mu.shape)
                lam = lam + rng.normal(0.0, config.noise_slip, lam.shape)
        x = np.empty((lam.shape[0], 2 * config.window), dtype=np.float32)
        x[:, 0::2] = lam
        x[:, 1::2] = mu
        m = lam.shape[0]
        parts.append(
            WindowSet(
                x=x,
                target=np.full(m, curve.optimal_slip, dtype=np.float32),
                curve_id=np.full(m, curve_id, dtype=np.int32),
                noisy=np.full(m, noisy),
                slip=x[:, 0::2].mean(axis=1),
            )
        )
    return WindowSet.concatenate(parts)


def build_split(config: DatasetConfig, split: Split) -> WindowSet:
    """All windows of one split (``train``, ``val`` or ``test``)."""
    curves = curve_splits(config)[split]
    return WindowSet.concatenate([curve_windows(curve, config, curve_id) for curve_id, curve in curves])


def road_windows(name: str, config: DatasetConfig) -> WindowSet:
    """Windows of a reference road (``dry``, ``wet``, ``snow``) cut like those of ``config``.

    The curve id is ``-1 - i`` for the i-th road in sorted order, so road windows
    never share a random stream with a dataset curve.
    """
    key = sorted(ROADS).index(name)
    return curve_windows(ROADS[name], config, curve_id=-1 - key)
