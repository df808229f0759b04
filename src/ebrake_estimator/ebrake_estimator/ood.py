"""Out-of-distribution measure of a window: how far it lies from what the estimator was trained on.

Three terms, each scaled so that 1 is the flag threshold, and the largest one is the score:

- envelope: how far the window's pairs lie outside the band of friction that the training
  curves span at each slip (the median over the window's pairs of the excess, in units of
  ``mu_tolerance``), or beyond the largest training slip (in units of ``slip_tolerance``). It
  needs no ensemble and catches a surface of another friction level (ice below the cube, a
  locked wheel beyond the training slips).
- misfit: how badly the best Burckhardt curve fits the window's pairs, the RMS residual (in
  units of ``fit_scale``) of a least-squares fit of mu = b1 (1 - exp(-b2 lambda)) - b3 lambda,
  linear in (b1, b3) for each b2 of ``fit_b2``. A window whose shape no Burckhardt curve has
  (another friction law seen over a wide enough slip span, a transient that bends the
  reconstructed pairs) scores high even where its level lies inside the envelope.
- family misfit (datasets along a path): the RMS residual of the window's pairs to the nearest
  curve of a library of training-family curves (``library``, (b1, b2, b3) rows), in units of
  ``library_scale``. On a one-parameter family a window that fits some Burckhardt curve may still
  fit none of the family's: another road at the same friction level.
- disagreement (ensembles only): the spread of the members' means over the spread that the
  validation windows of the same window-slip band reach at the ``quantile`` fitted there. Members
  trained from different seeds agree where the data pinned them down and disagree elsewhere, an
  epistemic signal that a single network's MC dropout does not give.

The first three terms are compiled (``ood_kernel.c``, in the MC-dropout kernel's library, see
``mc_kernel``): in numpy their many small calls per window were most of the estimator's time
(docs/estimator.md, "Out-of-distribution measure"). Where the library is not built (or
``EBRAKE_KERNEL=numpy``), the same formulas run in numpy (:func:`numpy_terms`), in the compiled
code's order of operations.
"""

from __future__ import annotations

import ctypes
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ebrake_estimator import mc_kernel
from ebrake_estimator.calibration import band_scale, checked_bands

MAX_PAIRS = 256
"""Most pairs per window the terms take (the compiled median's scratch, ``MAX_PAIRS`` of ``ood_kernel.c``)."""

_CHUNK = 64
"""Windows per pass of :func:`numpy_terms`: bounds its (pairs, windows, curves) temporaries to a few MB."""


@functools.cache
def _compiled_terms(lib: ctypes.PyDLL) -> Callable[..., int]:
    """``ebrake_ood_terms`` of the loaded kernel library, its signature set and its scratch size checked."""
    p, i, d = ctypes.c_void_p, ctypes.c_int64, ctypes.c_double
    lib.ebrake_ood_max_pairs.argtypes = []
    lib.ebrake_ood_max_pairs.restype = i
    if lib.ebrake_ood_max_pairs() != MAX_PAIRS:
        raise RuntimeError(f"{mc_kernel.LIBRARY} takes {lib.ebrake_ood_max_pairs()} pairs, not {MAX_PAIRS}: rebuild")
    lib.ebrake_ood_terms.argtypes = [p, i, i, p, p, p, i, d, d, d, p, i, d, p, i, d, p]
    lib.ebrake_ood_terms.restype = ctypes.c_int
    return lib.ebrake_ood_terms


