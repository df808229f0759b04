"""Fast MC-dropout inference against plain torch MC dropout and closed forms."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import torch
from scipy import stats
from torch import nn

from ebrake_estimator import mc_kernel
from ebrake_estimator.mc_dropout import McDropoutConfig, McDropoutPredictor
from ebrake_estimator.model import MlpConfig, SlipMLP

torch.set_num_threads(1)


def _model(config: MlpConfig | None = None, seed: int = 0) -> SlipMLP:
    """Random weights with a normalization of the order of real windows (slip 0..0.5, friction 0..1.2)."""
    config = config or MlpConfig()
    torch.manual_seed(seed)
    model = SlipMLP(config)
    n_in = 2 * config.window
    model.set_normalization(torch.rand(n_in) * 0.4, torch.rand(n_in) * 0.2 + 0.05)
    return model


def _windows(count: int, n_pairs: int = 15, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    windows = np.empty((count, 2 * n_pairs))
    windows[:, 0::2] = rng.uniform(0.0, 0.5, (count, n_pairs))
    windows[:, 1::2] = rng.uniform(0.0, 1.2, (count, n_pairs))
    return windows


@torch.no_grad()
def _torch_mc(model: SlipMLP, window: np.ndarray, samples: int, seed: int) -> np.ndarray:
    """The naive reference: the module in train mode on a batch of S copies of the window."""
    model.train()
    torch.manual_seed(seed)
    out = model(torch.as_tensor(window, dtype=torch.float32).expand(samples, -1))
    model.eval()
    return out.double().numpy()


def _moment_z(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """z-scores of the differences of mean and of (1/S) variance of two independent samples.

    Standard errors from the samples themselves: var/S for a mean, (m4 - var^2)/S for a variance.
    """

    def moments(x: np.ndarray) -> tuple[float, float, float, float]:
        d = x - x.mean()
        var = float(np.mean(d**2))
        return float(x.mean()), var, var / x.size, (float(np.mean(d**4)) - var**2) / x.size

    ma, va, se_ma, se_va = moments(a)
    mb, vb, se_mb, se_vb = moments(b)
    return (ma - mb) / math.sqrt(se_ma + se_mb), (va - vb) / math.sqrt(se_va + se_vb)


# |z| > 5 has probability 5.7e-7 under the null; with at most a few hundred z-scores per test a false alarm
# is below 1e-4, so no threshold here depends on the seeds drawn.
Z_LIMIT = 5.0
# Bonferroni-corrected two-sample KS level for the per-window distribution comparisons.
KS_FAMILY_LEVEL = 1e-3


@pytest.mark.parametrize(
    ("config", "continuous"),
    [
        (MlpConfig(), True),
        (MlpConfig(hidden=20, layers=3, dropout=0.5), True),
        (MlpConfig(window=5, hidden=8, layers=1, dropout=0.3), False),
    ],
    ids=["paper", "deep-p0.5", "one-layer"],
)
def test_single_window_statistics_agree_with_torch(config: MlpConfig, continuous: bool) -> None:
    model = _model(config)
    samples = 20_000
    predictor = McDropoutPredictor(model, McDropoutConfig(samples=samples, seed=7))
    windows = _windows(12, config.window)
    ks_p = []
    for i, window in enumerate(windows):
        fast = predictor.predict(window, return_samples=True)
        reference = _torch_mc(model, window, samples, seed=100 + i)
        z_mean, z_var = _moment_z(fast.samples.astype(np.float64), reference)
        assert abs(z_mean) < Z_LIMIT and abs(z_var) < Z_LIMIT, (i, z_mean, z_var)
        assert fast.mean == pytest.approx(float(np.mean(fast.samples, dtype=np.float64)), abs=1e-9)
        assert fast.mc_variance == pytest.approx(float(np.var(fast.samples.astype(np.float64))), rel=1e-9)
        ks_p.append(stats.ks_2samp(fast.samples, reference).pvalue)
    # One hidden layer of 8 units has at most 2^8 distinct outputs, which the two implementations round
    # differently in the last ulp: KS needs a continuous law, so there the closed-form test below stands in.
    if continuous:
        assert min(ks_p) > KS_FAMILY_LEVEL / len(windows)


def test_batch_statistics_agree_with_torch_and_single() -> None:
    model = _model()
    samples = 4_000
    windows = _windows(40)
    predictor = McDropoutPredictor(model, McDropoutConfig(samples=samples, seed=3))
    batch = predictor.predict_batch(windows, return_samples=True)
    assert batch.samples.shape == (40, samples)
    for i, window in enumerate(windows):
        z_mean, z_var = _moment_z(batch.samples[i].astype(np.float64), _torch_mc(model, window, samples, 200 + i))
        assert abs(z_mean) < Z_LIMIT and abs(z_var) < Z_LIMIT, (i, z_mean, z_var)
    np.testing.assert_allclose(batch.mean, batch.samples.astype(np.float64).mean(axis=1), atol=1e-9)
    np.testing.assert_allclose(batch.mc_variance, batch.samples.astype(np.float64).var(axis=1), rtol=1e-9)


def test_one_layer_moments_match_the_closed_form() -> None:
    # y = b + sum_j m_j h_j w_j / (1 - p), m_j ~ Bernoulli(1 - p) independent: E y is the dropout-free output
    # and Var y = sum_j (h_j w_j)^2 p / (1 - p).
    config = MlpConfig(window=15, hidden=30, layers=1, dropout=0.2)
    model = _model(config, seed=4)
    samples = 100_000
    predictor = McDropoutPredictor(model, McDropoutConfig(samples=samples, seed=11))
    p = config.dropout
    with torch.no_grad():
        head = model.head.weight[0].double().numpy()
    for window in _windows(10, seed=5):
        x = torch.as_tensor(window, dtype=torch.float32)[None]
        with torch.no_grad():
            h = model.body[1](model.body[0]((x - model.input_mean) / model.input_std))[0].double().numpy()
            expected = float(model.eval()(x)[0])
        exact_var = float(np.sum((h * head) ** 2) * p / (1 - p))
        fast = predictor.predict(window, return_samples=True)
        d = fast.samples.astype(np.float64) - fast.mean
        se_var = math.sqrt((np.mean(d**4) - fast.mc_variance**2) / samples)
        assert abs(fast.mean - expected) < Z_LIMIT * math.sqrt(exact_var / samples) + 1e-6
        assert abs(fast.mc_variance - exact_var) < Z_LIMIT * se_var


def _stream_passes(model: SlipMLP, windows: np.ndarray, samples: int, generator: np.random.SFC64) -> np.ndarray:
    """Pass outputs (B, S) in float64 from the generator's raw stream, as the module documents its use.

    Per window (of ``predict``, or each of ``predict_batch`` in turn) fresh 16-bit uniforms, four per raw
    draw, consumed in order and unit-major: first the first dropout's active units, then all units of each
    later dropout; a unit is dropped when its uniform is below round(p 2^16) and kept units are scaled by
    2^16 / (2^16 - that threshold).
    """
    linears = [m for m in model.body if isinstance(m, nn.Linear)] + [model.head]
    drops = [m.p for m in model.body if isinstance(m, nn.Dropout)]
    with torch.no_grad():
        weights = [(lin.weight.double().numpy(), lin.bias.double().numpy()) for lin in linears]
        z = (torch.as_tensor(windows) - model.input_mean.double()) / model.input_std.double()
    w, b = weights[0]
    h = np.maximum(z.numpy() @ w.T + b, 0.0)
    out = np.empty((len(windows), samples))
    for window in range(len(windows)):
        group = [window]
        units = np.flatnonzero(h[window])
        columns = samples
        widths = [units.size] + [weights[i][0].shape[1] for i in range(2, len(weights))]
        total = columns * sum(widths)
        uniforms = generator.random_raw((total + 3) // 4).view(np.uint16)[:total]
        x = np.zeros((columns, h.shape[1]))
        x[:, units] = np.repeat(h[group][:, units], samples, axis=0)
        offset = 0
        for layer, p in enumerate(drops):
            width = x.shape[1] if layer else units.size
            threshold = min(round(p * 65536), 65535)
            keep = uniforms[offset : offset + width * columns].reshape(width, columns).T >= threshold
            cols = units if layer == 0 else slice(None)
            x[:, cols] *= keep * (65536 / (65536 - threshold))
            offset += width * columns
            w, b = weights[layer + 1]
            x = x @ w.T + b
            if layer + 1 < len(drops):
                x = np.maximum(x, 0.0)
        out[group] = x.reshape(len(group), samples)
    return out


@pytest.mark.parametrize("second_p", [0.2, 0.5], ids=["common-p", "mixed-p"])
def test_masks_are_fresh_raw_draws_used_once(second_p: float) -> None:
    # Equality with a float64 reference that draws from its own copy of the generator: reusing, skipping or
    # reordering any bits, within or across calls, moves every later pass by far more than float32 rounding.
    model = _model()
    model.body[5].p = second_p
    samples, seed = 300, 17
    predictor = McDropoutPredictor(model, McDropoutConfig(samples=samples, seed=seed))
    windows = _windows(3)
    single = np.concatenate([windows, windows[:1]])  # the same window twice still gets fresh masks
    reference = np.random.SFC64(seed)
    got = np.stack([predictor.predict(w, return_samples=True).samples for w in single])
    np.testing.assert_allclose(got, _stream_passes(model, single, samples, reference), rtol=0, atol=2e-5)
    assert not np.array_equal(got[0], got[-1])
    batch = predictor.predict_batch(windows, return_samples=True).samples
    np.testing.assert_allclose(batch, _stream_passes(model, windows, samples, reference), rtol=0, atol=2e-5)
    after = predictor.predict(windows[1], return_samples=True).samples
    np.testing.assert_allclose(after, _stream_passes(model, windows[1:2], samples, reference)[0], rtol=0, atol=2e-5)


def test_mixed_dropout_rates_agree_with_torch() -> None:
    model = _model()
    model.body[2].p, model.body[5].p = 0.1, 0.5
    samples = 20_000
    predictor = McDropoutPredictor(model, McDropoutConfig(samples=samples, seed=5))
    for i, window in enumerate(_windows(6, seed=9)):
        fast = predictor.predict(window, return_samples=True).samples.astype(np.float64)
        z_mean, z_var = _moment_z(fast, _torch_mc(model, window, samples, seed=300 + i))
        assert abs(z_mean) < Z_LIMIT and abs(z_var) < Z_LIMIT, (i, z_mean, z_var)


def test_zero_dropout_equals_the_deterministic_forward() -> None:
    model = _model(MlpConfig(dropout=0.0))
    predictor = McDropoutPredictor(model, McDropoutConfig(samples=64, observation_variance=4e-4))
    windows = _windows(20)
    with torch.no_grad():
        expected = model.eval()(torch.as_tensor(windows, dtype=torch.float32)).numpy()
    for window, value in zip(windows, expected, strict=True):
        estimate = predictor.predict(window, return_samples=True)
        # Same float32 arithmetic up to summation order: a few ulps of the activations.
        np.testing.assert_allclose(estimate.samples, value, rtol=0, atol=2e-6)
        assert np.all(estimate.samples == estimate.samples[0])
        assert estimate.mc_variance == 0.0
        assert estimate.sigma == math.sqrt(4e-4)
    batch = predictor.predict_batch(windows)
    np.testing.assert_allclose(batch.mean, expected, rtol=0, atol=2e-6)
    assert np.all(batch.mc_variance < 1e-12)


def test_outputs_are_a_function_of_the_seed() -> None:
    model = _model()
    windows = _windows(5)
    a = McDropoutPredictor(model, McDropoutConfig(seed=42))
    b = McDropoutPredictor(model, McDropoutConfig(seed=42))
    first = [a.predict(w).mean for w in windows] + list(a.predict_batch(windows).mean)
    assert first == [b.predict(w).mean for w in windows] + list(b.predict_batch(windows).mean)
    a.reseed(42)
    assert [a.predict(w).mean for w in windows] == first[:5]
    c = McDropoutPredictor(model, McDropoutConfig(seed=43))
    assert [c.predict(w).mean for w in windows] != first[:5]


def test_sigma_adds_scaled_mc_variance_and_observation_noise() -> None:
    model = _model()
    window = _windows(1)[0]
    plain = McDropoutPredictor(model, McDropoutConfig(seed=1)).predict(window)
    scaled = McDropoutPredictor(model, McDropoutConfig(seed=1, variance_scale=2.5, observation_variance=1e-4))
    estimate = scaled.predict(window)
    assert estimate.mc_variance == plain.mc_variance
    assert plain.sigma == pytest.approx(math.sqrt(plain.mc_variance), rel=1e-12)
    assert estimate.sigma == pytest.approx(math.sqrt(2.5 * plain.mc_variance + 1e-4), rel=1e-12)


def test_sigma_takes_the_variance_scale_of_the_window_slip_band() -> None:
    model = _model()
    windows = _windows(6)
    windows[:, 0::2] = np.linspace(0.0, 0.3, 6)[:, None] + np.linspace(0.0, 0.01, 15)  # windows in all four bands
    edges, scales = (0.03, 0.1, 0.2), (9.0, 4.0, 1.0, 0.25)
    config = McDropoutConfig(seed=2, variance_scale=0.5, observation_variance=1e-6)
    plain = McDropoutPredictor(model, config)
    banded = McDropoutPredictor(model, replace(config, slip_edges=edges, band_scales=scales))
    batch = McDropoutPredictor(model, replace(config, slip_edges=edges, band_scales=scales)).predict_batch(windows)
    for i, window in enumerate(windows):
        a, b = plain.predict(window), banded.predict(window)
        slip = float(window[0::2].mean())
        assert b.window_slip == pytest.approx(slip, rel=1e-12) and batch.window_slip[i] == b.window_slip
        factor = scales[int(np.searchsorted(edges, slip, side="right"))]
        assert b.mean == a.mean and b.sigma == pytest.approx(math.sqrt(factor) * a.sigma, rel=1e-12)
        assert batch.sigma[i] == pytest.approx(b.sigma, rel=1e-12)
    with pytest.raises(ValueError, match="McDropoutConfig.band_scales must be empty or hold"):
        McDropoutConfig(slip_edges=(0.1,), band_scales=(1.0,))


def test_weights_are_copied_and_samples_are_not_aliased() -> None:
    model = _model()
    predictor = McDropoutPredictor(model, McDropoutConfig(seed=0))
    window = _windows(1)[0]
    first = predictor.predict(window, return_samples=True)
    kept = first.samples.copy()
    predictor.predict(window)
    np.testing.assert_array_equal(first.samples, kept)
    with torch.no_grad():
        model.head.bias += 1.0
    predictor.reseed(0)
    assert predictor.predict(window).mean == first.mean


def test_rejects_bad_configs_models_and_inputs() -> None:
    with pytest.raises(ValueError, match="McDropoutConfig.samples"):
        McDropoutConfig(samples=0)
    with pytest.raises(ValueError, match="McDropoutConfig.observation_variance"):
        McDropoutConfig(observation_variance=-1.0)
    model = _model()
    predictor = McDropoutPredictor(model)
    with pytest.raises(ValueError, match="shape"):
        predictor.predict(np.zeros(29))
    with pytest.raises(ValueError, match="shape"):
        predictor.predict_batch(np.zeros(30))
    # A non-finite input is refused before any mask is drawn: the stream continues as if the call had not been.
    predictor.reseed(4)
    expected = predictor.predict(np.full(30, 0.1)).mean
    predictor.reseed(4)
    for bad in (math.nan, math.inf, -math.inf):
        window = np.full(30, 0.1)
        window[7] = bad
        with pytest.raises(ValueError, match="finite"):
            predictor.predict(window)
        with pytest.raises(ValueError, match=r"finite.*rows \[1\]"):
            predictor.predict_batch(np.stack([np.full(30, 0.1), window]))
    assert predictor.predict(np.full(30, 0.1)).mean == expected
    model.body = nn.Sequential(nn.Linear(30, 30), nn.Tanh(), nn.Dropout(0.2))
    with pytest.raises(ValueError, match="Linear, ReLU, Dropout"):
        McDropoutPredictor(model)
    narrowing = [nn.Linear(30, 30), nn.ReLU(), nn.Dropout(0.2), nn.Linear(30, 20), nn.ReLU(), nn.Dropout(0.2)]
    model.body = nn.Sequential(*narrowing)
    with pytest.raises(ValueError, match="Linear 1 must map 30 to 30 units"):
        McDropoutPredictor(model)


def test_kernel_generator_is_numpy_sfc64() -> None:
    # The kernel's generator must be numpy's SFC64 draw for draw, across calls, or the replay tests above
    # would compare against a different stream than the one documented.
    seed = 123
    state = mc_kernel.seed_state(seed)
    reference = np.random.SFC64(seed)
    for size in (1, 7, 5000):
        out = np.empty(size, dtype=np.uint64)
        mc_kernel.fill_raw(state, out)
        np.testing.assert_array_equal(out, reference.random_raw(size))
    np.testing.assert_array_equal(state, reference.state["state"]["state"])
