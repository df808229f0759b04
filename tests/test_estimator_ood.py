"""Out-of-distribution score: a small ensemble trained on a small cube flags curves far outside the cube."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from ebrake_common.friction import Burckhardt
from ebrake_estimator import mc_kernel
from ebrake_estimator.calibration import SLIP_BAND_EDGES, Calibration
from ebrake_estimator.curve_family import physical_curve
from ebrake_estimator.dataset import DATASET_CONFIGS, build_split, curve_splits, curve_windows
from ebrake_estimator.ensemble import EnsemblePredictor
from ebrake_estimator.model import MlpConfig, mlp_weights
from ebrake_estimator.ood import OodModel, envelope, fit_spread_scales
from ebrake_estimator.training import TrainingConfig, train

DATA = replace(DATASET_CONFIGS["cube"], n_train=100, n_val=40, n_test=40, windows_per_curve=30)
GRID = np.linspace(0.0, 1.0, 201)


@pytest.fixture(scope="module")
def predictor() -> EnsemblePredictor:
    recipe = TrainingConfig(name="unit", optimizer="adam", lr=3e-3, weight_decay=0.0, epochs=2, batch_size=256)
    train_set = build_split(DATA, "train")
    members = [
        mlp_weights(train(MlpConfig(hidden=16, dropout=0.05), replace(recipe, seed=s), train_set, progress=False).model)
        for s in range(2)
    ]
    curves = [c for _, c in curve_splits(DATA)["train"]]
    grid, low, high = envelope(np.array([c.mu(GRID) for c in curves]), GRID)
    val = build_split(DATA, "val")
    raw = EnsemblePredictor(members, Calibration(sigma_obs=1e-8), samples=60)
    spread = fit_spread_scales(raw.member_means(val.x), val.slip, SLIP_BAND_EDGES, 0.98)
    ood = OodModel(grid, low, high, 0.03, 0.45, 0.05, SLIP_BAND_EDGES, spread)
    return EnsemblePredictor(members, Calibration(sigma_obs=1e-6), samples=60, ood=ood)


def flagged(predictor: EnsemblePredictor, curve: Burckhardt, curve_id: int) -> float:
    # Below slip 0.1 every curve of the cube rises from 0 and an ice-like start fits a slow cube curve:
    # only windows past that can tell (docs/estimator.md, "Out-of-distribution measure").
    ws = curve_windows(curve, DATA, curve_id)
    ws = ws.select(ws.slip >= 0.1)
    return float(np.mean(predictor.predict_batch(ws.x).ood_score >= 1.0))


def test_held_out_cube_curves_are_rarely_flagged(predictor: EnsemblePredictor) -> None:
    test = build_split(DATA, "test")
    assert float(np.mean(predictor.predict_batch(test.x).ood_score >= 1.0)) < 0.10


@pytest.mark.parametrize(
    "curve",
    [
        Burckhardt(0.05, 306.39, 0.0001),  # ice-like: peak friction 0.05, half the cube's lowest
        physical_curve(3.0, 0.15, 4.0),  # twice the cube's highest peak friction
        physical_curve(0.5, 0.15, 4.0),  # inside the cube: the control
    ],
    ids=["ice", "sticky", "inside"],
)
def test_curves_far_outside_the_cube_are_flagged(predictor: EnsemblePredictor, curve: Burckhardt) -> None:
    inside = curve.peak_friction < 1.0 and curve.peak_friction > 0.1
    fraction = flagged(predictor, curve, 90_000)
    if inside:
        assert fraction < 0.10
    else:
        assert fraction > 0.90


def test_locked_wheel_windows_are_flagged(predictor: EnsemblePredictor) -> None:
    curve = physical_curve(0.8, 0.13, 4.4)
    slip = np.full((20, 15), 0.97) + np.linspace(0.0, 0.02, 15)
    x = np.empty((20, 30))
    x[:, 0::2], x[:, 1::2] = slip, curve.mu(slip)
    assert (predictor.predict_batch(x).ood_score >= 1.0).all()


def test_spread_term_is_the_member_disagreement_over_its_band_scale() -> None:
    ood = OodModel((0.0, 1.0), (0.0, 0.0), (2.0, 2.0), 0.03, 0.45, 0.05, (0.1,), (0.01, 0.002))
    means = np.array([[0.10, 0.12], [0.10, 0.104]])
    np.testing.assert_allclose(ood.spread_score(means, np.array([0.05, 0.2])), [0.01 / 0.01, 0.002 / 0.002])


# -- both paths' terms (compiled, numpy) against the numpy formulas of the module docstring -----------------


@pytest.fixture(params=["compiled", "numpy"])
def kernel_path(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """Runs a test on each implementation of the terms (``mc_kernel.KERNEL_ENV``, read when an OodModel is made)."""
    if request.param == "compiled" and mc_kernel.compiled_library() is None:
        pytest.skip("compiled kernels not built (no C compiler at build time)")
    monkeypatch.setenv(mc_kernel.KERNEL_ENV, request.param)
    return request.param


def _reference_terms(ood: OodModel, windows: np.ndarray) -> np.ndarray:
    grid, low, high = (np.asarray(a) for a in (ood.slip_grid, ood.mu_low, ood.mu_high))
    slip, mu = windows[:, 0::2], windows[:, 1::2]
    inside = np.clip(slip, grid[0], grid[-1])
    lo, hi = np.interp(inside, grid, low), np.interp(inside, grid, high)
    mu_excess = np.maximum(np.maximum(lo - mu, mu - hi), 0.0) / ood.mu_tolerance
    slip_excess = np.maximum(slip - ood.slip_high, 0.0) / ood.slip_tolerance
    envelope_term = np.median(np.maximum(mu_excess, slip_excess), axis=1)
    lam, y = slip[:, None, :], mu[:, None, :]
    f, g = 1.0 - np.exp(-np.asarray(ood.fit_b2)[None, :, None] * lam), -lam
    ff, fg, gg = (f * f).sum(2), (f * g).sum(2), (g * g).sum(2)
    fy, gy, yy = (f * y).sum(2), (g * y).sum(2), (y * y).sum(2)
    det = ff * gg - fg * fg
    b1, b3 = (gg * fy - fg * gy) / det, (ff * gy - fg * fy) / det
    misfit = np.sqrt(np.maximum(yy - b1 * fy - b3 * gy, 0.0).min(axis=1) / slip.shape[1]) / ood.fit_scale
    b = np.asarray(ood.library)
    model = b[None, :, 0, None] * (1.0 - np.exp(-b[None, :, 1, None] * lam)) - b[None, :, 2, None] * lam
    family = np.sqrt(((y - model) ** 2).mean(axis=2).min(axis=1)) / ood.library_scale
    return np.stack([envelope_term, misfit, family], axis=1)


def _cube_like_model() -> OodModel:
    grid = np.linspace(0.0, 0.5, 26)
    library = tuple((1.0 + 0.2 * k, 20.0 + 5 * k, 0.3) for k in range(40))
    return OodModel(grid, 0.3 * (1 - np.exp(-20 * grid)), 1.1 * (1 - np.exp(-30 * grid)), 0.03, 0.45, 0.05,
                    fit_b2=tuple(np.geomspace(5.0, 300.0, 16)), fit_scale=0.004, library=library,
                    library_scale=0.01)  # fmt: skip


@pytest.mark.parametrize("pairs", [15, 4])
def test_terms_equal_the_numpy_formulas(kernel_path: str, pairs: int) -> None:
    rng = np.random.default_rng(7)
    ood = _cube_like_model()
    slip = rng.uniform(-0.05, 0.7, (200, pairs))  # below and beyond the grid, beyond slip_high
    windows = np.empty((200, 2 * pairs))
    windows[:, 0::2], windows[:, 1::2] = slip, rng.uniform(-0.1, 1.3, (200, pairs))
    windows[0, 0:6:2] = np.asarray(ood.slip_grid)[[3, 0, -1]]  # on knots, where the interpolation takes the knot
    # Not bits: the C code's exp is libm's, numpy's its own on some CPUs, and the formulas sum pairwise.
    np.testing.assert_allclose(ood.terms(windows), _reference_terms(ood, windows), rtol=1e-9, atol=1e-12)


@pytest.mark.skipif(mc_kernel.compiled_library() is None, reason="compiled kernels not built")
def test_numpy_terms_equal_the_compiled_ones_on_estimator_windows(monkeypatch: pytest.MonkeyPatch) -> None:
    # Windows as the estimator sees them (15 pairs near a road's curve over a slip span of 0.005 to 0.2), in
    # batches larger than numpy_terms' chunk, with a degenerate one (all pairs at one slip).
    rng = np.random.default_rng(3)
    roads = [Burckhardt(1.2801, 23.99, 0.52), Burckhardt(0.857, 33.822, 0.347), Burckhardt(0.1946, 94.129, 0.0646)]
    windows = np.empty((300, 30))
    for row in windows:
        low = rng.uniform(0.0, 0.3)
        slip = rng.uniform(low, low + rng.uniform(0.005, 0.2), 15)
        row[0::2], row[1::2] = slip, roads[rng.integers(len(roads))].mu(slip) + rng.normal(0.0, 0.005, 15)
    windows[7, 0::2] = 0.1
    monkeypatch.setenv(mc_kernel.KERNEL_ENV, "compiled")
    compiled = _cube_like_model().terms(windows)
    monkeypatch.setenv(mc_kernel.KERNEL_ENV, "numpy")
    numpy_path = _cube_like_model().terms(windows)
    # Same operations in the same order; only numpy's exp may differ from libm's, by an ulp. The envelope
    # takes no exp, the family misfit is a sum of squares (no cancellation): both hold to 1e-9.
    np.testing.assert_allclose(numpy_path[:, [0, 2]], compiled[:, [0, 2]], rtol=1e-9, atol=1e-12)
    # The Burckhardt misfit of a narrow window is yy - b1 fy - b3 gy, a difference of terms far larger than
    # itself: moving 30 % of the exps of these windows by an ulp moved it by at most 1.1e-7 score units (20
    # trials). 1e-5 of the flag threshold leaves about 100 times that.
    np.testing.assert_allclose(numpy_path[:, 1], compiled[:, 1], rtol=1e-9, atol=1e-5)


def test_terms_refuse_non_finite_or_misshapen_windows(kernel_path: str) -> None:
    ood = OodModel((0.0, 1.0), (0.0, 0.0), (2.0, 2.0), 0.03, 0.45, 0.05)
    with pytest.raises(ValueError, match="finite"):
        ood.terms(np.array([[0.1, np.nan, 0.2, 0.3]]))
    with pytest.raises(ValueError, match=r"\(B, 2 n\)"):
        ood.terms(np.zeros((2, 3)))
    no_fit_no_library = ood.terms(np.array([[0.1, 0.5, 0.2, 0.6]]))[:, 1:]
    np.testing.assert_array_equal(no_fit_no_library, [[0.0, 0.0]])
