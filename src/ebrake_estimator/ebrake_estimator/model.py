"""The paper's optimal-slip MLP (section III-B) with its input normalization."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from ebrake_estimator.mlp_weights import MlpWeights


@dataclass(frozen=True)
class MlpConfig:
    """Architecture of the optimal-slip MLP.

    Parameters
    ----------
    window : int
        Number n of (slip, friction) pairs per input window; the network has 2 n inputs.
    hidden : int
        Units per hidden layer.
    layers : int
        Number of hidden layers, each ReLU then dropout.
    dropout : float
        Dropout probability p after each hidden layer, 0 <= p < 1.
    sort_pairs : bool
        Sort each window's pairs by slip before the network (``mlp_weights.sorted_pairs``); the
        paper's network takes them as they come (False).
    """

    window: int = 15
    hidden: int = 30
    layers: int = 2
    dropout: float = 0.2
    sort_pairs: bool = False

    def __post_init__(self) -> None:
        if self.window < 1:
            raise ValueError(f"MlpConfig.window must be >= 1, got {self.window}")
        if self.hidden < 1 or self.layers < 1:
            raise ValueError(f"MlpConfig.hidden and .layers must be >= 1, got {self.hidden}, {self.layers}")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"MlpConfig.dropout must be in [0, 1), got {self.dropout}")


class SlipMLP(nn.Module):
    """Window of n (slip, friction) pairs -> optimal slip lambda*.

    Input layout: a float tensor of shape (batch, 2 n), pairs interleaved as
    [lambda_1, mu_1, lambda_2, mu_2, ...], raw (unnormalized) values. The
    normalization (per-input mean and std, fitted on the training set) is a
    pair of buffers, so it is saved and loaded with the weights.

    ``self.body`` is Linear -> ReLU -> Dropout repeated ``layers`` times, then
    ``self.head`` is Linear(hidden, 1). Only layers after the first dropout
    vary between MC-dropout passes.
    """

    def __init__(self, config: MlpConfig = MlpConfig()) -> None:
        super().__init__()
        self.config = config
        n_in = 2 * config.window
        self.register_buffer("input_mean", torch.zeros(n_in))
        self.register_buffer("input_std", torch.ones(n_in))
        blocks: list[nn.Module] = []
        width = n_in
        for _ in range(config.layers):
            blocks += [nn.Linear(width, config.hidden), nn.ReLU(), nn.Dropout(config.dropout)]
            width = config.hidden
        self.body = nn.Sequential(*blocks)
        self.head = nn.Linear(width, 1)

    def set_normalization(self, mean: torch.Tensor, std: torch.Tensor) -> None:
        """Store per-input mean and std (std floored so no input divides by ~0)."""
        self.input_mean.copy_(mean)
        self.input_std.copy_(torch.clamp(std, min=1e-6))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Optimal slip, shape (batch,), for raw windows ``x`` of shape (batch, 2 n)."""
        if self.config.sort_pairs:
            pairs = x.reshape(x.shape[0], -1, 2)
            order = torch.argsort(pairs[:, :, 0], dim=1, stable=True)
            x = torch.take_along_dim(pairs, order[:, :, None], dim=1).reshape(x.shape)
        z = (x - self.input_mean) / self.input_std
        return self.head(self.body(z)).squeeze(-1)


def mlp_weights(model: SlipMLP) -> MlpWeights:
    """Copy of ``model``'s weights as numpy arrays (what the torch-free inference path runs).

    Raises
    ------
    ValueError
        When ``model.body`` is not [Linear, ReLU, Dropout] x layers of one width, or ``model.head`` is not a
        Linear to one output.
    """
    blocks = list(model.body)
    if len(blocks) < 3 or len(blocks) % 3:
        raise ValueError(f"model.body must be [Linear, ReLU, Dropout] x layers, got {len(blocks)} modules")
    linears: list[nn.Linear] = []
    drops: list[float] = []
    for i in range(0, len(blocks), 3):
        linear, relu, drop = blocks[i : i + 3]
        if not (isinstance(linear, nn.Linear) and isinstance(relu, nn.ReLU) and isinstance(drop, nn.Dropout)):
            raise ValueError(f"model.body[{i}:{i + 3}] must be Linear, ReLU, Dropout")
        linears.append(linear)
        drops.append(float(drop.p))
    if not isinstance(model.head, nn.Linear) or model.head.out_features != 1:
        raise ValueError("model.head must be a Linear with one output")
    linears.append(model.head)
    hidden = linears[0].out_features
    for i, linear in enumerate(linears[1:], start=1):
        expected = (1 if linear is model.head else hidden, hidden)
        if tuple(linear.weight.shape) != expected:
            raise ValueError(
                f"Linear {i} must map {expected[1]} to {expected[0]} units, got {tuple(linear.weight.shape)}"
            )

    def array(t: torch.Tensor) -> np.ndarray:
        # A copy: numpy would otherwise share the tensor's memory and follow later training.
        return np.array(t.detach().cpu().numpy(), dtype=np.float64, copy=True)

    return MlpWeights(
        input_mean=array(model.input_mean),
        input_std=array(model.input_std),
        weights=tuple(array(linear.weight) for linear in linears),
        biases=tuple(array(linear.bias) for linear in linears),
        dropout=tuple(drops),
        sort_pairs=model.config.sort_pairs,
    )
