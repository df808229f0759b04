"""The MC-dropout kernel of ``mc_dropout.McDropoutPredictor``: compiled C (``mc_kernel.c``) through ctypes, or numpy.

One C call does a whole window: the deterministic first layer in double, the
raw draws of the mask generator, S stochastic passes in float and the two
moments. It is C because as numpy calls the same work pays call overhead and
passes over memory that one compiled call per window removes (docs/estimator.md,
"Latency and throughput").

Build: the package's own build (``setup.py``, a setuptools Extension) compiles
``mc_kernel.c`` and ``ood_kernel.c`` into one shared library, :data:`LIBRARY`,
with portable flags (``-O3 -ffp-contract=off``; ``EBRAKE_KERNEL_NATIVE=1`` at
build time adds ``-march=native``). ``colcon build`` installs it beside this
file; ``colcon build --symlink-install`` (``setup.py develop``) compiles it in
place, beside the sources. It is a plain C library that ctypes loads, not a
Python extension module: nothing imports it. The Extension is optional, so a
machine without a C compiler still builds the package and gets the numpy path.

Implementation (:func:`backend`, chosen by the environment variable
:data:`KERNEL_ENV` each time a kernel is made): ``auto`` (or unset) takes the
compiled library and falls back to numpy, with one logged warning, where it is
not built; ``compiled`` requires the library; ``numpy`` forces the numpy path
(:class:`NumpyKernel`), which takes the same raw stream through the same
operations in the same order: its outputs equal the compiled kernel's bit for
bit, since that is built without FMA contraction.

The mask generator is numpy's SFC64 re-implemented step for step, with its
state in a (4,) uint64 array: seeded from ``np.random.SFC64(seed)``, it gives
the same raw stream as that generator's ``random_raw``, which the tests use
to replay every mask, and which the numpy path draws from.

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
import functools
import logging
import os
import sysconfig
from pathlib import Path

import numpy as np

KERNEL_ENV = "EBRAKE_KERNEL"
"""Environment variable choosing the implementation: ``auto`` (default), ``compiled`` or ``numpy``."""

LIBRARY = Path(__file__).with_name("_mc_kernel" + sysconfig.get_config_var("EXT_SUFFIX"))
"""The compiled kernels, where the package build puts them (the Extension's name with the interpreter's suffix)."""

_P = ctypes.c_void_p
_I = ctypes.c_int64
_BACKENDS = ("auto", "compiled", "numpy")
_NUMPY_BLOCK = 512
"""Passes the numpy path computes together: bounds its (H, H, passes) float32 scratch to 2 MB at H = 30."""
_LOG = logging.getLogger(__name__)


@functools.cache
def compiled_library() -> ctypes.PyDLL | None:
    """The loaded library whatever :data:`KERNEL_ENV` says, None when it is not built.

    Raises
    ------
    OSError
        When :data:`LIBRARY` exists but does not load (a broken build, not a missing compiler).
    """
    if not LIBRARY.is_file():
        return None
    # PyDLL keeps the GIL for the (short) call: nothing else in the node needs it meanwhile, and the call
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


@functools.cache
def _warn_numpy_path() -> None:
    """Say once per process that the slow path is in use, and why."""
    _LOG.warning(
        "ebrake_estimator: compiled kernels %s not built (no C compiler at build time?): MC dropout and the "
        "out-of-distribution terms use the numpy path, same results, slower",
        LIBRARY,
    )


def backend() -> str:
    """Implementation in use now, ``"compiled"`` or ``"numpy"``, from :data:`KERNEL_ENV` and the build.

    Raises
    ------
    ValueError
        When :data:`KERNEL_ENV` holds another value than ``auto``, ``compiled``, ``numpy`` or nothing.
    RuntimeError
        When it asks for ``compiled`` and :data:`LIBRARY` is not built.
    """
    choice = os.environ.get(KERNEL_ENV) or "auto"
    if choice not in _BACKENDS:
        raise ValueError(f"{KERNEL_ENV} must be one of {', '.join(_BACKENDS)} (or unset), got {choice!r}")
    if choice == "numpy":
        return "numpy"
    if compiled_library() is not None:
        return "compiled"
    if choice == "compiled":
        raise RuntimeError(f"{KERNEL_ENV}=compiled, but {LIBRARY} is not built (the package build needs a C compiler)")
    _warn_numpy_path()
    return "numpy"


def library() -> ctypes.PyDLL | None:
    """The compiled library when :func:`backend` is ``"compiled"``, else None (the numpy path)."""
    return compiled_library() if backend() == "compiled" else None


def _address(a: np.ndarray, dtype: type, ndim: int) -> int:
    """Data address of ``a``, after checking what C will assume about it (a wrong layout is memory corruption)."""
    if a.dtype != dtype or a.ndim != ndim or not a.flags.c_contiguous:
        raise ValueError(f"kernel array must be C-contiguous {np.dtype(dtype)}, {ndim}-d; got {a.dtype} {a.shape}")
    return a.ctypes.data


def seed_state(seed: int) -> np.ndarray:
    """Initial (a, b, c, counter) of numpy's SFC64 seeded with ``seed`` (>= 0), as the kernel's (4,) uint64 state."""
    return np.array(np.random.SFC64(seed).state["state"]["state"], dtype=np.uint64)


def _numpy_raw(generator: np.random.SFC64, state: np.ndarray, count: int) -> np.ndarray:
    """The next ``count`` raw draws of numpy's SFC64 from ``state`` (advanced in place), through ``generator``."""
    generator.state = {"bit_generator": "SFC64", "state": {"state": state}, "has_uint32": 0, "uinteger": 0}
    raw = generator.random_raw(count)
    state[:] = generator.state["state"]["state"]
    return raw


