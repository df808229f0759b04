"""The runtime artifact of the estimator: member weights, calibration and out-of-distribution model in one .npz.

numpy reads it without torch (``np.load`` with ``allow_pickle=False``): the estimator node and
:mod:`ebrake_estimator.api` load this file, while training keeps its torch ``.pt`` files
(:mod:`ebrake_estimator.artifact`). Layout: ``member{k}.input_mean``, ``member{k}.input_std``,
``member{k}.weight{l}``, ``member{k}.bias{l}`` (float64), ``ood.slip_grid``, ``ood.mu_low``,
``ood.mu_high`` and ``metadata``, a JSON string with the format, the window, the method,
each member's dropout rates, the calibration, the rest of the OOD model, the dataset settings
and their hash, the training record and the metrics.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ebrake_common.paths import data_dir
from ebrake_estimator.artifact_error import ArtifactError
from ebrake_estimator.calibration import Calibration
from ebrake_estimator.dataset import DatasetConfig
from ebrake_estimator.mlp_weights import MlpWeights
from ebrake_estimator.ood import OodModel

FORMAT = "ebrake.slip_estimator"
FORMAT_VERSION = 1
MODELS = data_dir("ebrake_estimator", "models")
"""The package's models/ folder (source tree, else installed share)."""
DEFAULT_ESTIMATOR = MODELS / "slip_estimator.npz"
"""The committed runtime artifact (the method chosen on validation, docs/estimator.md)."""
PAPER_ESTIMATOR = MODELS / "slip_mc_dropout.npz"
"""The paper's configuration on the same data: one network, MC dropout (S = 500 at run time)."""
_OOD_ARRAYS = ("slip_grid", "mu_low", "mu_high")


@dataclass(frozen=True)
class EstimatorArtifact:
    """A loaded runtime artifact.

    Attributes
    ----------
    members : tuple of MlpWeights
        The networks (one: MC dropout; several: a deep ensemble of MC-dropout nets).
    calibration : Calibration
        Predictive variance from the MC variance of all passes.
    ood : OodModel
        Out-of-distribution score.
    method : str
        ``mc_dropout`` or ``ensemble``.
    window : int
        Pairs n per window.
    dataset : dict
        Dataset settings (DatasetConfig fields).
    dataset_hash : str
        DatasetConfig.settings_hash of those settings (checked on load).
    training, metrics : dict
        Training record and the figures reached, as written by the build script.
    path : Path
        Where it was loaded from.
    """

    members: tuple[MlpWeights, ...]
    calibration: Calibration
    ood: OodModel
    method: str
    window: int
    dataset: dict[str, Any]
    dataset_hash: str
    training: dict[str, Any] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    path: Path = DEFAULT_ESTIMATOR