@dataclass(frozen=True)
class OodModel:
    """Settings of the out-of-distribution score (0 in distribution, flagged when >= 1).

    Parameters
    ----------
    slip_grid : tuple of float
        Increasing slips, dimensionless, at which the envelope is tabulated (at least 2).
    mu_low, mu_high : tuple of float
        Smallest and largest training-curve friction at each grid slip (noise-free), dimensionless.
    mu_tolerance : float
        Friction excess beyond the envelope that scores 1, dimensionless, > 0.
    slip_high : float
        Largest slip of the training windows, dimensionless, in (0, 1].
    slip_tolerance : float
        Slip excess beyond ``slip_high`` that scores 1, dimensionless, > 0.
    spread_edges : tuple of float
        Window-slip band edges of the disagreement term (as ``calibration.SLIP_BAND_EDGES``).
    spread_scales : tuple of float
        Member spread, slip, that scores 1 in each band; empty: no disagreement term (one network).
    fit_b2 : tuple of float
        Values of b2 over which the misfit term fits (b1, b3), each > 0; empty: no misfit term.
    fit_scale : float
        RMS friction residual that scores 1, dimensionless, > 0.
    library : tuple of (b1, b2, b3)
        Burckhardt curves of the training family for the family-misfit term; empty: no such term.
    library_scale : float
        RMS friction residual to the nearest library curve that scores 1, dimensionless, > 0.
    """

    slip_grid: tuple[float, ...]
    mu_low: tuple[float, ...]
    mu_high: tuple[float, ...]
    mu_tolerance: float
    slip_high: float
    slip_tolerance: float
    spread_edges: tuple[float, ...] = ()
    spread_scales: tuple[float, ...] = ()
    fit_b2: tuple[float, ...] = ()
    fit_scale: float = 1.0
    library: tuple[tuple[float, float, float], ...] = ()
    library_scale: float = 1.0

    def __post_init__(self) -> None:
        owner = "OodModel"
        grid, low, high = (tuple(float(v) for v in a) for a in (self.slip_grid, self.mu_low, self.mu_high))
        if len(grid) < 2 or any(b <= a for a, b in zip(grid[:-1], grid[1:], strict=True)):
            raise ValueError(f"{owner}.slip_grid must hold >= 2 strictly increasing slips, got {len(grid)} values")
        if len(low) != len(grid) or len(high) != len(grid):
            raise ValueError(f"{owner}.mu_low and .mu_high must have len(slip_grid) = {len(grid)} values")
        if not all(math.isfinite(a) and math.isfinite(b) and a <= b for a, b in zip(low, high, strict=True)):
            raise ValueError(f"{owner}.mu_low must be finite and <= the finite mu_high at every grid slip")
        for name in ("mu_tolerance", "slip_tolerance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{owner}.{name} must be a finite number > 0, got {value!r}")
        if not 0.0 < self.slip_high <= 1.0:
            raise ValueError(f"{owner}.slip_high must be in (0, 1], got {self.slip_high!r}")
        edges, scales = checked_bands(owner, self.spread_edges, self.spread_scales)
        fit_b2 = tuple(float(v) for v in self.fit_b2)
        if any(not (math.isfinite(v) and v > 0.0) for v in fit_b2):
            raise ValueError(f"{owner}.fit_b2 must be finite numbers > 0, got {fit_b2!r}")
        if not (math.isfinite(self.fit_scale) and self.fit_scale > 0.0):
            raise ValueError(f"{owner}.fit_scale must be a finite number > 0, got {self.fit_scale!r}")
        object.__setattr__(self, "fit_b2", fit_b2)
        library = np.asarray(self.library, dtype=np.float64).reshape(-1, 3)
        if not (np.isfinite(library).all() and (library[:, :2] > 0).all() and (library[:, 2] >= 0).all()):
            raise ValueError(f"{owner}.library must hold (b1 > 0, b2 > 0, b3 >= 0) rows")
        if not (math.isfinite(self.library_scale) and self.library_scale > 0.0):
            raise ValueError(f"{owner}.library_scale must be a finite number > 0, got {self.library_scale!r}")
        object.__setattr__(self, "library", tuple(tuple(float(v) for v in row) for row in library))
        for name, value in (("slip_grid", grid), ("mu_low", low), ("mu_high", high), ("spread_edges", edges),
                            ("spread_scales", scales)):  # fmt: skip
            object.__setattr__(self, name, value)
        # Contiguous float64 copies that the C terms read (kept referenced: C holds only their addresses).
        arrays = (np.asarray(grid), np.asarray(low), np.asarray(high), np.asarray(fit_b2, dtype=np.float64),
                  np.ascontiguousarray(library, dtype=np.float64))  # fmt: skip
        object.__setattr__(self, "_arrays", arrays)
        # Chosen once per model (mc_kernel.backend); a flag, not the C function, keeps the model copyable.
        lib = mc_kernel.library()
        if lib is not None:
            _compiled_terms(lib)
        object.__setattr__(self, "_compiled", lib is not None)

    def terms(self, windows: np.ndarray) -> np.ndarray:
        """Envelope, misfit and family-misfit terms of raw interleaved windows (B, 2 n), dimensionless (B, 3).

        Raises
        ------
        ValueError
            For windows of another shape, with more than ``MAX_PAIRS`` pairs, or with a NaN or infinite value.
        """
        x = np.ascontiguousarray(windows, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] % 2 or not 2 <= x.shape[1] <= 2 * MAX_PAIRS:
            raise ValueError(f"windows must be (B, 2 n) with 1 <= n <= {MAX_PAIRS}, got shape {x.shape}")
        if not np.isfinite(x).all():
            raise ValueError("windows must be finite, got a NaN or infinite value")
        if not self._compiled:  # type: ignore[attr-defined]
            return numpy_terms(self, x)
        out = np.empty((x.shape[0], 3))
        grid, low, high, fit_b2, library = self._arrays  # type: ignore[attr-defined]
        _compiled_terms(mc_kernel.compiled_library())(
            x.ctypes.data, x.shape[0], x.shape[1] // 2,
            grid.ctypes.data, low.ctypes.data, high.ctypes.data, grid.size,
            self.mu_tolerance, self.slip_high, self.slip_tolerance,
            fit_b2.ctypes.data, fit_b2.size, self.fit_scale,
            library.ctypes.data, library.shape[0], self.library_scale,
            out.ctypes.data,
        )  # fmt: skip
        return out

    def envelope_score(self, windows: np.ndarray) -> np.ndarray:
        """Envelope term of raw interleaved windows (B, 2 n), dimensionless (B,)."""
        return self.terms(windows)[:, 0]

    def misfit_score(self, windows: np.ndarray) -> np.ndarray:
        """Misfit term of raw interleaved windows (B, 2 n): best Burckhardt RMS residual over ``fit_scale`` (B,)."""
        return self.terms(windows)[:, 1]

    def library_score(self, windows: np.ndarray) -> np.ndarray:
        """Family-misfit term of raw interleaved windows (B, 2 n): RMS residual to the nearest library curve (B,)."""
        return self.terms(windows)[:, 2]

    def spread_score(self, member_means: np.ndarray, window_slip: np.ndarray) -> np.ndarray:
        """Disagreement term for member means (B, K) and window slips (B,), dimensionless (B,); 0 without it."""
        m = np.asarray(member_means, dtype=np.float64)
        if not self.spread_scales or m.shape[1] < 2:
            return np.zeros(m.shape[0])
        scale = band_scale(self.spread_edges, self.spread_scales, window_slip)
        return m.std(axis=1) / scale

    def score(self, windows: np.ndarray, member_means: np.ndarray, window_slip: np.ndarray) -> np.ndarray:
        """Out-of-distribution score (B,): the largest of the terms; >= 1 means flagged."""
        return np.maximum(self.terms(windows).max(axis=1), self.spread_score(member_means, window_slip))