def fill_raw(state: np.ndarray, out: np.ndarray) -> None:
    """Fill ``out`` (uint64) with the next raw SFC64 draws and advance ``state`` (4 uint64: a, b, c, counter)."""
    if state.shape != (4,):
        raise ValueError(f"state must have shape (4,), got {state.shape}")
    state_address, out_address = _address(state, np.uint64, 1), _address(out, np.uint64, 1)
    lib = library()
    if lib is None:
        out[:] = _numpy_raw(np.random.SFC64(), state, out.size)
    else:
        lib.ebrake_mc_fill_raw(state_address, out_address, out.size)


def _check_network(
    w1: np.ndarray, b1: np.ndarray, weights: np.ndarray, thresholds: np.ndarray, state: np.ndarray, samples: int
) -> None:
    """Raise ValueError unless the arrays have the shapes of the module docstring's layouts."""
    hidden = w1.shape[1]
    layers = weights.shape[0]
    if b1.shape != (hidden,) or weights.shape != (layers, hidden, hidden + 1) or thresholds.shape != (layers,):
        raise ValueError(
            f"inconsistent kernel shapes: w1 {w1.shape}, b1 {b1.shape}, weights {weights.shape}, "
            f"thresholds {thresholds.shape}"
        )
    if state.shape != (4,) or samples < 1:
        raise ValueError(f"state must be (4,) and samples >= 1, got {state.shape} and {samples}")


def _check_batch(x: np.ndarray, out: np.ndarray, results: np.ndarray, inputs: int, samples: int) -> None:
    """Raise ValueError unless ``x`` (B, 2 n), ``out`` (B or 1, S) and ``results`` (B, 3) fit together."""
    count = x.shape[0]
    if x.shape != (count, inputs) or results.shape != (count, 3) or out.shape[1:] != (samples,):
        raise ValueError(f"inconsistent batch shapes: x {x.shape}, out {out.shape}, results {results.shape}")
    if out.shape[0] not in (1, count):
        raise ValueError(f"out must have 1 or {count} rows, got {out.shape[0]}")


