"""Fast MC-dropout inference of a :class:`~ebrake_estimator.model.SlipMLP` for the brake loop (eqs. 11-12).

The network is z = (x - m) / s, h1 = relu(W1 z + b1), then per hidden layer
dropout -> Linear -> ReLU, then dropout -> head. Everything before the first
dropout is the same in all S passes, so it runs once per window. Writing the
first stochastic layer as (mask * h1) W2^T = mask (diag(h1) W2^T) folds h1
into the weights; inactive ReLU units (h1_j = 0) contribute nothing whatever
their mask, so their columns and masks are dropped altogether. What is left
per window is one (S x K) @ (K x H) product (K active units), a ReLU, a
masked mat-vec and two moments, in float32 with preallocated buffers.

Dropout semantics are torch's inverted dropout: each unit is kept with
probability 1 - p and scaled by 1 / (1 - p), masks independent across units,
passes and windows. Masks come from 16-bit uniforms (four per raw 64-bit draw
of a seeded SFC64 generator): a unit is dropped when u < round(p 2^16), which
realizes p to within 2^-17 (0.2 becomes 0.199997), and kept units are scaled
by 1 / (1 - that p) so each pass stays unbiased. Fresh masks are drawn for
every window; nothing is recycled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from numpy.typing import ArrayLike
from torch import nn

from ebrake_estimator.model import SlipMLP

_LEVELS = 1 << 16


@dataclass(frozen=True)
class McDropoutConfig:
    """Settings of the MC-dropout predictor.

    Parameters
    ----------
    samples : int
        Number S of stochastic passes per window, >= 1 (the paper's 500).
    seed : int
        Seed of the mask generator, >= 0; the outputs are a function of the
        seed and of the sequence of calls.
    observation_variance : float
        Sigma of eq. (12), slip^2, >= 0, added to the scaled MC variance.
    variance_scale : float
        Multiplier on the MC-dropout variance, >= 0 (1 is eq. 12 as printed;
        a recalibrated value comes from ``calibration.Calibration.mc_scale``).
    chunk : int
        Windows per chunk in :meth:`McDropoutPredictor.predict_batch`, >= 1;
        working memory is about 24 chunk S hidden bytes (6 MB at the defaults).
    """

    samples: int = 500
    seed: int = 0
    observation_variance: float = 0.0
    variance_scale: float = 1.0
    chunk: int = 16

    def __post_init__(self) -> None:
        if self.samples < 1:
            raise ValueError(f"McDropoutConfig.samples must be >= 1, got {self.samples}")
        if self.seed < 0:
            raise ValueError(f"McDropoutConfig.seed must be >= 0, got {self.seed}")
        for name in ("observation_variance", "variance_scale"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"McDropoutConfig.{name} must be a finite number >= 0, got {value!r}")
        if self.chunk < 1:
            raise ValueError(f"McDropoutConfig.chunk must be >= 1, got {self.chunk}")


@dataclass(frozen=True)
class McEstimate:
    """MC-dropout prediction for one window.

    Attributes
    ----------
    mean : float
        Predicted optimal slip, eq. (11), dimensionless.
    sigma : float
        sqrt(variance_scale x MC variance + Sigma), eq. (12), slip.
    mc_variance : float
        Variance of the S passes (1/S normalization, as eq. 12), slip^2.
    samples : np.ndarray or None
        The S pass outputs (float32, a copy), when asked for.
    """

    mean: float
    sigma: float
    mc_variance: float
    samples: np.ndarray | None = None


@dataclass(frozen=True)
class McBatchEstimate:
    """MC-dropout predictions for B windows: arrays of shape (B,), ``samples`` (B, S) when asked for."""

    mean: np.ndarray
    sigma: np.ndarray
    mc_variance: np.ndarray
    samples: np.ndarray | None = None


@dataclass(frozen=True)
class _Layer:
    """A Linear that follows a dropout, ready for the stochastic passes."""

    weight_t: np.ndarray  # (in, out), float32, already scaled by 1 / keep of the dropout before it
    bias: np.ndarray  # (out,), float32
    drop_below: np.uint16  # a unit is dropped when its 16-bit uniform is below this


@dataclass(frozen=True)
class _Buffers:
    """Working arrays reused across calls (sized for a number of rows = windows x passes)."""

    masks: np.ndarray
    outputs: list[np.ndarray]
    biases: list[np.ndarray]  # hidden-layer biases tiled to (rows, hidden): a broadcast add is 3x slower
    zeros: np.ndarray  # (rows, hidden): np.maximum against an array is 4x faster than against a scalar 0


def _dropout(p: float) -> tuple[np.uint16, float]:
    """16-bit drop threshold and the inverted-dropout scale for probability ``p``."""
    threshold = min(round(p * _LEVELS), _LEVELS - 1)
    return np.uint16(threshold), _LEVELS / (_LEVELS - threshold)


class McDropoutPredictor:
    """MC-dropout mean and sigma of a SlipMLP, computed with numpy from a copy of its weights.

    Parameters
    ----------
    model : SlipMLP
        Network whose ``body`` is [Linear, ReLU, Dropout] x layers and whose
        ``head`` is a Linear to one output; its weights are copied (later
        training does not affect the predictor).
    config : McDropoutConfig
        Passes, seed and the eq. (12) variance terms.
    """

    def __init__(self, model: SlipMLP, config: McDropoutConfig = McDropoutConfig()) -> None:
        self._config = config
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

        def array(t: torch.Tensor) -> np.ndarray:
            # A copy: numpy would otherwise share the tensor's memory and follow later training.
            return np.array(t.detach().cpu().numpy(), dtype=np.float32, order="C", copy=True)

        self._input_mean = array(model.input_mean)
        self._input_std = array(model.input_std)
        self._w1_t = np.ascontiguousarray(array(linears[0].weight).T)
        self._b1 = array(linears[0].bias)
        self._layers: list[_Layer] = []
        for linear, p in zip(linears[1:], drops, strict=True):
            threshold, scale = _dropout(p)
            weight_t = np.ascontiguousarray(array(linear.weight).T * np.float32(scale))
            self._layers.append(_Layer(weight_t, array(linear.bias), threshold))
        self._head_bias = self._layers[-1].bias[0]
        self._inputs = self._w1_t.shape[0]
        self._hidden = self._w1_t.shape[1]
        self._generator = np.random.SFC64(config.seed)
        self._single = self._buffers(config.samples)
        self._centred = np.empty(config.samples)
        self._batch: _Buffers | None = None
        self._batch_inputs: np.ndarray | None = None

    def _buffers(self, rows: int) -> _Buffers:
        widths = [layer.weight_t.shape[0] for layer in self._layers]
        return _Buffers(
            masks=np.empty(rows * sum(widths), dtype=np.float32),
            outputs=[np.empty((rows, layer.weight_t.shape[1]), dtype=np.float32) for layer in self._layers],
            biases=[np.tile(layer.bias, (rows, 1)) for layer in self._layers[:-1]],
            zeros=np.zeros((rows, self._hidden), dtype=np.float32),
        )

    @property
    def config(self) -> McDropoutConfig:
        """Settings in use."""
        return self._config

    @property
    def inputs(self) -> int:
        """Window length 2 n the predictor takes."""
        return self._inputs

    def reseed(self, seed: int) -> None:
        """Restart the mask generator from ``seed`` (>= 0)."""
        if seed < 0:
            raise ValueError(f"seed must be >= 0, got {seed}")
        self._generator = np.random.SFC64(seed)

    def _first(self, x: np.ndarray) -> np.ndarray:
        """Deterministic part, normalization and first Linear+ReLU, in float32 as torch computes it."""
        z = (x.astype(np.float32, copy=False) - self._input_mean) / self._input_std
        h = z @ self._w1_t
        h += self._b1
        return np.maximum(h, 0.0, out=h)

    def _masks(self, buffers: _Buffers, rows: int, first_width: int) -> list[np.ndarray]:
        """Fresh 0/1 masks for the inputs of every stochastic layer, shapes (rows, width)."""
        widths = [first_width] + [layer.weight_t.shape[0] for layer in self._layers[1:]]
        total = rows * sum(widths)
        uniforms = self._generator.random_raw((total + 3) // 4).view(np.uint16)
        masks = []
        offset = 0
        for width, layer in zip(widths, self._layers, strict=True):
            part = slice(offset, offset + rows * width)
            np.greater_equal(uniforms[part], layer.drop_below, out=buffers.masks[part])
            masks.append(buffers.masks[part].reshape(rows, width))
            offset += rows * width
        return masks

    def _propagate(self, buffers: _Buffers, masks: list[np.ndarray], rows: int) -> np.ndarray:
        """From the first stochastic layer's output (in ``buffers.outputs[0]``) to the head: (rows,) float32."""
        out = buffers.outputs[0][:rows]
        zeros = buffers.zeros[:rows]
        for layer, mask, bias, buffer in zip(
            self._layers[1:], masks[1:], buffers.biases, buffers.outputs[1:], strict=True
        ):
            out += bias[:rows]
            np.maximum(out, zeros, out=out)
            out *= mask
            nxt = buffer[:rows]
            np.matmul(out, layer.weight_t, out=nxt)
            out = nxt
        result = out[:, 0]
        result += self._head_bias
        return result

    def _moments(self, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean and 1/S variance of each row of (B, S) samples, accumulated in float64 (two passes)."""
        values = samples.astype(np.float64)
        mean = values.sum(axis=-1) / samples.shape[-1]
        values -= mean[..., None]
        return mean, np.einsum("...i,...i->...", values, values) / samples.shape[-1]

    def _sigma(self, mc_variance: np.ndarray) -> np.ndarray:
        c = self._config
        return np.sqrt(c.variance_scale * mc_variance + c.observation_variance)

    def predict(self, window: ArrayLike, return_samples: bool = False) -> McEstimate:
        """MC-dropout estimate for one window.

        Parameters
        ----------
        window : array_like, shape (2 n,)
            Raw interleaved pairs [lambda_1, mu_1, ...], dimensionless.
        return_samples : bool
            Also return the S pass outputs.

        Returns
        -------
        McEstimate
            Mean, sigma, MC variance (and samples).
        """
        x = np.asarray(window)
        if x.shape != (self._inputs,):
            raise ValueError(f"window must have shape ({self._inputs},), got {x.shape}")
        h1 = self._first(x)
        s = self._config.samples
        active = np.flatnonzero(h1)
        buffers = self._single
        masks = self._masks(buffers, s, active.size)
        # Inactive units are zero whatever their mask: only the active rows of the folded weights remain.
        folded = h1[active, None] * self._layers[0].weight_t[active]
        np.matmul(masks[0], folded, out=buffers.outputs[0])
        out = self._propagate(buffers, masks, s)
        # The same two-pass float64 moments as _moments, in a preallocated buffer: one window is latency-bound.
        centred = self._centred
        centred[:] = out
        mean = float(centred.sum()) / s
        centred -= mean
        mc_variance = float(centred @ centred) / s
        return McEstimate(
            mean=mean,
            sigma=math.sqrt(self._config.variance_scale * mc_variance + self._config.observation_variance),
            mc_variance=mc_variance,
            samples=out.copy() if return_samples else None,
        )

    def predict_batch(self, windows: ArrayLike, return_samples: bool = False) -> McBatchEstimate:
        """MC-dropout estimates for many windows, S fresh passes each.

        Parameters
        ----------
        windows : array_like, shape (B, 2 n)
            Raw interleaved windows, dimensionless.
        return_samples : bool
            Also return the (B, S) pass outputs.

        Returns
        -------
        McBatchEstimate
            Mean, sigma and MC variance of shape (B,) (and samples).
        """
        x = np.asarray(windows)
        if x.ndim != 2 or x.shape[1] != self._inputs:
            raise ValueError(f"windows must have shape (B, {self._inputs}), got {x.shape}")
        h1 = self._first(x)
        s, chunk = self._config.samples, self._config.chunk
        if self._batch is None or self._batch_inputs is None:
            self._batch = self._buffers(chunk * s)
            self._batch_inputs = np.empty((chunk * s, self._hidden), dtype=np.float32)
        buffers = self._batch
        mean = np.empty(x.shape[0])
        mc_variance = np.empty(x.shape[0])
        samples = np.empty((x.shape[0], s), dtype=np.float32) if return_samples else None
        for lo in range(0, x.shape[0], chunk):
            part = h1[lo : lo + chunk]
            rows = part.shape[0] * s
            masks = self._masks(buffers, rows, self._hidden)
            inputs = self._batch_inputs[:rows]
            shape = (part.shape[0], s, self._hidden)
            np.multiply(masks[0].reshape(shape), part[:, None, :], out=inputs.reshape(shape))
            np.matmul(inputs, self._layers[0].weight_t, out=buffers.outputs[0][:rows])
            out = self._propagate(buffers, masks, rows).reshape(part.shape[0], s)
            mean[lo : lo + chunk], mc_variance[lo : lo + chunk] = self._moments(out)
            if samples is not None:
                samples[lo : lo + chunk] = out
        return McBatchEstimate(mean=mean, sigma=self._sigma(mc_variance), mc_variance=mc_variance, samples=samples)
