"""The estimator's two kernel paths: the compiled library (ctypes) and its numpy equivalent, and how one is chosen.

The compiled kernel is tested against torch MC dropout and closed forms (test_mc_dropout.py) and the compiled
out-of-distribution terms against their numpy formulas (test_estimator_ood.py); here the numpy path is held to
the compiled one on the same inputs. The MC-dropout passes use only float additions, multiplications and
conversions, each rounded once (numpy's elementwise operations are IEEE on every CPU, and the library is
built with -ffp-contract=off), in the same order on the same raw stream: so they must be equal to the bit.
Any difference means the order of operations or the build flags changed.
"""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pytest

from ebrake_estimator import mc_kernel
from ebrake_estimator.mc_dropout import McDropoutConfig, McDropoutPredictor
from ebrake_estimator.mlp_weights import MlpWeights
from ebrake_estimator.ood import OodModel

ROOT = Path(__file__).resolve().parents[1]
needs_library = pytest.mark.skipif(
    mc_kernel.compiled_library() is None, reason="compiled kernels not built (no C compiler at build time)"
)


def _weights(
    hidden: int = 30, layers: int = 2, pairs: int = 15, dropout: tuple[float, ...] = (), seed: int = 0
) -> MlpWeights:
    """Random weights with a normalization of the order of real windows (slip 0..0.5, friction 0..1.2)."""
    rng = np.random.default_rng(seed)
    n_in = 2 * pairs
    shapes = [(hidden, n_in)] + [(hidden, hidden)] * (layers - 1) + [(1, hidden)]
    return MlpWeights(
        input_mean=rng.uniform(0.0, 0.4, n_in),
        input_std=rng.uniform(0.05, 0.25, n_in),
        weights=tuple(rng.normal(0.0, 1.0 / np.sqrt(shape[1]), shape) for shape in shapes),
        biases=tuple(rng.normal(0.0, 0.1, shape[0]) for shape in shapes),
        dropout=dropout or (0.2,) * layers,
    )