def save_estimator_artifact(
    path: str | Path,
    members: tuple[MlpWeights, ...],
    calibration: Calibration,
    ood: OodModel,
    method: str,
    dataset: DatasetConfig,
    training: dict[str, Any],
    metrics: dict[str, Any],
) -> Path:
    """Write a runtime artifact (parents created); nothing in it needs pickle to load."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, np.ndarray] = {}
    for k, m in enumerate(members):
        arrays[f"member{k}.input_mean"] = m.input_mean
        arrays[f"member{k}.input_std"] = m.input_std
        for layer, (w, b) in enumerate(zip(m.weights, m.biases, strict=True)):
            arrays[f"member{k}.weight{layer}"] = w
            arrays[f"member{k}.bias{layer}"] = b
    ood_fields = asdict(ood)
    for name in _OOD_ARRAYS:
        arrays[f"ood.{name}"] = np.asarray(ood_fields.pop(name), dtype=np.float64)
    metadata = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "method": method,
        "window": dataset.window,
        "members": [
            {"layers": len(m.weights) - 1, "dropout": list(m.dropout), "sort_pairs": m.sort_pairs} for m in members
        ],  # fmt: skip
        "calibration": asdict(calibration),
        "ood": ood_fields,
        "dataset": asdict(dataset),
        "dataset_hash": dataset.settings_hash(),
        "training": training,
        "metrics": metrics,
    }
    arrays["metadata"] = np.array(json.dumps(metadata))
    with path.open("wb") as f:
        np.savez_compressed(f, **arrays)
    return path


def load_estimator_artifact(
    path: str | Path = DEFAULT_ESTIMATOR, expected_window: int | None = None, expected_dataset: str | None = None
) -> EstimatorArtifact:
    """Load and check a runtime artifact.

    Parameters
    ----------
    path : str or Path
        The .npz file.
    expected_window : int, optional
        Window length n the caller will feed; another window is an error.
    expected_dataset : str, optional
        Name of the dataset configuration the caller needs; another one is an error.

    Raises
    ------
    ArtifactError
        File missing or unreadable (corrupt, truncated, not an npz), not an estimator artifact,
        another format version, missing or invalid entries, another window or dataset, or dataset
        settings that do not hash to the recorded provenance.
    """
    path = Path(path)
    if not path.is_file():
        raise ArtifactError(path, "file not found" if not path.exists() else "not a regular file")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: np.array(data[name]) for name in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        detail = " ".join(str(exc).split())[:200]
        raise ArtifactError(path, f"cannot be read as an npz file ({type(exc).__name__}: {detail})") from exc
    if "metadata" not in arrays:
        raise ArtifactError(path, f"not an {FORMAT} artifact (no metadata)")
    try:
        meta = json.loads(str(arrays["metadata"]))
    except json.JSONDecodeError as exc:
        raise ArtifactError(path, f"metadata is not valid JSON: {exc}") from exc
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ArtifactError(path, f"not an {FORMAT} artifact")
    if meta.get("format_version") != FORMAT_VERSION:
        raise ArtifactError(
            path, f"format version {meta.get('format_version')!r} is not supported (this code reads {FORMAT_VERSION})"
        )
    missing = [key for key in ("method", "window", "members", "calibration", "ood", "dataset", "dataset_hash")
               if key not in meta]  # fmt: skip
    if missing:
        raise ArtifactError(path, f"missing metadata entries {missing}")
    window = meta["window"]
    if expected_window is not None and window != expected_window:
        raise ArtifactError(path, f"window n = {window} but the caller needs n = {expected_window}")
    try:
        dataset = DatasetConfig(**meta["dataset"])
    except (TypeError, ValueError) as exc:
        raise ArtifactError(path, f"invalid dataset settings: {exc}") from exc
    if dataset.settings_hash() != meta["dataset_hash"]:
        raise ArtifactError(
            path, "dataset settings do not hash to the recorded provenance (edited, or written by another version)"
        )
    if expected_dataset is not None and dataset.name != expected_dataset:
        raise ArtifactError(path, f"trained for dataset {dataset.name!r}, the caller needs {expected_dataset!r}")
    if dataset.window != window:
        raise ArtifactError(path, f"window n = {window} but its dataset has n = {dataset.window}")
    members = []
    try:
        for k, spec in enumerate(meta["members"]):
            layers = int(spec["layers"])
            members.append(
                MlpWeights(
                    input_mean=arrays[f"member{k}.input_mean"],
                    input_std=arrays[f"member{k}.input_std"],
                    weights=tuple(arrays[f"member{k}.weight{i}"] for i in range(layers + 1)),
                    biases=tuple(arrays[f"member{k}.bias{i}"] for i in range(layers + 1)),
                    dropout=tuple(spec["dropout"]),
                    sort_pairs=bool(spec.get("sort_pairs", False)),
                )
            )
    except KeyError as exc:
        raise ArtifactError(path, f"missing array {exc.args[0]!r}") from exc
    except (TypeError, ValueError) as exc:
        raise ArtifactError(path, f"invalid member weights: {exc}") from exc
    if not members:
        raise ArtifactError(path, "holds no member network")
    if members[0].inputs != 2 * window:
        raise ArtifactError(path, f"networks take {members[0].inputs} inputs, window n = {window} gives {2 * window}")
    try:
        calibration = Calibration(**meta["calibration"])
        ood = OodModel(**meta["ood"], **{name: arrays[f"ood.{name}"] for name in _OOD_ARRAYS})
    except KeyError as exc:
        raise ArtifactError(path, f"missing array {exc.args[0]!r}") from exc
    except (TypeError, ValueError) as exc:
        raise ArtifactError(path, f"invalid calibration or OOD model: {exc}") from exc
    return EstimatorArtifact(
        members=tuple(members),
        calibration=calibration,
        ood=ood,
        method=str(meta["method"]),
        window=int(window),
        dataset=dict(meta["dataset"]),
        dataset_hash=str(meta["dataset_hash"]),
        training=dict(meta.get("training", {})),
        metrics=dict(meta.get("metrics", {})),
        path=path,
    )
