"""Compiled MC-dropout passes of a window (numba): the hot path of ``mc_dropout.McDropoutPredictor``.

One call does a whole window: the deterministic first layer in float64, the
raw draws of the mask generator, S stochastic passes in float32 and the two
moments. Written as one compiled function because the same work as about 15
numpy calls spent half its time in call overhead and in passes over memory
(measured in docs/estimator.md).

The mask generator is numpy's SFC64 re-implemented step for step, with its
state in a (4,) uint64 array: seeded from ``np.random.SFC64(seed)``, it gives
the same raw stream as that generator's ``random_raw``, which the tests use
to replay every mask.

Layouts (all C-contiguous):

- ``w1`` (2 n, H) float64 and ``b1`` (H,): the first Linear with the input
  normalization folded in, h1 = x @ w1 + b1.
- ``weights`` (L, H, H + 1) float32: stochastic Linear k follows dropout k,
  its weight scaled by 1 / keep of that dropout, its bias in the last column;
  the last one (the head) uses row 0 only.
- ``thresholds`` (L,) uint16: a unit is dropped when its 16-bit uniform is
  below the threshold of the dropout before it.
- Uniforms: the raw 64-bit draws read as little-endian 16-bit values, used in
  order, unit-major (each unit's S passes in a row): the active first-layer
  units, then all H units of each later dropout. The rest of the last draw is
  discarded, so every call starts on a fresh draw.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types

BLOCK = 64
"""Passes computed together: a (H, BLOCK) float32 activation block stays in L1 (7.7 kB at H = 30)."""

_SHIFT_A = np.uint64(11)
_SHIFT_B = np.uint64(3)
_ROTATE = np.uint64(24)
_ROTATE_BACK = np.uint64(40)
_STEP = np.uint64(1)

_F32_1D = types.float32[::1]
_F32_2D = types.float32[:, ::1]
_F32_3D = types.float32[:, :, ::1]
_F64_1D = types.float64[::1]
_F64_2D = types.float64[:, ::1]
_U64_1D = types.uint64[::1]
_U16_1D = types.uint16[::1]
_MOMENTS = types.UniTuple(types.float64, 2)


@njit(types.void(_U64_1D, _U64_1D), cache=True, nogil=True, error_model="numpy")
def fill_raw(state: np.ndarray, out: np.ndarray) -> None:
    """Fill ``out`` with the next raw SFC64 draws and advance ``state`` (a, b, c, counter)."""
    a, b, c, w = state[0], state[1], state[2], state[3]
    for i in range(out.size):
        tmp = a + b + w
        w += _STEP
        a = b ^ (b >> _SHIFT_A)
        b = c + (c << _SHIFT_B)
        c = ((c << _ROTATE) | (c >> _ROTATE_BACK)) + tmp
        out[i] = tmp
    state[0], state[1], state[2], state[3] = a, b, c, w


@njit(
    _MOMENTS(_F64_1D, _F32_1D, _F64_2D, _F64_1D, _F32_3D, _U16_1D, _U64_1D, _U64_1D, _F32_3D, _F32_2D),
    cache=True,
    nogil=True,
    error_model="numpy",
    fastmath={"contract"},
)
def predict_window(
    x: np.ndarray,
    out: np.ndarray,
    w1: np.ndarray,
    b1: np.ndarray,
    weights: np.ndarray,
    thresholds: np.ndarray,
    state: np.ndarray,
    raw: np.ndarray,
    acts: np.ndarray,
    folded: np.ndarray,
) -> tuple[float, float]:
    """S = ``out.size`` MC-dropout passes of window ``x`` into ``out``; returns (mean, 1/S variance), slip units.

    A non-finite input returns (nan, nan) and draws nothing. ``raw`` holds at
    least ceil((K + H (L - 1)) S / 4) draws (K active first-layer units),
    ``acts`` is (2, H, BLOCK) and ``folded`` (H, H) scratch.
    """
    n_layers = weights.shape[0]
    hidden = w1.shape[1]
    samples = out.size
    for i in range(x.size):
        if not np.isfinite(x[i]):
            return np.nan, np.nan
    # Inactive ReLU units are zero whatever their mask, so only the K active ones get masks and weights.
    h1 = np.empty(hidden)
    active = np.empty(hidden, np.int64)
    k = 0
    for j in range(hidden):
        acc = b1[j]
        for i in range(x.size):
            acc += x[i] * w1[i, j]
        if acc > 0.0:
            h1[k] = acc
            active[k] = j
            k += 1
    total = (k + hidden * (n_layers - 1)) * samples
    fill_raw(state, raw[: (total + 3) // 4])
    uniforms = raw.view(np.uint16)
    rows0 = hidden if n_layers > 1 else 1
    w0 = weights[0]
    # (mask * h1) W^T = mask (diag(h1) W^T): h1 folds into the first stochastic layer's weights.
    for kk in range(k):
        for j in range(rows0):
            folded[kk, j] = np.float32(h1[kk] * w0[j, active[kk]])
    zero = np.float32(0.0)
    one = np.float32(1.0)
    keep = np.empty(BLOCK, np.float32)
    for s0 in range(0, samples, BLOCK):
        nb = min(BLOCK, samples - s0)
        a = acts[0]
        for j in range(rows0):
            bias = w0[j, hidden]
            aj = a[j]
            for s in range(nb):
                aj[s] = bias
        threshold = thresholds[0]
        for kk in range(k):
            start = kk * samples + s0
            u = uniforms[start : start + nb]
            for s in range(nb):
                keep[s] = one if u[s] >= threshold else zero
            fk = folded[kk]
            for j in range(rows0):
                f = fk[j]
                aj = a[j]
                for s in range(nb):
                    aj[s] += f * keep[s]
        offset = k * samples
        for layer in range(1, n_layers):
            a = acts[(layer - 1) % 2]
            b = acts[layer % 2]
            threshold = thresholds[layer]
            # ReLU and dropout in one select: the unit passes when positive and kept.
            for j in range(hidden):
                start = offset + j * samples + s0
                u = uniforms[start : start + nb]
                aj = a[j]
                for s in range(nb):
                    v = aj[s]
                    aj[s] = v if (v > zero) & (u[s] >= threshold) else zero
            offset += hidden * samples
            w = weights[layer]
            rows = hidden if layer < n_layers - 1 else 1
            for j in range(rows):
                bias = w[j, hidden]
                bj = b[j]
                for s in range(nb):
                    bj[s] = bias
            for i in range(hidden):
                ai = a[i]
                for j in range(rows):
                    wji = w[j, i]
                    bj = b[j]
                    for s in range(nb):
                        bj[s] += wji * ai[s]
        last = acts[(n_layers - 1) % 2][0]
        for s in range(nb):
            out[s0 + s] = last[s]
    # Moments in float64 about the first pass: exact differences, and exactly 0 for a constant output.
    first = np.float64(out[0])
    total_d = 0.0
    total_d2 = 0.0
    for s in range(samples):
        d = np.float64(out[s]) - first
        total_d += d
        total_d2 += d * d
    shift = total_d / samples
    # Rounding can leave a few 1e-20 below 0 when the passes (nearly) agree.
    return first + shift, max(total_d2 / samples - shift * shift, 0.0)


@njit(
    types.void(
        _F64_2D, _F32_2D, _F64_1D, _F64_1D, _F64_2D, _F64_1D, _F32_3D, _U16_1D, _U64_1D, _U64_1D, _F32_3D, _F32_2D
    ),
    cache=True,
    nogil=True,
    error_model="numpy",
)
def predict_windows(
    x: np.ndarray,
    out: np.ndarray,
    mean: np.ndarray,
    variance: np.ndarray,
    w1: np.ndarray,
    b1: np.ndarray,
    weights: np.ndarray,
    thresholds: np.ndarray,
    state: np.ndarray,
    raw: np.ndarray,
    acts: np.ndarray,
    folded: np.ndarray,
) -> None:
    """:func:`predict_window` on each row of ``x`` (B, 2 n) in turn, moments into ``mean`` and ``variance`` (B,).

    The passes go to the rows of ``out`` (B, S), or all to its one row when it is (1, S) (passes not wanted).
    """
    for i in range(x.shape[0]):
        row = out[i if out.shape[0] > 1 else 0]
        mean[i], variance[i] = predict_window(x[i], row, w1, b1, weights, thresholds, state, raw, acts, folded)
