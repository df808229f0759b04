"""Runtime artifact (.npz) and Python API: round trip, clear errors for bad files and bad windows, no torch."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from ebrake_estimator.api import FRICTION_RANGE, SLIP_RANGE, load_estimator
from ebrake_estimator.artifact_error import ArtifactError
from ebrake_estimator.calibration import Calibration
from ebrake_estimator.dataset import DATASET_CONFIGS
from ebrake_estimator.ensemble import EnsemblePredictor
from ebrake_estimator.estimator_artifact import (
    DEFAULT_ESTIMATOR,
    load_estimator_artifact,
    save_estimator_artifact,
)
from ebrake_estimator.mc_dropout import McDropoutConfig, McDropoutPredictor
from ebrake_estimator.model import MlpConfig, SlipMLP, mlp_weights
from ebrake_estimator.ood import OodModel

DATASET = replace(DATASET_CONFIGS["cube"], n_train=20, n_val=5, n_test=5, windows_per_curve=10)
CALIBRATION = Calibration(sigma_obs=2e-6, mc_scale=0.5, method="unit", slip_edges=(0.05,), band_scales=(3.0, 0.5))
OOD = OodModel((0.0, 0.5, 1.0), (0.0, 0.05, 0.05), (0.0, 1.5, 1.5), 0.03, 0.45, 0.05, (0.05,), (0.002, 0.001))


def members(k: int = 2, window: int = 15) -> tuple:
    out = []
    for seed in range(k):
        torch.manual_seed(seed)
        model = SlipMLP(MlpConfig(window=window, hidden=12, dropout=0.1))
        model.set_normalization(torch.full((2 * window,), 0.2), torch.full((2 * window,), 0.3))
        out.append(mlp_weights(model.eval()))
    return tuple(out)


def write(path: Path, k: int = 2) -> Path:
    return save_estimator_artifact(path, members(k), CALIBRATION, OOD, "ensemble", DATASET, {"unit": 1}, {"m": 2})


def windows(count: int = 8, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    slip = np.sort(rng.uniform(0.01, 0.3, (count, 15)), axis=1)
    x = np.empty((count, 30))
    x[:, 0::2], x[:, 1::2] = slip, 0.8 * (1.0 - np.exp(-30.0 * slip))
    return x


def test_round_trip_keeps_weights_calibration_ood_and_provenance(tmp_path: Path) -> None:
    path = write(tmp_path / "sub" / "est.npz")
    art = load_estimator_artifact(path, expected_window=15, expected_dataset="cube")
    for a, b in zip(art.members, members(2), strict=True):
        for wa, wb in zip(a.weights + a.biases, b.weights + b.biases, strict=True):
            np.testing.assert_array_equal(wa, wb)
        assert a.dropout == b.dropout
    assert art.calibration == CALIBRATION and art.ood == OOD and art.method == "ensemble"
    assert art.dataset_hash == DATASET.settings_hash() and art.metrics == {"m": 2}
    # Same weights, same masks: the loaded predictor answers what the in-memory one does.
    x = windows()
    a = EnsemblePredictor(art.members, art.calibration, samples=100, seed=3, ood=art.ood).predict_batch(x)
    b = EnsemblePredictor(members(2), CALIBRATION, samples=100, seed=3, ood=OOD).predict_batch(x)
    np.testing.assert_array_equal(a.mean, b.mean)
    np.testing.assert_array_equal(a.sigma, b.sigma)


def rewrite_metadata(src: Path, dst: Path, edit) -> Path:
    with np.load(src) as data:
        arrays = {name: np.array(data[name]) for name in data.files}
    meta = json.loads(str(arrays["metadata"]))
    edit(meta, arrays)
    arrays["metadata"] = np.array(json.dumps(meta))
    np.savez(dst, **arrays)
    return dst


def test_bad_files_raise_artifact_errors_naming_path_and_reason(tmp_path: Path) -> None:
    good = write(tmp_path / "good.npz")

    def expect(path: Path, problem: str, **kwargs) -> None:
        with pytest.raises(ArtifactError, match=problem) as info:
            load_estimator_artifact(path, **kwargs)
        assert info.value.path == path and str(path) in str(info.value)

    expect(tmp_path / "missing.npz", "file not found")
    expect(tmp_path, "not a regular file")
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[:300])
    expect(truncated, "cannot be read as an npz file")
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"\x00not a zip" * 50)
    expect(garbage, "cannot be read as an npz file")
    other = tmp_path / "other.npz"
    np.savez(other, weights=np.zeros(3))
    expect(other, "no metadata")
    expect(good, "window n = 15 but the caller needs n = 10", expected_window=10)
    expect(good, "trained for dataset 'cube', the caller needs 'braking'", expected_dataset="braking")

    def edited(name: str, edit) -> Path:
        return rewrite_metadata(good, tmp_path / name, edit)

    expect(
        edited("hash.npz", lambda m, a: m["dataset"].update(noise_mu=0.02)), "do not hash to the recorded provenance"
    )
    expect(edited("version.npz", lambda m, a: m.update(format_version=99)), "format version 99")
    expect(edited("array.npz", lambda m, a: a.pop("member1.weight2")), "missing array 'member1.weight2'")
    expect(edited("nan.npz", lambda m, a: a["member0.weight1"].__setitem__((0, 0), np.nan)), "must be finite")
    expect(edited("window.npz", lambda m, a: m["members"][0].update(layers=1)), "invalid member weights")
    expect(edited("cal.npz", lambda m, a: m["calibration"].update(sigma_obs=-1.0)), "Calibration.sigma_obs")
    with zipfile.ZipFile(good) as z:
        assert "metadata.npy" in z.namelist()


def test_api_predicts_like_the_predictor_and_takes_both_layouts(tmp_path: Path) -> None:
    path = write(tmp_path / "est.npz")
    estimator = load_estimator(path, samples=100, seed=5)
    x = windows()
    out = estimator.predict(x.reshape(8, 15, 2))
    ref = EnsemblePredictor(members(2), CALIBRATION, samples=100, seed=5, ood=OOD).predict_batch(x)
    np.testing.assert_array_equal(out.mean, ref.mean)
    np.testing.assert_array_equal(out.sigma, ref.sigma)
    np.testing.assert_array_equal(out.out_of_distribution, out.ood_score >= 1.0)
    estimator.reset(5)
    np.testing.assert_array_equal(estimator.predict(x).mean, out.mean)


@pytest.mark.parametrize(
    ("index", "value", "field", "bounds"),
    [(0, np.nan, "slip", SLIP_RANGE), (1, np.inf, "friction", FRICTION_RANGE), (2, -0.5, "slip", SLIP_RANGE),
     (4, 1.5, "slip", SLIP_RANGE), (5, -1.0, "friction", FRICTION_RANGE), (7, 3.0, "friction", FRICTION_RANGE)],
)  # fmt: skip
def test_api_refuses_bad_windows_naming_field_and_range(
    tmp_path: Path, index: int, value: float, field: str, bounds: tuple[float, float]
) -> None:
    estimator = load_estimator(write(tmp_path / "est.npz"), samples=100)
    x = windows()
    x[3, index] = value
    with pytest.raises(ValueError, match=rf"windows\[3\] pair {index // 2} {field} = .* \[{bounds[0]}, {bounds[1]}\]"):
        estimator.predict(x)
    with pytest.raises(ValueError, match="shape"):
        estimator.predict(x[:, :29])


def test_single_member_is_the_papers_mc_dropout() -> None:
    # K = 1: the mean and the MC variance of McDropoutPredictor, pass for pass.
    (weights,) = members(1)
    plain = Calibration(sigma_obs=1e-8)
    x = windows(5)
    ens = EnsemblePredictor([weights], plain, samples=500, seed=9).predict_batch(x)
    ref = McDropoutPredictor(weights, McDropoutConfig(samples=500, seed=9, observation_variance=1e-8)).predict_batch(x)
    np.testing.assert_array_equal(ens.mean, ref.mean)
    np.testing.assert_allclose(ens.mc_variance, ref.mc_variance, rtol=1e-12)
    np.testing.assert_allclose(ens.sigma, ref.sigma, rtol=1e-12)


def test_ensemble_variance_is_the_variance_of_all_passes(tmp_path: Path) -> None:
    k, samples = 3, 300
    x = windows(4)
    ens = EnsemblePredictor(members(k), Calibration(sigma_obs=1e-8), samples=samples, seed=2)
    est = ens.predict_batch(x)
    passes = []
    for i, w in enumerate(members(k)):
        p = McDropoutPredictor(w, McDropoutConfig(samples=samples // k, seed=2 * k + i))
        passes.append(p.predict_batch(x, return_samples=True).samples.astype(np.float64))
    every = np.concatenate(passes, axis=1)
    np.testing.assert_allclose(est.mean, every.mean(axis=1), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(est.mc_variance, every.var(axis=1), rtol=1e-5, atol=1e-12)
    # Single windows one after another give what the batch gives.
    ens.reseed(2)
    single = [ens.predict(row) for row in x]
    np.testing.assert_array_equal([s.mean for s in single], est.mean)


def test_runtime_path_imports_neither_torch_nor_scipy() -> None:
    code = (
        "import sys\n"
        "import ebrake_estimator.estimator_node, ebrake_estimator.api, ebrake_estimator.pipeline\n"
        "from ebrake_estimator.pipeline import load_predictor\n"
        "load_predictor()\n"
        "print(sorted(m for m in ('torch', 'scipy') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == "[]", out.stderr


def test_committed_estimator_loads_with_its_provenance() -> None:
    art = load_estimator_artifact(DEFAULT_ESTIMATOR, expected_window=15)
    assert art.method in ("mc_dropout", "ensemble")
    assert art.metrics["val"]["all"]["coverage"] > 0.9
    assert DEFAULT_ESTIMATOR.stat().st_size < 1_000_000


def test_sorting_network_ignores_pair_order_in_torch_numpy_and_the_kernel() -> None:
    torch.manual_seed(1)
    model = SlipMLP(MlpConfig(hidden=12, dropout=0.1, sort_pairs=True)).eval()
    weights = mlp_weights(model)
    x = windows(6)
    shuffled = x.reshape(6, 15, 2)[:, np.random.default_rng(0).permutation(15)].reshape(6, 30)
    reference = model(torch.as_tensor(x, dtype=torch.float32)).detach().double().numpy()
    np.testing.assert_allclose(model(torch.as_tensor(shuffled, dtype=torch.float32)).detach().numpy(), reference)
    np.testing.assert_allclose(weights.forward(shuffled), reference, atol=1e-6)
    a = McDropoutPredictor(weights, McDropoutConfig(samples=50, seed=4)).predict_batch(x)
    b = McDropoutPredictor(weights, McDropoutConfig(samples=50, seed=4)).predict_batch(shuffled)
    np.testing.assert_array_equal(a.mean, b.mean)
    one = McDropoutPredictor(weights, McDropoutConfig(samples=50, seed=4)).predict(shuffled[0])
    assert one.mean == a.mean[0]
