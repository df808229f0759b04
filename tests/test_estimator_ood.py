"""Out-of-distribution score: a small ensemble trained on a small cube flags curves far outside the cube."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from ebrake_estimator.calibration import SLIP_BAND_EDGES, Calibration
from ebrake_estimator.dataset import DATASET_CONFIGS, build_split, curve_splits, curve_windows, physical_curve
from ebrake_estimator.ensemble import EnsemblePredictor
from ebrake_estimator.model import MlpConfig, mlp_weights
from ebrake_estimator.ood import OodModel, envelope, fit_spread_scales
from ebrake_estimator.training import TrainingConfig, train
from ebrake_sim.friction import Burckhardt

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
