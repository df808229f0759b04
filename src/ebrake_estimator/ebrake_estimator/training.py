"""Training of the optimal-slip MLP (section III-B) with named, reproducible recipes."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from ebrake_estimator.dataset import WindowSet
from ebrake_estimator.mlp_weights import sorted_pairs
from ebrake_estimator.model import MlpConfig, SlipMLP


@dataclass(frozen=True)
class TrainingConfig:
    """Optimizer recipe for the MLP.

    Parameters
    ----------
    name : str
        Label of the recipe (``paper``, ``adam`` or a user name).
    optimizer : {"sgd", "adam"}
        Plain SGD (the paper) or Adam.
    lr : float
        Initial learning rate, > 0.
    weight_decay : float
        L2 penalty coefficient on all parameters, >= 0 (for SGD it plays the prior
        term of eq. (10)).
    momentum : float
        SGD momentum in [0, 1) (the paper states none, so 0).
    epochs : int
        Passes over the training set, >= 1.
    batch_size : int
        Windows per step, >= 1 (not stated in the paper).
    schedule : {"constant", "cosine"}
        Learning rate over the run: constant, or cosine decay to 0 at the last step.
    seed : int
        Seed of the weight initialization, dropout masks and batch order, >= 0.
    """

    name: str = "paper"
    optimizer: Literal["sgd", "adam"] = "sgd"
    lr: float = 1e-3
    weight_decay: float = 1e-4
    momentum: float = 0.0
    epochs: int = 100
    batch_size: int = 64
    schedule: Literal["constant", "cosine"] = "constant"
    seed: int = 0

    def __post_init__(self) -> None:
        if self.optimizer not in ("sgd", "adam"):
            raise ValueError(f"TrainingConfig.optimizer must be 'sgd' or 'adam', got {self.optimizer!r}")
        if self.schedule not in ("constant", "cosine"):
            raise ValueError(f"TrainingConfig.schedule must be 'constant' or 'cosine', got {self.schedule!r}")
        if not math.isfinite(self.lr) or self.lr <= 0.0:
            raise ValueError(f"TrainingConfig.lr must be a finite number > 0, got {self.lr!r}")
        if not math.isfinite(self.weight_decay) or self.weight_decay < 0.0:
            raise ValueError(f"TrainingConfig.weight_decay must be a finite number >= 0, got {self.weight_decay!r}")
        if not 0.0 <= self.momentum < 1.0:
            raise ValueError(f"TrainingConfig.momentum must be in [0, 1), got {self.momentum!r}")
        for name in ("epochs", "batch_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"TrainingConfig.{name} must be >= 1, got {getattr(self, name)}")
        if self.seed < 0:
            raise ValueError(f"TrainingConfig.seed must be >= 0, got {self.seed}")


TRAINING_CONFIGS: dict[str, TrainingConfig] = {
    "paper": TrainingConfig(),
    "adam": TrainingConfig(
        name="adam", optimizer="adam", lr=3e-3, weight_decay=0.0, epochs=40, batch_size=256, schedule="cosine"
    ),
}
"""Named recipes.

``paper``: SGD, lr 1e-3, weight decay 1e-4, 100 epochs (section III-B), batch 64 (not stated there).
``adam``: Adam with cosine decay, 40 epochs of 256; on the same held-out curves as accurate or better
and much faster (timings in docs/estimator.md, "Training").
"""


@dataclass(frozen=True)
class TrainingResult:
    """Outcome of :func:`train`.

    Attributes
    ----------
    model : SlipMLP
        Trained network in eval mode, normalization set, output in slip units.
    history : list of dict
        Per epoch: ``epoch``, ``train_loss`` (mean standardized MSE with dropout on)
        and ``val_rmse`` (deterministic, slip units; NaN without a validation set).
    seconds : float
        Wall time of the optimization loop, s.
    """

    model: SlipMLP
    history: list[dict[str, float]] = field(default_factory=list)
    seconds: float = 0.0


def fit_normalization(x: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-input mean and standard deviation of the raw windows ``x`` (N, 2 n), float64 accumulation."""
    x64 = np.asarray(x, dtype=np.float64)
    return torch.as_tensor(x64.mean(axis=0), dtype=torch.float32), torch.as_tensor(x64.std(axis=0), dtype=torch.float32)


def _fold_target_scaling(head: nn.Linear, mean: float, std: float) -> None:
    # The network learns the standardized target; folding the affine map into the head keeps the
    # plain SlipMLP layout (raw windows in, slip out) that inference engines rely on.
    with torch.no_grad():
        head.weight.mul_(std)
        head.bias.mul_(std).add_(mean)


