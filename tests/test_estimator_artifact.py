"""Model artifact: round trip, normalization kept, and a clear error naming the path for every bad file."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import pytest
import torch

from ebrake_estimator.artifact import (
    DEFAULT_ARTIFACT,
    FORMAT_VERSION,
    ArtifactError,
    SlipArtifact,
    load_artifact,
    save_artifact,
)
from ebrake_estimator.calibration import Calibration
from ebrake_estimator.dataset import DatasetConfig
from ebrake_estimator.model import MlpConfig, SlipMLP

CALIBRATED = Calibration(sigma_obs=2.5e-5, mc_scale=1.7, method="max_likelihood")
UNCALIBRATED = Calibration(sigma_obs=1.0e-5)


def make_model(config: MlpConfig | None = None) -> SlipMLP:
    config = config or MlpConfig()
    torch.manual_seed(0)
    model = SlipMLP(config)
    model.set_normalization(torch.linspace(0.1, 0.9, 2 * config.window), torch.linspace(0.01, 0.3, 2 * config.window))
    return model.eval()


def write(path: Path, model: SlipMLP | None = None) -> Path:
    dataset = DatasetConfig(name="small", n_train=4, n_val=1, n_test=1, points=200)
    return save_artifact(
        path,
        model or make_model(),
        CALIBRATED,
        UNCALIBRATED,
        training={"name": "unit", "epochs": 1},
        dataset=asdict(dataset),
        dataset_hash=dataset.settings_hash(),
        metrics={"test": {"rmse": 0.004}},
    )


def test_round_trip_keeps_weights_normalization_calibration_and_metrics(tmp_path: Path) -> None:
    model = make_model()
    path = write(tmp_path / "sub" / "model.pt", model)
    loaded = load_artifact(path)
    assert isinstance(loaded, SlipArtifact)
    assert loaded.config == MlpConfig() and loaded.path == path
    for key, value in model.state_dict().items():
        torch.testing.assert_close(loaded.model.state_dict()[key], value, rtol=0, atol=0)
    torch.testing.assert_close(loaded.model.input_mean, torch.linspace(0.1, 0.9, 30))
    torch.testing.assert_close(loaded.model.input_std, torch.linspace(0.01, 0.3, 30))
    assert loaded.calibration == CALIBRATED and loaded.uncalibrated == UNCALIBRATED
    assert loaded.metrics == {"test": {"rmse": 0.004}}
    assert loaded.training["name"] == "unit"
    assert loaded.dataset_hash == DatasetConfig(**loaded.dataset).settings_hash()
    assert not loaded.model.training
    x = torch.rand(7, 30)
    torch.testing.assert_close(loaded.model(x), model(x))


def test_other_architectures_round_trip(tmp_path: Path) -> None:
    config = MlpConfig(window=8, hidden=12, layers=3, dropout=0.1)
    loaded = load_artifact(write(tmp_path / "m.pt", make_model(config)), expected_window=8)
    assert loaded.config == config


def assert_error(path: Path, problem: str, **kwargs: object) -> None:
    with pytest.raises(ArtifactError, match=problem) as info:
        load_artifact(path, **kwargs)
    assert str(path) in str(info.value)
    assert info.value.path == path


def test_missing_file(tmp_path: Path) -> None:
    assert_error(tmp_path / "nope.pt", "file not found")


def test_directory_instead_of_file(tmp_path: Path) -> None:
    assert_error(tmp_path, "not a regular file")


def test_corrupt_file(tmp_path: Path) -> None:
    path = tmp_path / "garbage.pt"
    path.write_bytes(b"\x00\x01 this is not a torch file" * 10)
    assert_error(path, "cannot be read as a torch file")


def test_truncated_file(tmp_path: Path) -> None:
    path = write(tmp_path / "m.pt")
    path.write_bytes(path.read_bytes()[:300])
    assert_error(path, "cannot be read as a torch file")


def rewrite(path: Path, **changes: object) -> Path:
    payload = torch.load(path, weights_only=True)
    for key, value in changes.items():
        if value is None:
            del payload[key]
        else:
            payload[key] = value
    torch.save(payload, path)
    return path


def test_not_an_artifact(tmp_path: Path) -> None:
    path = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(3)}, path)
    assert_error(path, "not an ebrake.slip_mlp artifact")


def test_unsupported_format_version(tmp_path: Path) -> None:
    path = rewrite(write(tmp_path / "m.pt"), format_version=FORMAT_VERSION + 1)
    assert_error(path, "format version 2 is not supported")


def test_missing_entries(tmp_path: Path) -> None:
    path = rewrite(write(tmp_path / "m.pt"), calibration=None)
    assert_error(path, r"missing entries \['calibration'\]")


def test_weights_do_not_fit_the_config(tmp_path: Path) -> None:
    path = rewrite(write(tmp_path / "m.pt"), mlp_config={**asdict(MlpConfig()), "hidden": 31})
    assert_error(path, "weights do not match MlpConfig")


def test_invalid_config(tmp_path: Path) -> None:
    path = rewrite(write(tmp_path / "m.pt"), mlp_config={**asdict(MlpConfig()), "dropout": 1.5})
    assert_error(path, "incompatible MlpConfig")
    path = rewrite(write(tmp_path / "n.pt"), mlp_config={"window": 15, "width": 30})
    assert_error(path, "incompatible MlpConfig")


def test_window_other_than_the_callers(tmp_path: Path) -> None:
    assert_error(write(tmp_path / "m.pt"), "window n = 15 but the caller needs n = 10", expected_window=10)


def test_invalid_calibration(tmp_path: Path) -> None:
    path = rewrite(write(tmp_path / "m.pt"), calibration={"sigma_obs": -1.0, "mc_scale": 1.0, "method": "x"})
    assert_error(path, "invalid calibration")


def test_non_finite_normalization(tmp_path: Path) -> None:
    model = make_model()
    model.input_mean[0] = float("nan")
    assert_error(write(tmp_path / "m.pt", model), "input normalization is not finite")


def test_committed_artifact_loads_with_its_provenance() -> None:
    artifact = load_artifact(DEFAULT_ARTIFACT, expected_window=15)
    # The paper's 2 x 30 architecture; p is the candidate with the lowest validation RMSE, as recorded.
    assert artifact.config == MlpConfig(dropout=artifact.config.dropout)
    selection = artifact.metrics["dropout_selection"]
    assert min(selection, key=lambda c: c["val_rmse_mc"])["dropout"] == artifact.config.dropout
    assert artifact.dataset_hash == DatasetConfig(**artifact.dataset).settings_hash()
    assert float(artifact.model.input_std.min()) > 0.0
    assert artifact.calibration.sigma_obs > 0.0
    assert "test" in artifact.metrics and "val" in artifact.metrics
    assert DEFAULT_ARTIFACT.stat().st_size < 200_000