def numpy_terms(model: OodModel, windows: np.ndarray) -> np.ndarray:
    """:meth:`OodModel.terms` in numpy, the formulas of the module docstring, for finite (B, 2 n) float64 windows.

    The operations of ``ood_kernel.c`` in its order (sums over the pairs one after another, the degenerate
    misfit fit, determinant below 1e-300, as b1 = b3 = 0), so the two differ only where numpy's ``exp``
    is not libm's (its AVX-512 routine), by what the misfit's cancellation makes of an ulp.
    """
    grid, low, high, fit_b2, library = model._arrays  # type: ignore[attr-defined]
    out = np.zeros((windows.shape[0], 3))
    for lo in range(0, windows.shape[0], _CHUNK):
        rows = slice(lo, lo + _CHUNK)
        slip, mu = windows[rows, 0::2], windows[rows, 1::2]
        pairs = slip.shape[1]
        inside = np.clip(slip, grid[0], grid[-1])
        mu_excess = np.maximum(np.maximum(np.interp(inside, grid, low) - mu, mu - np.interp(inside, grid, high)), 0.0)
        slip_excess = np.maximum(slip - model.slip_high, 0.0) / model.slip_tolerance
        out[rows, 0] = np.median(np.maximum(mu_excess / model.mu_tolerance, slip_excess), axis=1)
        lam, y = slip.T[:, :, None], mu.T[:, :, None]  # (pairs, windows, 1)
        if fit_b2.size:
            f, g = 1.0 - np.exp(-fit_b2 * lam), -lam
            ff, fg, gg, fy, gy, yy = (_sum_pairs(a) for a in (f * f, f * g, g * g, f * y, g * y, y * y))
            det = ff * gg - fg * fg
            det = np.where(np.abs(det) > 1e-300, det, np.inf)
            b1, b3 = (gg * fy - fg * gy) / det, (ff * gy - fg * fy) / det
            best = np.maximum(yy - b1 * fy - b3 * gy, 0.0).min(axis=1)
            out[rows, 1] = np.sqrt(best / pairs) / model.fit_scale
        if library.size:
            b1, b2, b3 = library.T
            r = y - (b1 * (1.0 - np.exp(-b2 * lam)) - b3 * lam)
            out[rows, 2] = np.sqrt((_sum_pairs(r * r) / pairs).min(axis=1)) / model.library_scale
    return out


def _sum_pairs(terms: np.ndarray) -> np.ndarray:
    """Sum over the leading (pairs) axis one pair after another, as C's loops add (accumulate is sequential)."""
    return np.add.accumulate(terms, axis=0)[-1]


def envelope(
    curves_mu: np.ndarray, slip_grid: np.ndarray
) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """(grid, low, high) of the friction band spanned by curves tabulated as ``curves_mu`` (M, G) on ``slip_grid``."""
    mu = np.asarray(curves_mu, dtype=np.float64)
    return tuple(map(float, slip_grid)), tuple(map(float, mu.min(axis=0))), tuple(map(float, mu.max(axis=0)))


def fit_spread_scales(
    member_means: np.ndarray, window_slip: np.ndarray, edges: tuple[float, ...], quantile: float
) -> tuple[float, ...]:
    """Per band of window slip, the ``quantile`` of the member spread of validation windows, slip.

    Raises
    ------
    ValueError
        When a band holds no window or ``quantile`` is not in (0, 1).
    """
    if not 0.0 < quantile < 1.0:
        raise ValueError(f"quantile must be in (0, 1), got {quantile!r}")
    spread = np.asarray(member_means, dtype=np.float64).std(axis=1)
    band = np.searchsorted(edges, np.asarray(window_slip), side="right")
    scales = []
    for i in range(len(edges) + 1):
        values = spread[band == i]
        if values.size == 0:
            raise ValueError(f"window-slip band {i} of edges {edges} holds no validation window")
        scales.append(max(float(np.quantile(values, quantile)), 1e-12))
    return tuple(scales)