@torch.no_grad()
def predict(model: SlipMLP, x: np.ndarray | torch.Tensor, batch_size: int = 65_536) -> np.ndarray:
    """Deterministic (dropout off) prediction for raw windows ``x``, slip units, float64 (N,)."""
    was_training = model.training
    model.eval()
    xt = torch.as_tensor(x, dtype=torch.float32)
    out = torch.cat([model(xt[i : i + batch_size]) for i in range(0, xt.shape[0], batch_size)])
    model.train(was_training)
    return out.double().numpy()


def train(
    mlp_config: MlpConfig,
    config: TrainingConfig,
    train_set: WindowSet,
    val_set: WindowSet | None = None,
    progress: bool = True,
) -> TrainingResult:
    """Train a SlipMLP on ``train_set`` with the recipe ``config``.

    Inputs are standardized with statistics of ``train_set`` (stored in the model
    buffers). The target is standardized too during training and the scaling folded
    into the head afterwards: with raw targets (std about 0.06) plain SGD at lr 1e-3
    would take steps roughly 300 times smaller in loss terms. The loss is the MSE,
    i.e. eq. (10) with a fixed Sigma, whose scale the learning rate absorbs.

    Parameters
    ----------
    mlp_config : MlpConfig
        Architecture; its window must match the data.
    config : TrainingConfig
        Optimizer recipe.
    train_set, val_set : WindowSet
        Training windows, and windows for the per-epoch validation RMSE (optional).
    progress : bool
        Show a tqdm bar with the running loss.
    """
    if train_set.x.shape[1] != 2 * mlp_config.window:
        raise ValueError(
            f"train_set windows have {train_set.x.shape[1]} inputs, MlpConfig.window needs {2 * mlp_config.window}"
        )
    torch.manual_seed(config.seed)
    generator = torch.Generator().manual_seed(config.seed)
    model = SlipMLP(mlp_config)
    # A sorting network normalizes its inputs in the order it sees them: slip order.
    inputs = sorted_pairs(train_set.x).astype(np.float32) if mlp_config.sort_pairs else train_set.x
    model.set_normalization(*fit_normalization(inputs))
    target_mean = float(np.mean(train_set.target, dtype=np.float64))
    target_std = float(np.std(train_set.target, dtype=np.float64)) or 1.0

    x = torch.as_tensor(inputs, dtype=torch.float32)
    y = torch.as_tensor((train_set.target - target_mean) / target_std, dtype=torch.float32)
    n = x.shape[0]
    steps_per_epoch = math.ceil(n / config.batch_size)
    total_steps = steps_per_epoch * config.epochs
    if config.optimizer == "sgd":
        optimizer: torch.optim.Optimizer = torch.optim.SGD(
            model.parameters(), lr=config.lr, momentum=config.momentum, weight_decay=config.weight_decay
        )
    else:
        optimizer = torch.optim.Adam(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    scheduler = (
        torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, T_max=total_steps)
        if config.schedule == "cosine"
        else None
    )

    history: list[dict[str, float]] = []
    start = time.perf_counter()
    bar = tqdm(total=total_steps, desc=f"train[{config.name}]", unit="step", disable=not progress, mininterval=1.0)
    for epoch in range(1, config.epochs + 1):
        model.train()
        order = torch.randperm(n, generator=generator)
        loss_sum = 0.0
        for step in range(steps_per_epoch):
            index = order[step * config.batch_size : (step + 1) * config.batch_size]
            loss = nn.functional.mse_loss(model(x[index]), y[index])
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            if scheduler is not None:
                scheduler.step()
            loss_sum += loss.item() * index.numel()
            if step % 200 == 0:
                bar.set_postfix(epoch=epoch, loss=f"{loss.item():.4f}", refresh=False)
            bar.update(1)
        record = {"epoch": float(epoch), "train_loss": loss_sum / n, "val_rmse": float("nan")}
        if val_set is not None:
            residual = target_mean + target_std * predict(model, val_set.x) - val_set.target
            record["val_rmse"] = float(np.sqrt(np.mean(residual**2)))
        history.append(record)
        bar.set_postfix(epoch=epoch, loss=f"{record['train_loss']:.4f}", val_rmse=f"{record['val_rmse']:.4f}")
    bar.close()
    seconds = time.perf_counter() - start
    _fold_target_scaling(model.head, target_mean, target_std)
    model.eval()
    return TrainingResult(model=model, history=history, seconds=seconds)
