"""Per-wheel sliding window of the latest n valid (slip, friction) pairs, laid out for the model."""

from __future__ import annotations

import math

import numpy as np


class SlipWindow:
    """Ring buffer of the latest ``size`` valid pairs of one wheel.

    The window is read as the model's input layout, interleaved
    [lambda_1, mu_1, ..., lambda_n, mu_n], oldest pair first. A pair that is
    missing (the reconstructor returned None) or not finite is counted as
    rejected and never enters the window.

    Parameters
    ----------
    size : int
        Number n of pairs, >= 1 (the paper's n = 15).
    """

    __slots__ = ("_size", "_buffer", "_next", "_fill", "_rejected")

    def __init__(self, size: int = 15) -> None:
        if size < 1:
            raise ValueError(f"SlipWindow.size must be >= 1, got {size}")
        self._size = int(size)
        self._buffer = np.zeros(2 * self._size)
        self._next = 0
        self._fill = 0
        self._rejected = 0

    @property
    def size(self) -> int:
        """Capacity n, pairs."""
        return self._size

    @property
    def fill(self) -> int:
        """Number of pairs held, 0..n."""
        return self._fill

    @property
    def full(self) -> bool:
        """Whether n pairs are held, so that :meth:`array` is a model input."""
        return self._fill == self._size

    @property
    def rejected(self) -> int:
        """Number of offered pairs that were missing or not finite."""
        return self._rejected

    def push(self, pair: tuple[float, float] | None) -> bool:
        """Offer one pair (slip, friction), dimensionless, or None; return whether it entered the window."""
        if pair is None:
            self._rejected += 1
            return False
        slip, mu = pair
        if not (math.isfinite(slip) and math.isfinite(mu)):
            self._rejected += 1
            return False
        i = 2 * self._next
        self._buffer[i] = slip
        self._buffer[i + 1] = mu
        self._next = (self._next + 1) % self._size
        self._fill = min(self._fill + 1, self._size)
        return True

    def array(self, out: np.ndarray | None = None) -> np.ndarray:
        """Pairs held, interleaved, oldest first: shape (2 fill,), (2 n,) once full.

        Parameters
        ----------
        out : np.ndarray, optional
            Float array of shape (2 fill,) to write into instead of allocating.
        """
        n = 2 * self._fill
        if out is None:
            out = np.empty(n)
        elif out.shape != (n,):
            raise ValueError(f"out must have shape ({n},), got {out.shape}")
        # Before the first wrap the oldest pair is at 0; after it, at the write position.
        start = 2 * self._next if self.full else 0
        tail = n - start
        out[:tail] = self._buffer[start:n]
        out[tail:] = self._buffer[:start]
        return out

    def newest(self) -> tuple[float, float]:
        """The latest pair (slip, friction), dimensionless; (NaN, NaN) while empty."""
        if self._fill == 0:
            return (math.nan, math.nan)
        i = 2 * ((self._next - 1) % self._size)
        return (float(self._buffer[i]), float(self._buffer[i + 1]))

    def clear(self) -> None:
        """Drop all pairs (the rejected count is kept)."""
        self._next = 0
        self._fill = 0
