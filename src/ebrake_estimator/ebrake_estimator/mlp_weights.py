"""The optimal-slip MLP as plain numpy arrays: what inference needs, with no torch."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def sorted_pairs(x: np.ndarray) -> np.ndarray:
    """Interleaved windows (B, 2 n) with each window's (slip, friction) pairs in increasing slip, float64.

    A window is a set of pairs; in slip order a Linear layer can form differences of neighbouring
    pairs (local slopes), which the shuffled order hides from it.
    """
    x = np.asarray(x, dtype=np.float64)
    pairs = x.reshape(x.shape[0], -1, 2)
    order = np.argsort(pairs[:, :, 0], axis=1, kind="stable")
    return np.take_along_axis(pairs, order[:, :, None], axis=1).reshape(x.shape)


@dataclass(frozen=True)
class MlpWeights:
    """Weights of a SlipMLP (``model.SlipMLP``): z = (x - mean) / std, then per hidden layer Linear -> ReLU -> dropout,
    then the head Linear to one output.

    Parameters
    ----------
    input_mean, input_std : np.ndarray
        float64 (2 n,), the input normalization (std finite and > 0).
    weights : tuple of np.ndarray
        float64 Linear weights (out, in): the hidden layers (H, 2 n), (H, H), ..., then the head (1, H).
    biases : tuple of np.ndarray
        float64 Linear biases (out,), one per weight.
    dropout : tuple of float
        Dropout probability after each hidden layer, each in [0, 1).
    sort_pairs : bool
        The network takes each window's pairs sorted by slip (:func:`sorted_pairs`), not as they come.
    """

    input_mean: np.ndarray
    input_std: np.ndarray
    weights: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]
    dropout: tuple[float, ...]
    sort_pairs: bool = False

    def __post_init__(self) -> None:
        owner = "MlpWeights"
        mean, std = (np.array(a, dtype=np.float64) for a in (self.input_mean, self.input_std))
        if mean.ndim != 1 or std.shape != mean.shape:
            raise ValueError(f"{owner}.input_mean and .input_std must be vectors of one length, got {mean.shape}, "
                             f"{std.shape}")  # fmt: skip
        if not (np.isfinite(mean).all() and np.isfinite(std).all()):
            raise ValueError(f"{owner}.input_mean and .input_std must be finite")
        if not (std > 0).all():
            raise ValueError(f"{owner}.input_std must be > 0 everywhere, got min {float(std.min())!r}")
        weights = tuple(np.array(w, dtype=np.float64) for w in self.weights)
        biases = tuple(np.array(b, dtype=np.float64) for b in self.biases)
        dropout = tuple(float(p) for p in self.dropout)
        if len(weights) < 2 or len(biases) != len(weights) or len(dropout) != len(weights) - 1:
            raise ValueError(
                f"{owner} needs L >= 1 hidden layers: L + 1 weights and biases and L dropout rates, got "
                f"{len(weights)}, {len(biases)}, {len(dropout)}"
            )
        hidden = weights[0].shape[0] if weights[0].ndim == 2 else -1
        for i, (w, b) in enumerate(zip(weights, biases, strict=True)):
            rows = 1 if i == len(weights) - 1 else hidden
            cols = mean.size if i == 0 else hidden
            if w.shape != (rows, cols) or b.shape != (rows,):
                raise ValueError(
                    f"{owner}.weights[{i}] must map {cols} to {rows} units, got weight {w.shape}, bias {b.shape}"
                )
            if not (np.isfinite(w).all() and np.isfinite(b).all()):
                raise ValueError(f"{owner}.weights[{i}] and .biases[{i}] must be finite")
        if any(not (math.isfinite(p) and 0.0 <= p < 1.0) for p in dropout):
            raise ValueError(f"{owner}.dropout must be in [0, 1), got {dropout!r}")
        object.__setattr__(self, "sort_pairs", bool(self.sort_pairs))
        for name, value in (("input_mean", mean), ("input_std", std), ("weights", weights), ("biases", biases),
                            ("dropout", dropout)):  # fmt: skip
            object.__setattr__(self, name, value)

    @property
    def inputs(self) -> int:
        """Input width 2 n."""
        return int(self.input_mean.size)

    @property
    def hidden(self) -> int:
        """Units per hidden layer."""
        return int(self.weights[0].shape[0])

    def forward(self, x: np.ndarray) -> np.ndarray:
        """Deterministic (dropout off) output for raw windows ``x`` (B, 2 n), slip, float64 (B,)."""
        x = np.asarray(x, dtype=np.float64)
        h = ((sorted_pairs(x) if self.sort_pairs else x) - self.input_mean) / self.input_std
        for w, b in zip(self.weights[:-1], self.biases[:-1], strict=True):
            h = np.maximum(h @ w.T + b, 0.0)
        return (h @ self.weights[-1].T + self.biases[-1])[:, 0]
