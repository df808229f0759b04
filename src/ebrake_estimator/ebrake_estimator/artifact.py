"""The trained-model artifact: weights, normalization, configuration, calibration and metrics in one torch file."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import torch

from ebrake_common.paths import data_dir
from ebrake_estimator.artifact_error import ArtifactError
from ebrake_estimator.calibration import Calibration
from ebrake_estimator.model import MlpConfig, SlipMLP

__all__ = ["DEFAULT_ARTIFACT", "FORMAT", "FORMAT_VERSION", "ArtifactError", "SlipArtifact", "load_artifact",
           "save_artifact"]  # fmt: skip

FORMAT = "ebrake.slip_mlp"
FORMAT_VERSION = 1
DEFAULT_ARTIFACT = data_dir("ebrake_estimator", "models") / "slip_mlp.pt"
"""The committed artifact (``src/ebrake_estimator/models/slip_mlp.pt``, or the installed copy)."""
MAX_ARTIFACT_BYTES = 64 * 2**20
"""Largest file read as an artifact, bytes (the committed one is 16 kB): a wrong path costs a check, not a load."""


@dataclass(frozen=True)
class SlipArtifact:
    """A loaded artifact.

    Attributes
    ----------
    model : SlipMLP
        Network in eval mode with its input normalization; raw windows in, slip out.
    calibration : Calibration
        What turns the MC-dropout variance into the predictive variance (use this one).
    uncalibrated : Calibration
        Eq. (12) as printed, Sigma from validation residuals and scale 1 (for comparison).
    training : dict
        Training configuration (TrainingConfig fields) and the wall time ``seconds``.
    dataset : dict
        Dataset settings (DatasetConfig fields).
    dataset_hash : str
        SHA-256 of the dataset settings (DatasetConfig.settings_hash).
    metrics : dict
        Figures reached (validation and held-out test), as written by the training script.
    path : Path
        Where it was loaded from.
    """

    model: SlipMLP
    calibration: Calibration
    uncalibrated: Calibration
    training: dict[str, Any] = field(default_factory=dict)
    dataset: dict[str, Any] = field(default_factory=dict)
    dataset_hash: str = ""
    metrics: dict[str, Any] = field(default_factory=dict)
    path: Path = DEFAULT_ARTIFACT

    @property
    def config(self) -> MlpConfig:
        """Architecture of ``model``."""
        return self.model.config


def save_artifact(
    path: str | Path,
    model: SlipMLP,
    calibration: Calibration,
    uncalibrated: Calibration,
    training: dict[str, Any],
    dataset: dict[str, Any],
    dataset_hash: str,
    metrics: dict[str, Any],
) -> Path:
    """Write an artifact (parents created). Only plain types and tensors go in, so it loads with weights_only."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "mlp_config": asdict(model.config),
        "state_dict": {k: v.detach().clone() for k, v in model.state_dict().items()},
        "calibration": asdict(calibration),
        "uncalibrated": asdict(uncalibrated),
        "training": training,
        "dataset": dataset,
        "dataset_hash": dataset_hash,
        "metrics": metrics,
        "torch_version": str(torch.__version__),
    }
    torch.save(payload, path)
    return path


_REQUIRED = ("format", "format_version", "mlp_config", "state_dict", "calibration", "uncalibrated")


def load_artifact(path: str | Path = DEFAULT_ARTIFACT, expected_window: int | None = None) -> SlipArtifact:
    """Load and check an artifact.

    Parameters
    ----------
    path : str or Path
        Artifact file.
    expected_window : int, optional
        Window length n the caller will feed; a different MlpConfig.window is an error.

    Raises
    ------
    ArtifactError
        File missing or unreadable, not an artifact, another format version,
        an invalid or unexpected configuration, weights that do not fit the
        configuration, or non-finite normalization/calibration.
    """
    path = Path(path)
    if not path.is_file():
        raise ArtifactError(path, "file not found" if not path.exists() else "not a regular file")
    size = path.stat().st_size
    if size > MAX_ARTIFACT_BYTES:
        raise ArtifactError(path, f"{size} bytes, more than an artifact can hold ({MAX_ARTIFACT_BYTES} bytes)")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    # A file that is not a torch archive can fail anywhere in the decoder (IndexError on a text file, KeyError,
    # UnicodeDecodeError, ...): every failure to decode is "not readable", never a traceback.
    except Exception as exc:
        detail = " ".join(str(exc).split())[:200]
        raise ArtifactError(path, f"cannot be read as a torch file ({type(exc).__name__}: {detail})") from exc
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise ArtifactError(path, f"not an {FORMAT} artifact")
    missing = [key for key in _REQUIRED if key not in payload]
    if missing:
        raise ArtifactError(path, f"missing entries {missing}")
    if payload["format_version"] != FORMAT_VERSION:
        raise ArtifactError(
            path, f"format version {payload['format_version']!r} is not supported (this code reads {FORMAT_VERSION})"
        )
    try:
        config = MlpConfig(**payload["mlp_config"])
    except (TypeError, ValueError) as exc:
        raise ArtifactError(path, f"incompatible MlpConfig {payload['mlp_config']!r}: {exc}") from exc
    if expected_window is not None and config.window != expected_window:
        raise ArtifactError(path, f"window n = {config.window} but the caller needs n = {expected_window}")
    model = SlipMLP(config)
    try:
        model.load_state_dict(payload["state_dict"], strict=True)
    except (RuntimeError, TypeError, AttributeError) as exc:
        raise ArtifactError(path, f"weights do not match MlpConfig {config}: {exc}") from exc
    if not bool(torch.isfinite(model.input_mean).all() and torch.isfinite(model.input_std).all()):
        raise ArtifactError(path, "input normalization is not finite")
    if not bool((model.input_std > 0).all()):
        raise ArtifactError(path, "input normalization has a non-positive std")
    try:
        calibration = Calibration(**payload["calibration"])
        uncalibrated = Calibration(**payload["uncalibrated"])
    except (TypeError, ValueError) as exc:
        raise ArtifactError(path, f"invalid calibration: {exc}") from exc
    if not all(math.isfinite(float(p.detach().abs().max())) for p in model.parameters()):
        raise ArtifactError(path, "weights are not finite")
    model.eval()
    return SlipArtifact(
        model=model,
        calibration=calibration,
        uncalibrated=uncalibrated,
        training=dict(payload.get("training", {})),
        dataset=dict(payload.get("dataset", {})),
        dataset_hash=str(payload.get("dataset_hash", "")),
        metrics=dict(payload.get("metrics", {})),
        path=path,
    )
