"""The compiled MC-dropout kernel (``mc_kernel.c``) through ctypes: the hot path of ``mc_dropout.McDropoutPredictor``.

One C call does a whole window: the deterministic first layer in double, the
raw draws of the mask generator, S stochastic passes in float and the two
moments. It is C because the same work as about 15 numpy calls spent half its
time in call overhead and passes over memory (measured in docs/estimator.md).
The package's own build (``setup.py``, a setuptools Extension) compiles it,
with ``ood_kernel.c``, into one shared library, :data:`LIBRARY`, with portable
flags (``-O3 -ffp-contract=off``; ``EBRAKE_KERNEL_NATIVE=1`` at build time
adds ``-march=native``): ``colcon build`` installs it beside this
file, ``colcon build --symlink-install`` (``setup.py develop``) compiles it in
place, beside the sources. It is a plain C library that ctypes loads, not a
Python extension module: nothing imports it.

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
  discarded, so every window starts on a fresh draw.
"""

from __future__ import annotations

import ctypes
import sysconfig
from pathlib import Path

import numpy as np

LIBRARY = Path(__file__).with_name("_mc_kernel" + sysconfig.get_config_var("EXT_SUFFIX"))
"""The compiled kernels, where the package build puts them (the Extension's name with the interpreter's suffix)."""

_P = ctypes.c_void_p
_I = ctypes.c_int64


def _load() -> ctypes.CDLL:
    if not LIBRARY.is_file():
        raise ImportError(f"MC-dropout kernel {LIBRARY} is not built: colcon build the package (needs a C compiler)")
    # PyDLL keeps the GIL for the 20 us of a call: nothing else in the node needs it meanwhile, and the call
    # then interleaves with the interpreter (signals, shutdown) exactly as a C extension call does.
    lib = ctypes.PyDLL(str(LIBRARY))
    lib.ebrake_mc_block.argtypes = []
    lib.ebrake_mc_block.restype = _I
    lib.ebrake_mc_fill_raw.argtypes = [_P, _P, _I]
    lib.ebrake_mc_fill_raw.restype = None
    lib.ebrake_mc_predict_window.argtypes = [_P, _I, _P, _I, _P, _P, _I, _P, _I, _P, _P, _P, _P, _P, _P]
    lib.ebrake_mc_predict_window.restype = ctypes.c_int
    lib.ebrake_mc_predict_windows.argtypes = [_P, _I, _I, _P, _I, _I, _P, _P, _I, _P, _I, _P, _P, _P, _P, _P, _P]
    lib.ebrake_mc_predict_windows.restype = _I
    return lib


_LIB = _load()

BLOCK = int(_LIB.ebrake_mc_block())
"""Passes the C code computes together (its ``BLOCK``); sizes the activation scratch."""


def _address(a: np.ndarray, dtype: type, ndim: int) -> int:
    """Data address of ``a``, after checking what C will assume about it (a wrong layout is memory corruption)."""
    if a.dtype != dtype or a.ndim != ndim or not a.flags.c_contiguous:
        raise ValueError(f"kernel array must be C-contiguous {np.dtype(dtype)}, {ndim}-d; got {a.dtype} {a.shape}")
    return a.ctypes.data


def seed_state(seed: int) -> np.ndarray:
    """Initial (a, b, c, counter) of numpy's SFC64 seeded with ``seed`` (>= 0), as the kernel's (4,) uint64 state."""
    return np.array(np.random.SFC64(seed).state["state"]["state"], dtype=np.uint64)


def fill_raw(state: np.ndarray, out: np.ndarray) -> None:
    """Fill ``out`` (uint64) with the next raw SFC64 draws and advance ``state`` (4 uint64: a, b, c, counter)."""
    if state.shape != (4,):
        raise ValueError(f"state must have shape (4,), got {state.shape}")
    _LIB.ebrake_mc_fill_raw(_address(state, np.uint64, 1), _address(out, np.uint64, 1), out.size)