def _windows(count: int, pairs: int = 15, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    windows = np.empty((count, 2 * pairs))
    windows[:, 0::2] = rng.uniform(0.0, 0.5, (count, pairs))
    windows[:, 1::2] = rng.uniform(0.0, 1.2, (count, pairs))
    return windows


def _predictor(monkeypatch: pytest.MonkeyPatch, path: str, weights: MlpWeights, config: McDropoutConfig):
    monkeypatch.setenv(mc_kernel.KERNEL_ENV, path)
    predictor = McDropoutPredictor(weights, config)
    monkeypatch.delenv(mc_kernel.KERNEL_ENV)
    return predictor


def _no_active_units() -> MlpWeights:
    """A network whose first layer is off for every window in range: no uniform is drawn for it."""
    w = _weights(seed=5)
    return MlpWeights(w.input_mean, w.input_std, w.weights, (w.biases[0] - 100.0, *w.biases[1:]), w.dropout)


CASES = {
    "paper": (_weights(), 500),
    "deep-p0.5": (_weights(hidden=20, layers=3, dropout=(0.5, 0.5, 0.5), seed=2), 300),
    "one-layer": (_weights(hidden=8, layers=1, pairs=5, dropout=(0.3,), seed=3), 1000),
    "mixed-p": (_weights(dropout=(0.1, 0.5), seed=4), 200),
    "no-dropout": (_weights(dropout=(0.0, 0.0), seed=6), 64),
    "blocks-and-one-pass": (_weights(seed=7), 1025),  # the numpy path's blocks of 512, then a single pass
    "one-pass": (_weights(seed=8), 1),
    "sorted-pairs": (_weights(seed=9), 100),
    "no-active-units": (_no_active_units(), 100),
}


@needs_library
@pytest.mark.parametrize("case", CASES)
def test_numpy_path_equals_the_compiled_kernel_to_the_bit(case: str, monkeypatch: pytest.MonkeyPatch) -> None:
    weights, samples = CASES[case]
    if case == "sorted-pairs":
        weights = MlpWeights(weights.input_mean, weights.input_std, weights.weights, weights.biases,
                             weights.dropout, sort_pairs=True)  # fmt: skip
    config = McDropoutConfig(samples=samples, seed=11, observation_variance=1e-5, variance_scale=1.7,
                             slip_edges=(0.2, 0.3), band_scales=(2.0, 1.0, 0.5))  # fmt: skip
    compiled = _predictor(monkeypatch, "compiled", weights, config)
    numpy_path = _predictor(monkeypatch, "numpy", weights, config)
    windows = _windows(12, weights.inputs // 2)
    singles = [*windows[:4], windows[0]]  # the same window again draws fresh masks
    for window in singles:
        a, b = compiled.predict(window, return_samples=True), numpy_path.predict(window, return_samples=True)
        np.testing.assert_array_equal(a.samples, b.samples)
        assert (a.mean, a.sigma, a.mc_variance, a.window_slip) == (b.mean, b.sigma, b.mc_variance, b.window_slip)
    batch_a = compiled.predict_batch(windows, return_samples=True)
    batch_b = numpy_path.predict_batch(windows, return_samples=True)
    for field in ("samples", "mean", "sigma", "mc_variance", "window_slip"):
        np.testing.assert_array_equal(getattr(batch_a, field), getattr(batch_b, field), err_msg=field)
    # Both streams consumed the same number of draws.
    np.testing.assert_array_equal(compiled._state, numpy_path._state)
    if case == "no-dropout":
        assert np.all(batch_b.mc_variance == 0.0)


@needs_library
def test_both_kernels_stop_at_the_first_non_finite_window_without_drawing_for_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    weights, samples = CASES["paper"]
    results = {}
    for path in ("compiled", "numpy"):
        predictor = _predictor(monkeypatch, path, weights, McDropoutConfig(samples=samples, seed=3))
        windows = _windows(3)
        windows[1, 4] = np.nan
        out, moments = np.empty((3, samples), dtype=np.float32), np.zeros((3, 3))
        assert predictor._kernel.windows(windows, out, moments) == 2
        results[path] = moments[0], out[0], predictor._state.copy()
    for a, b in zip(results["compiled"], results["numpy"], strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("path", ["compiled", "numpy"])
def test_raw_draws_are_numpys_sfc64_on_both_paths(path: str, monkeypatch: pytest.MonkeyPatch) -> None:
    if path == "compiled" and mc_kernel.compiled_library() is None:
        pytest.skip("compiled kernels not built")
    monkeypatch.setenv(mc_kernel.KERNEL_ENV, path)
    state, reference = mc_kernel.seed_state(99), np.random.SFC64(99)
    for size in (1, 6, 4625):
        out = np.empty(size, dtype=np.uint64)
        mc_kernel.fill_raw(state, out)
        np.testing.assert_array_equal(out, reference.random_raw(size))
    np.testing.assert_array_equal(state, reference.state["state"]["state"])


@pytest.fixture
def library_absent(monkeypatch: pytest.MonkeyPatch, tmp_path):
    """The kernels as on a machine whose build had no C compiler: the library is not where they look."""
    monkeypatch.setattr(mc_kernel, "LIBRARY", tmp_path / mc_kernel.LIBRARY.name)
    monkeypatch.delenv(mc_kernel.KERNEL_ENV, raising=False)
    mc_kernel.compiled_library.cache_clear()
    mc_kernel._warn_numpy_path.cache_clear()
    yield
    monkeypatch.undo()
    mc_kernel.compiled_library.cache_clear()
    mc_kernel._warn_numpy_path.cache_clear()


def test_without_the_library_the_numpy_path_is_taken_with_one_warning_line(library_absent, caplog) -> None:
    weights, samples = CASES["paper"]
    with caplog.at_level(logging.WARNING, logger=mc_kernel.__name__):
        predictors = [McDropoutPredictor(weights, McDropoutConfig(samples=samples)) for _ in range(2)]
        OodModel((0.0, 1.0), (0.0, 0.0), (2.0, 2.0), 0.03, 0.45, 0.05).terms(_windows(2))
    assert all(isinstance(p._kernel, mc_kernel.NumpyKernel) for p in predictors)
    assert mc_kernel.backend() == "numpy"
    records = [r for r in caplog.records if r.name == mc_kernel.__name__]
    assert len(records) == 1 and "\n" not in records[0].getMessage()
    assert "numpy path" in records[0].getMessage() and str(mc_kernel.LIBRARY) in records[0].getMessage()
    predictors[0].predict(_windows(1)[0])


def test_asking_for_the_compiled_kernel_without_the_library_fails(library_absent, monkeypatch) -> None:
    monkeypatch.setenv(mc_kernel.KERNEL_ENV, "compiled")
    with pytest.raises(RuntimeError, match="not built"):
        McDropoutPredictor(CASES["paper"][0])


def test_an_unknown_kernel_choice_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(mc_kernel.KERNEL_ENV, "fortran")
    with pytest.raises(ValueError, match="EBRAKE_KERNEL must be one of auto, compiled, numpy"):
        mc_kernel.backend()


@pytest.mark.skipif(shutil.which(sysconfig.get_config_var("CC").split()[0]) is None, reason="no C compiler")
def test_the_package_build_compiled_the_kernels() -> None:
    # A compiler was there, so the optional Extension must have been built: the numpy path would hide a broken
    # build behind a slower estimator.
    assert mc_kernel.LIBRARY.is_file(), f"{mc_kernel.LIBRARY} missing: run scripts/setup.sh (colcon build)"
    assert mc_kernel.backend() == "compiled"


@pytest.mark.parametrize("module", ["ebrake_estimator.baseline", "ebrake_estimator.rls"])
def test_the_least_squares_baselines_do_not_load_the_kernel(module: str) -> None:
    code = f"import sys, {module}; print('ebrake_estimator.mc_kernel' in sys.modules)"
    src = [str(ROOT / "src" / package) for package in ("ebrake_common", "ebrake_estimator")]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [*src, os.environ.get("PYTHONPATH", "")])))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split() == ["False"], f"{module} imports the MC-dropout kernel"
