"""Fast MC-dropout inference of a :class:`~ebrake_estimator.model.SlipMLP` for the brake loop (eqs. 11-12).

The network is z = (x - m) / s, h1 = relu(W1 z + b1), then per hidden layer
dropout -> Linear -> ReLU, then dropout -> head. Everything before the first
dropout is the same in all S passes, so it runs once per window (in float64,
the normalization folded into W1). Writing the first stochastic layer as
(mask * h1) W2^T = mask (diag(h1) W2^T) folds h1 into the weights; inactive
ReLU units (h1_j = 0) contribute nothing whatever their mask, so their rows
and masks are dropped altogether. Activations are laid out units x passes,
each with a constant row of ones that carries the next bias through the
product. What is left per window is one (H x (K + 1)) @ ((K + 1) x S)
product (K active units), a ReLU, a mask, the head's mat-vec and two
reductions for the moments, in float32 with preallocated buffers: about 15
numpy calls and a single allocation (the raw draws).

Dropout semantics are torch's inverted dropout: each unit is kept with
probability 1 - p and scaled by 1 / (1 - p), masks independent across units,
passes and windows. Masks come from 16-bit uniforms (four per raw 64-bit draw
of a seeded SFC64 generator): a unit is dropped when u < round(p 2^16), which
realizes p to within 2^-17 (0.2 becomes 0.199997), and kept units are scaled
by 1 / (1 - that p) so each pass stays unbiased. Every call draws fresh raw
bits, consumed in order, unit-major (each unit's S passes in a row): the
first dropout's units (a single window: only the active ones; a chunk of
windows: all, window-major within a unit), then all units of each later
dropout. Nothing is recycled or skipped.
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
    """A Linear that follows a dropout, laid out for activations with units along rows and passes along columns."""

    weight: np.ndarray  # (out, in + 1), float32: weight scaled by 1 / keep of the dropout before it, bias last
    drop_below: np.uint16  # a unit is dropped when its 16-bit uniform is below this


@dataclass(frozen=True)
class _Buffers:
    """Working arrays reused across calls, sized for a number of columns = windows x passes."""

    masks: np.ndarray  # flat float32 masks, one row of columns per unit
    activations: list[np.ndarray]  # (hidden + 1, columns) per hidden stochastic layer; the last row stays 1 (bias)
    zeros: np.ndarray  # (columns,): np.maximum against a contiguous row is 4x faster than against a scalar 0
    output: np.ndarray  # (columns,) float32 head outputs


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
        hidden = linears[0].out_features
        for i, linear in enumerate(linears[1:], start=1):
            expected = (1 if linear is model.head else hidden, hidden)
            if tuple(linear.weight.shape) != expected:
                raise ValueError(
                    f"Linear {i} must map {expected[1]} to {expected[0]} units, got {tuple(linear.weight.shape)}"
                )

        def array(t: torch.Tensor, dtype: type = np.float32) -> np.ndarray:
            # A copy: numpy would otherwise share the tensor's memory and follow later training.
            return np.array(t.detach().cpu().numpy(), dtype=dtype, order="C", copy=True)

        # Normalization folded into the first Linear, in float64 (about 1e-15 from exact, where torch's float32
        # is 1e-7): h1 = x @ W + c with W = W1^T / s and c = b1 - m @ W.
        w1 = array(linears[0].weight, np.float64).T / array(model.input_std, np.float64)[:, None]
        self._w1 = np.ascontiguousarray(w1)
        self._b1 = array(linears[0].bias, np.float64) - array(model.input_mean, np.float64) @ w1
        self._layers: list[_Layer] = []
        for linear, p in zip(linears[1:], drops, strict=True):
            threshold, scale = _dropout(p)
            weight = np.concatenate([array(linear.weight) * np.float32(scale), array(linear.bias)[:, None]], axis=1)
            self._layers.append(_Layer(np.ascontiguousarray(weight), threshold))
        thresholds = {layer.drop_below for layer in self._layers}
        self._common_threshold = thresholds.pop() if len(thresholds) == 1 else None
        self._inputs = self._w1.shape[0]
        self._hidden = self._w1.shape[1]
        self._generator = np.random.SFC64(config.seed)
        s = config.samples
        # Single window: the first stochastic layer is folded, F = [b; h1_j W_j / keep for active j], and its
        # masks get a leading row of ones so that one (out x (K + 1)) @ ((K + 1) x S) product adds the bias.
        first = self._layers[0].weight
        self._fold_weight = np.ascontiguousarray(first[:, :-1].T)
        self._products = np.empty_like(self._fold_weight)
        self._folded = np.empty((self._hidden + 1, first.shape[0]), dtype=np.float32)
        self._folded[0] = first[:, -1]
        # h1 as a column (to scale the rows of the folded weights) and the same memory flat.
        self._h1 = np.empty((self._hidden, 1))
        self._h1_flat = self._h1[:, 0]
        self._active = np.empty(self._hidden, dtype=bool)
        # Rows [1, d]: one product gives the sum and the sum of squares of the differences d.
        self._centred = np.ones((2, s))
        self._sums = np.empty(2)
        self._single = self._buffers(s, lead=s)
        self._single.masks[:s] = 1.0
        self._single_first = self._first_out(self._single, s)
        self._batch: _Buffers | None = None
        self._batch_inputs: np.ndarray | None = None

    def _buffers(self, columns: int, lead: int = 0) -> _Buffers:
        activations = []
        for _ in self._layers[1:]:
            buffer = np.empty((self._hidden + 1, columns), dtype=np.float32)
            buffer[-1] = 1.0
            activations.append(buffer)
        return _Buffers(
            masks=np.empty(lead + columns * self._hidden * len(self._layers), dtype=np.float32),
            activations=activations,
            zeros=np.zeros(columns, dtype=np.float32),
            output=np.empty(columns, dtype=np.float32),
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

    def _masks(self, flat: np.ndarray, start: int, first: int, columns: int) -> list[np.ndarray]:
        """Fresh 0/1 masks in ``flat`` from ``start``, one row of ``columns`` per unit.

        Rows of the first dropout's ``first`` units come first, then ``hidden`` rows per later dropout,
        whose (hidden, columns) views are returned. The 16-bit uniforms are the generator's next raw
        draws, consumed in that order; none is used twice.
        """
        block = self._hidden * columns
        total = first * columns + block * (len(self._layers) - 1)
        uniforms = self._generator.random_raw((total + 3) // 4).view(np.uint16)
        end = start + total
        rest = start + first * columns
        if self._common_threshold is not None:
            # All dropouts share p (the usual case): one comparison over the contiguous block.
            np.greater_equal(uniforms[:total], self._common_threshold, out=flat[start:end])
        else:
            bounds = [start, *range(rest, end + 1, block)]
            for layer, lo, hi in zip(self._layers, bounds[:-1], bounds[1:], strict=True):
                np.greater_equal(uniforms[lo - start : hi - start], layer.drop_below, out=flat[lo:hi])
        return [flat[lo : lo + block].reshape(self._hidden, columns) for lo in range(rest, end, block)]

    def _propagate(self, buffers: _Buffers, masks: list[np.ndarray], columns: int) -> np.ndarray:
        """From the first stochastic layer's output (in ``buffers.activations[0]``) to the head: (columns,) float32.

        ``masks`` are those of the dropouts after the first; with a single hidden layer the first stochastic
        Linear is the head and has already written ``buffers.output``.
        """
        output = buffers.output[:columns]
        zeros = buffers.zeros[:columns]
        for i, (layer, mask) in enumerate(zip(self._layers[1:], masks, strict=True)):
            a = buffers.activations[i][:, :columns]
            pre = a[:-1]
            np.maximum(pre, zeros, out=pre)
            pre *= mask
            last = i + 2 == len(self._layers)
            np.matmul(layer.weight, a, out=output[None, :] if last else buffers.activations[i + 1][:-1, :columns])
        return output

    def _first_out(self, buffers: _Buffers, columns: int) -> np.ndarray:
        """Where the first stochastic Linear writes: the next activations, or the head output for one layer."""
        if buffers.activations:
            return buffers.activations[0][:-1, :columns]
        return buffers.output[None, :columns]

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
        s = self._config.samples
        h1, active = self._h1_flat, self._active
        np.matmul(x, self._w1, out=h1)
        np.add(h1, self._b1, out=h1)
        np.greater(h1, 0.0, out=active)
        k = int(np.count_nonzero(active))
        # Inactive ReLU units are zero whatever their mask: only the active rows of the folded weights remain.
        np.multiply(self._h1, self._fold_weight, out=self._products)
        folded = self._folded[: k + 1]
        np.compress(active, self._products, axis=0, out=folded[1:])
        buffers = self._single
        masks = self._masks(buffers.masks, s, k, s)
        np.matmul(folded.T, buffers.masks[: s * (k + 1)].reshape(k + 1, s), out=self._single_first)
        out = self._propagate(buffers, masks, s)
        # Moments in float64 about the first sample, which makes the differences exact and a constant output's
        # variance exactly 0; two reductions instead of the two passes of _moments (one window is latency-bound).
        centred, sums = self._centred, self._sums
        np.subtract(out, out[0], out=centred[1], dtype=np.float64)
        np.matmul(centred, centred[1], out=sums)
        shift = float(sums[0]) / s
        # Rounding can leave a few 1e-20 below 0 when the passes (nearly) agree.
        mc_variance = max(float(sums[1]) / s - shift * shift, 0.0)
        return McEstimate(
            mean=float(out[0]) + shift,
            sigma=math.sqrt(self._config.variance_scale * mc_variance + self._config.observation_variance),
            mc_variance=mc_variance,
            samples=out.copy() if return_samples else None,
        )

    def _moments(self, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean and 1/S variance of each row of (B, S) samples, accumulated in float64 (two passes)."""
        values = samples.astype(np.float64)
        mean = values.sum(axis=-1) / samples.shape[-1]
        values -= mean[..., None]
        return mean, np.einsum("...i,...i->...", values, values) / samples.shape[-1]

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
        h1 = x @ self._w1
        h1 += self._b1
        h1 = np.maximum(h1, 0.0).astype(np.float32)
        s, chunk = self._config.samples, self._config.chunk
        if self._batch is None or self._batch_inputs is None:
            self._batch = self._buffers(chunk * s)
            # Masked first-layer outputs with a row of ones, so that the first product adds the bias.
            self._batch_inputs = np.empty((self._hidden + 1, chunk * s), dtype=np.float32)
            self._batch_inputs[-1] = 1.0
        buffers = self._batch
        mean = np.empty(x.shape[0])
        mc_variance = np.empty(x.shape[0])
        samples = np.empty((x.shape[0], s), dtype=np.float32) if return_samples else None
        for lo in range(0, x.shape[0], chunk):
            part = h1[lo : lo + chunk]
            columns = part.shape[0] * s
            masks = self._masks(buffers.masks, 0, self._hidden, columns)
            inputs = self._batch_inputs[:, :columns]
            shape = (self._hidden, part.shape[0], s)
            first = buffers.masks[: self._hidden * columns].reshape(shape)
            np.multiply(first, part.T[:, :, None], out=inputs[:-1].reshape(shape))
            np.matmul(self._layers[0].weight, inputs, out=self._first_out(buffers, columns))
            out = self._propagate(buffers, masks, columns).reshape(part.shape[0], s)
            mean[lo : lo + chunk], mc_variance[lo : lo + chunk] = self._moments(out)
            if samples is not None:
                samples[lo : lo + chunk] = out
        return McBatchEstimate(mean=mean, sigma=self._sigma(mc_variance), mc_variance=mc_variance, samples=samples)