class Kernel:
    """MC-dropout passes of windows with fixed weights, generator state and scratch.

    Parameters
    ----------
    w1, b1, weights, thresholds : np.ndarray
        The network in the layouts of the module docstring.
    state : np.ndarray
        (4,) uint64 SFC64 state, advanced in place (write a new seed into it to reseed).
    samples : int
        Passes S per window, >= 1.
    """

    def __init__(
        self,
        w1: np.ndarray,
        b1: np.ndarray,
        weights: np.ndarray,
        thresholds: np.ndarray,
        state: np.ndarray,
        samples: int,
    ) -> None:
        self._inputs, hidden = w1.shape
        layers = weights.shape[0]
        if b1.shape != (hidden,) or weights.shape != (layers, hidden, hidden + 1) or thresholds.shape != (layers,):
            raise ValueError(
                f"inconsistent kernel shapes: w1 {w1.shape}, b1 {b1.shape}, weights {weights.shape}, "
                f"thresholds {thresholds.shape}"
            )
        if state.shape != (4,) or samples < 1:
            raise ValueError(f"state must be (4,) and samples >= 1, got {state.shape} and {samples}")
        self.samples = samples
        # Kept referenced: C holds only their addresses.
        self._arrays = (
            w1,
            b1,
            weights,
            thresholds,
            state,
            np.empty((hidden * layers * samples + 3) // 4, dtype=np.uint64),
            np.empty((2, hidden, BLOCK), dtype=np.float32),
            np.empty((hidden, hidden), dtype=np.float32),
        )
        w1_, b1_, weights_, thresholds_, state_, raw, acts, folded = self._arrays
        self._network = (
            _address(w1_, np.float64, 2),
            _address(b1_, np.float64, 1),
            hidden,
            _address(weights_, np.float32, 3),
            layers,
            _address(thresholds_, np.uint16, 1),
            _address(state_, np.uint64, 1),
            _address(raw, np.uint64, 1),
            _address(acts, np.float32, 3),
            _address(folded, np.float32, 2),
        )
        self._result = np.empty(3)
        self._result_address = self._result.ctypes.data

    def window(self, x: np.ndarray, out: np.ndarray) -> tuple[float, float, float] | None:
        """S passes of window ``x`` ((2 n,) float64) into ``out`` ((S,) float32).

        Returns (mean, 1/S variance, window slip) in slip units, or None for a
        non-finite input (then nothing is drawn).
        """
        if x.shape != (self._inputs,) or out.shape != (self.samples,):
            raise ValueError(f"window must be ({self._inputs},) and out ({self.samples},), got {x.shape}, {out.shape}")
        status = _LIB.ebrake_mc_predict_window(
            _address(x, np.float64, 1),
            self._inputs,
            _address(out, np.float32, 1),
            self.samples,
            *self._network,
            self._result_address,
        )
        if status:
            return None
        r = self._result
        return float(r[0]), float(r[1]), float(r[2])

    def windows(self, x: np.ndarray, out: np.ndarray, results: np.ndarray) -> int:
        """:meth:`window` on each row of ``x`` (B, 2 n) in turn; (mean, variance, window slip) into ``results`` (B, 3).

        The passes go to the rows of ``out`` (B, S), or all to its one row when it is (1, S). Returns the
        index + 1 of the first non-finite window (nothing is drawn for it or after it), else 0.
        """
        count = x.shape[0]
        if x.shape != (count, self._inputs) or results.shape != (count, 3) or out.shape[1:] != (self.samples,):
            raise ValueError(f"inconsistent batch shapes: x {x.shape}, out {out.shape}, results {results.shape}")
        if out.shape[0] not in (1, count):
            raise ValueError(f"out must have 1 or {count} rows, got {out.shape[0]}")
        return int(
            _LIB.ebrake_mc_predict_windows(
                _address(x, np.float64, 2),
                count,
                self._inputs,
                _address(out, np.float32, 2),
                out.shape[0],
                self.samples,
                *self._network,
                _address(results, np.float64, 2),
            )
        )