class Kernel:
    """MC-dropout passes of windows with fixed weights, generator state and scratch, in the compiled library.

    Parameters
    ----------
    w1, b1, weights, thresholds : np.ndarray
        The network in the layouts of the module docstring.
    state : np.ndarray
        (4,) uint64 SFC64 state, advanced in place (write a new seed into it to reseed).
    samples : int
        Passes S per window, >= 1.

    Raises
    ------
    RuntimeError
        When the compiled library is not built.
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
        lib = compiled_library()
        if lib is None:
            raise RuntimeError(f"{LIBRARY} is not built (the package build needs a C compiler)")
        self._lib = lib
        _check_network(w1, b1, weights, thresholds, state, samples)
        self._inputs, hidden = w1.shape
        layers = weights.shape[0]
        self.samples = samples
        block = int(lib.ebrake_mc_block())  # the passes C computes together: sizes the activation scratch
        # Kept referenced: C holds only their addresses.
        self._arrays = (
            w1,
            b1,
            weights,
            thresholds,
            state,
            np.empty((hidden * layers * samples + 3) // 4, dtype=np.uint64),
            np.empty((2, hidden, block), dtype=np.float32),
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
        status = self._lib.ebrake_mc_predict_window(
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
        _check_batch(x, out, results, self._inputs, self.samples)
        return int(
            self._lib.ebrake_mc_predict_windows(
                _address(x, np.float64, 2),
                x.shape[0],
                self._inputs,
                _address(out, np.float32, 2),
                out.shape[0],
                self.samples,
                *self._network,
                _address(results, np.float64, 2),
            )
        )


class NumpyKernel:
    """:class:`Kernel`'s passes in numpy, for a machine without the compiled library: same arguments and methods.

    Every sum is taken in C's order and every product rounded where C rounds it, so the outputs equal the
    compiled kernel's bit for bit (it is built without FMA contraction; numpy's elementwise float operations
    are IEEE on every CPU), which a matrix product would not give (BLAS sums in its own, CPU-dependent order).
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
        _check_network(w1, b1, weights, thresholds, state, samples)
        self._inputs, self._hidden = w1.shape
        self.samples = samples
        self._w1, self._b1, self._weights, self._thresholds, self._state = w1, b1, weights, thresholds, state
        self._generator = np.random.SFC64()
        self._block = min(samples, _NUMPY_BLOCK)
        self._scratch = np.empty(self._hidden * self._hidden * self._block, dtype=np.float32)

    def window(self, x: np.ndarray, out: np.ndarray) -> tuple[float, float, float] | None:
        """As :meth:`Kernel.window`."""
        if x.shape != (self._inputs,) or out.shape != (self.samples,):
            raise ValueError(f"window must be ({self._inputs},) and out ({self.samples},), got {x.shape}, {out.shape}")
        if not np.isfinite(x).all():
            return None
        return self._passes(x, out)

    def windows(self, x: np.ndarray, out: np.ndarray, results: np.ndarray) -> int:
        """As :meth:`Kernel.windows`."""
        _check_batch(x, out, results, self._inputs, self.samples)
        for i, row in enumerate(x):
            if not np.isfinite(row).all():
                return i + 1
            results[i] = self._passes(row, out[i if out.shape[0] > 1 else 0])
        return 0

    def _linear(self, bias: np.ndarray, factors: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """bias[:, None] + sum over i of factors[i, :, None] * inputs[i], added in i order: (rows, passes) float32."""
        n, rows = factors.shape
        terms = self._scratch[: n * rows * inputs.shape[1]].reshape(n, rows, inputs.shape[1])
        np.multiply(factors[:, :, None], inputs[:, None, :], out=terms)
        acc = np.empty((rows, inputs.shape[1]), dtype=np.float32)
        acc[:] = bias[:, None]
        # One add per term, in C's order (a reduction would leave the order to numpy: pairwise on a fast axis).
        for term in terms:
            np.add(acc, term, out=acc)
        return acc

    def _passes(self, x: np.ndarray, out: np.ndarray) -> tuple[float, float, float]:
        hidden, s = self._hidden, self.samples
        weights, thresholds = self._weights, self._thresholds
        layers = weights.shape[0]
        # The window slip picks the variance band, and h1's signs pick the active units, hence how many
        # uniforms the window consumes: both are sequential sums in C (accumulate is one too).
        window_slip = float(np.add.accumulate(x[0::2])[-1]) / (self._inputs // 2)
        h = np.add.accumulate(np.vstack([self._b1, x[:, None] * self._w1]), axis=0)[-1]
        active = np.flatnonzero(h > 0.0)
        k = active.size
        units = k + hidden * (layers - 1)
        uniforms = _numpy_raw(self._generator, self._state, (units * s + 3) // 4).view(np.uint16)
        first_masks = uniforms[: k * s].reshape(k, s)
        later_masks = uniforms[k * s : units * s].reshape(layers - 1, hidden, s)
        rows = [hidden] * (layers - 1) + [1]
        first = weights[0, : rows[0]]
        # (mask * h1) W^T = mask (diag(h1) W^T), each product of a double and a float rounded to float as in C.
        folded = (h[active, None] * first[:, active].T).astype(np.float32)
        for s0 in range(0, s, self._block):
            block = slice(s0, min(s0 + self._block, s))
            a = self._linear(first[:, hidden], folded, (first_masks[:, block] >= thresholds[0]).astype(np.float32))
            for layer in range(1, layers):
                # ReLU and dropout in one select, as in C.
                a = np.where((a > 0.0) & (later_masks[layer - 1][:, block] >= thresholds[layer]), a, np.float32(0.0))
                w = weights[layer, : rows[layer]]
                a = self._linear(w[:, hidden], w[:, :hidden].T, a)
            out[block] = a[0]
        # Moments as C takes them: in double about the first pass, sequential sums.
        first_pass = float(out[0])
        d = out.astype(np.float64) - first_pass
        shift = float(np.add.accumulate(d)[-1]) / s
        variance = float(np.add.accumulate(d * d)[-1]) / s - shift * shift
        return first_pass + shift, variance if variance > 0.0 else 0.0, window_slip


def make_kernel(
    w1: np.ndarray, b1: np.ndarray, weights: np.ndarray, thresholds: np.ndarray, state: np.ndarray, samples: int
) -> Kernel | NumpyKernel:
    """A :class:`Kernel`, or a :class:`NumpyKernel` where :func:`backend` says ``"numpy"``; arguments as Kernel's."""
    cls = Kernel if backend() == "compiled" else NumpyKernel
    return cls(w1, b1, weights, thresholds, state, samples)
