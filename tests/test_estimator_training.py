"""Training, MC-dropout uncertainty, calibration and metrics against cases with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy import stats

from ebrake_estimator.calibration import (
    Calibration,
    conformal_bands,
    conformal_rescale,
    fit_max_likelihood,
    mc_dropout,
    residual_sigma,
)
from ebrake_estimator.dataset import DatasetConfig, WindowSet, build_split
from ebrake_estimator.metrics import coverage, gaussian_nll, reliability, rmse, spearman, summarize, z_score
from ebrake_estimator.model import MlpConfig, SlipMLP
from ebrake_estimator.training import TrainingConfig, fit_normalization, predict, train

torch.set_num_threads(1)
FAST = TrainingConfig(name="fast", optimizer="adam", lr=3e-3, weight_decay=0.0, epochs=8, batch_size=128)


def linear_case(n: int, seed: int) -> WindowSet:
    """Windows whose target is the mean slip of the window: a linear map a network must learn."""
    rng = np.random.default_rng(seed)
    x = np.empty((n, 30), dtype=np.float32)
    x[:, 0::2] = rng.uniform(0.0, 0.4, (n, 15))
    x[:, 1::2] = rng.uniform(0.0, 1.0, (n, 15))
    target = x[:, 0::2].mean(axis=1).astype(np.float32)
    return WindowSet(x=x, target=target, curve_id=np.zeros(n, np.int32), noisy=np.zeros(n, bool), slip=target)


def test_short_training_reduces_loss_and_learns_a_linear_map() -> None:
    train_set, val_set = linear_case(4_000, 0), linear_case(1_000, 1)
    result = train(MlpConfig(dropout=0.05), FAST, train_set, val_set, progress=False)
    losses = [h["train_loss"] for h in result.history]
    assert len(losses) == FAST.epochs
    assert losses[-1] < 0.5 * losses[0]
    # Predicting the mean target alone gives RMSE = std(target); learning must beat it by far.
    assert result.history[-1]["val_rmse"] < 0.25 * float(np.std(val_set.target))
    assert not result.model.training


def test_training_on_burckhardt_windows_beats_the_constant_predictor() -> None:
    config = DatasetConfig(name="tiny", n_train=6, n_val=1, n_test=1, points=400, seed=2)
    train_set, val_set = build_split(config, "train"), build_split(config, "val")
    result = train(MlpConfig(), FAST, train_set, progress=False)
    error = rmse(predict(result.model, val_set.x), val_set.target)
    baseline = rmse(np.full(len(val_set), train_set.target.mean()), val_set.target)
    assert error < 0.6 * baseline


def test_normalization_is_fitted_on_training_inputs_and_output_is_in_slip_units() -> None:
    train_set = linear_case(2_000, 3)
    result = train(MlpConfig(), TrainingConfig(name="one", optimizer="adam", epochs=1), train_set, progress=False)
    x64 = train_set.x.astype(np.float64)
    np.testing.assert_allclose(result.model.input_mean.numpy(), x64.mean(axis=0), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(result.model.input_std.numpy(), x64.std(axis=0), rtol=1e-5)
    # The target scaling is folded into the head: raw predictions live where the targets live.
    assert abs(predict(result.model, train_set.x).mean() - train_set.target.mean()) < 0.5 * train_set.target.std()


def test_training_is_reproducible_by_seed() -> None:
    data = linear_case(1_000, 4)
    config = TrainingConfig(name="one", optimizer="adam", epochs=1, batch_size=100)
    a = train(MlpConfig(), config, data, progress=False).model.state_dict()
    b = train(MlpConfig(), config, data, progress=False).model.state_dict()
    for key in a:
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=0)


def test_fit_normalization_matches_numpy() -> None:
    x = np.random.default_rng(0).normal(3.0, 2.0, (500, 4)).astype(np.float32)
    mean, std = fit_normalization(x)
    np.testing.assert_allclose(mean.numpy(), x.astype(float).mean(axis=0), rtol=1e-6)
    np.testing.assert_allclose(std.numpy(), x.astype(float).std(axis=0), rtol=1e-6)


@pytest.mark.parametrize(("field", "value"), [("lr", 0.0), ("epochs", 0), ("momentum", 1.0), ("optimizer", "rmsprop")])
def test_invalid_training_settings_name_the_field(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=f"TrainingConfig.{field}"):
        TrainingConfig(**{field: value})


def test_mc_dropout_has_positive_sigma_and_tracks_the_deterministic_output() -> None:
    torch.manual_seed(0)
    model = SlipMLP(MlpConfig()).eval()
    x = torch.rand(64, 30)
    mean, var = mc_dropout(model, x, samples=500, batch_size=16, seed=0)
    assert mean.shape == var.shape == (64,)
    assert np.all(var > 0.0)
    # Inverted dropout keeps the expected activation of each unit, so the mean is close to eval mode.
    deterministic = predict(model, x)
    assert np.max(np.abs(mean - deterministic)) < 6.0 * np.sqrt(var.max() / 500) + 0.02
    again = mc_dropout(model, x, samples=500, batch_size=16, seed=0)
    np.testing.assert_array_equal(mean, again[0])
    assert not model.training


def test_mc_dropout_without_dropout_is_the_deterministic_network() -> None:
    torch.manual_seed(0)
    model = SlipMLP(MlpConfig(dropout=0.0))
    x = torch.rand(10, 30)
    mean, var = mc_dropout(model, x, samples=4, seed=0)
    np.testing.assert_allclose(mean, predict(model, x), atol=1e-6)
    np.testing.assert_allclose(var, 0.0, atol=1e-12)


def test_mc_dropout_variance_matches_a_full_forward_reference() -> None:
    torch.manual_seed(1)
    model = SlipMLP(MlpConfig())
    x = torch.rand(5, 30)
    mean, var = mc_dropout(model, x, samples=4_000, seed=0)
    model.train()
    with torch.no_grad():
        passes = torch.stack([model(x) for _ in range(4_000)]).double()
    model.eval()
    np.testing.assert_allclose(mean, passes.mean(0).numpy(), atol=4.0 * np.sqrt(var.max() / 4_000) * math.sqrt(2))
    np.testing.assert_allclose(var, passes.var(0).numpy(), rtol=0.12)


def test_coverage_of_a_known_gaussian() -> None:
    rng = np.random.default_rng(0)
    n = 200_000
    mean, std = rng.normal(0.1, 0.05, n), rng.uniform(0.001, 0.02, n)
    truth = mean + std * rng.standard_normal(n)
    assert coverage(mean, std, truth, 0.95) == pytest.approx(0.95, abs=0.002)
    # Doubling sigma widens the interval to +-3.92 sigma_true: probability 0.99991.
    assert coverage(mean, 2 * std, truth, 0.95) == pytest.approx(2 * stats.norm.cdf(3.919928) - 1, abs=1e-4)
    nominal, observed = reliability(mean, std, truth)
    np.testing.assert_allclose(observed, nominal, atol=0.005)


def test_coverage_counts_exactly_on_a_small_case() -> None:
    z = z_score(0.95)
    assert z == pytest.approx(1.959964, abs=1e-6)
    truth = np.array([0.0, 1.0, 1.9, 2.1, -1.95])
    assert coverage(np.zeros(5), np.ones(5), truth, 0.95) == pytest.approx(4 / 5)


def test_gaussian_nll_matches_scipy_and_metrics_split_by_slip() -> None:
    rng = np.random.default_rng(1)
    mean, std, truth = rng.normal(size=50), rng.uniform(0.5, 2.0, 50), rng.normal(size=50)
    assert gaussian_nll(mean, std, truth) == pytest.approx(-np.mean(stats.norm.logpdf(truth, mean, std)), rel=1e-12)
    assert spearman(np.arange(10.0), np.arange(10.0) ** 3) == pytest.approx(1.0)
    slip = np.where(np.arange(50) < 20, 0.05, 0.2)
    summary = summarize(mean, truth, slip, std)
    assert summary["low_slip"]["n"] == 20 and summary["high_slip"]["n"] == 30
    assert summary["low_slip"]["rmse"] == pytest.approx(rmse(mean[:20], truth[:20]))
    expected_ratio = std[:20].mean() / std[20:].mean()
    assert summary["std_ratio_low_high"]["value"] == pytest.approx(expected_ratio)


def test_residual_sigma_and_max_likelihood_recover_a_known_noise_model() -> None:
    rng = np.random.default_rng(2)
    n = 100_000
    mc_var = rng.uniform(0.0, 4e-4, n)
    true_var = 2.0 * mc_var + 1e-4
    truth = rng.standard_normal(n) * np.sqrt(true_var)
    mean = np.zeros(n)
    moment = residual_sigma(mean, mc_var, truth)
    # E[e^2] - E[var_mc] = (2 - 1) E[var_mc] + 1e-4 = 3e-4.
    assert moment.sigma_obs == pytest.approx(3e-4, rel=0.03)
    assert moment.mc_scale == 1.0
    fitted = fit_max_likelihood(mean, mc_var, truth)
    assert fitted.mc_scale == pytest.approx(2.0, rel=0.05)
    assert fitted.sigma_obs == pytest.approx(1e-4, rel=0.1)
    np.testing.assert_allclose(fitted.variance(mc_var), fitted.mc_scale * mc_var + fitted.sigma_obs)


def test_residual_sigma_is_floored() -> None:
    assert residual_sigma(np.zeros(3), np.ones(3), np.zeros(3)).sigma_obs == pytest.approx(1e-8)
    with pytest.raises(ValueError, match="Calibration.sigma_obs"):
        Calibration(sigma_obs=-1.0)


def test_conformal_rescale_hits_the_nominal_coverage_and_leaves_a_calibrated_model_alone() -> None:
    rng = np.random.default_rng(3)
    n = 50_000
    mc_var = rng.uniform(1e-6, 1e-4, n)
    # Student-t errors (3 dof): heavier tails than the Gaussian the variance model assumes.
    truth = rng.standard_t(3, n) * np.sqrt(mc_var)
    mean = np.zeros(n)
    base = Calibration(sigma_obs=1e-8, mc_scale=1.0)
    rescaled = conformal_rescale(base, mean, mc_var, truth, level=0.95)
    assert coverage(mean, rescaled.std(mc_var), truth, 0.95) == pytest.approx(0.95, abs=0.001)
    # The t(3) 97.5% quantile is 3.182, so the scale on the variance is (3.182 / 1.960)^2 = 2.64.
    assert rescaled.mc_scale == pytest.approx((stats.t.ppf(0.975, 3) / z_score(0.95)) ** 2, rel=0.05)
    assert rescaled.method == "residual+conformal"
    gaussian = rng.standard_normal(n) * np.sqrt(mc_var)
    assert conformal_rescale(base, mean, mc_var, gaussian).mc_scale == pytest.approx(1.0, abs=0.05)


def test_conformal_bands_cover_each_slip_band_where_one_global_scale_does_not() -> None:
    # Errors 4x wider at low slip than the MC variance says, 0.5x at high slip: a global scale splits the
    # difference (under-covers low, over-covers high); per-band scales restore 95 % in each band, and the band
    # factors are the closed-form (z-quantile ratio)^2 of a Gaussian with the band's true spread.
    rng = np.random.default_rng(5)
    n = 120_000
    slip = rng.uniform(0.0, 0.4, n)
    mc_var = rng.uniform(1e-6, 1e-4, n)
    spread = np.where(slip < 0.04, 4.0, np.where(slip < 0.15, 1.0, 0.5))
    truth = rng.standard_normal(n) * np.sqrt(mc_var) * spread
    mean = np.zeros(n)
    base = Calibration(sigma_obs=1e-8, mc_scale=1.0)
    edges = (0.04, 0.15)
    marginal = conformal_rescale(base, mean, mc_var, truth)
    banded = conformal_bands(marginal, mean, mc_var, truth, slip, edges=edges)
    assert banded.slip_edges == edges and banded.method == "residual+conformal+bands"
    band = np.searchsorted(edges, slip, side="right")
    for i, width in enumerate((4.0, 1.0, 0.5)):
        rows = band == i
        got = coverage(mean[rows], banded.std(mc_var[rows], slip[rows]), truth[rows], 0.95)
        assert got == pytest.approx(0.95, abs=0.004), (i, got)
        assert banded.band_scales[i] * marginal.mc_scale == pytest.approx(width**2, rel=0.05)
    low = band == 0
    assert coverage(mean[low], marginal.std(mc_var[low]), truth[low], 0.95) < 0.8
    assert coverage(mean[~low], marginal.std(mc_var[~low]), truth[~low], 0.95) > 0.98
    with pytest.raises(ValueError, match="slip bands"):
        banded.variance(mc_var)
    with pytest.raises(ValueError, match=r"band \[0.5, inf\) holds 0 windows"):
        conformal_bands(marginal, mean, mc_var, truth, slip, edges=(0.5,))


def test_calibration_band_fields_are_checked() -> None:
    for edges, scales, match in (
        ((0.1, 0.05), (1.0, 1.0, 1.0), "slip_edges must be strictly increasing"),
        ((0.0,), (1.0, 1.0), "slip_edges must be strictly increasing in \\(0, 1\\)"),
        ((0.1,), (1.0,), "band_scales must be empty or hold len\\(slip_edges\\) \\+ 1 = 2 values"),
        ((0.1,), (1.0, math.nan), "band_scales must be finite numbers > 0"),
        ((0.1,), (1.0, 0.0), "band_scales must be finite numbers > 0"),
    ):
        with pytest.raises(ValueError, match="Calibration." + match):
            Calibration(sigma_obs=1e-6, slip_edges=edges, band_scales=scales)
    stored = Calibration(sigma_obs=1e-6, slip_edges=[0.1], band_scales=[2.0, 0.5])  # as a torch file hands them back
    assert stored.slip_edges == (0.1,) and stored.band_scales == (2.0, 0.5)
    np.testing.assert_allclose(stored.variance([1e-4, 1e-4], [0.05, 0.2]), [2.0 * 1.01e-4, 0.5 * 1.01e-4])
