"""Fast MC-dropout inference of a :class:`~ebrake_estimator.model.SlipMLP` for the brake loop (eqs. 11-12).

The network is z = (x - m) / s, h1 = relu(W1 z + b1), then per hidden layer
dropout -> Linear -> ReLU, then dropout -> head. Everything before the first
dropout is the same in all S passes, so it runs once per window (in float64,
the normalization folded into W1). Writing the first stochastic layer as
(mask * h1) W2^T = mask (diag(h1) W2^T) folds h1 into the weights; inactive
ReLU units (h1_j = 0) contribute nothing whatever their mask, so their rows
and masks are dropped altogether. The S passes then run in float32 in blocks
of passes, one call of a compiled C kernel per window (:mod:`ebrake_estimator.mc_kernel`),
with preallocated buffers and no allocation; where the kernel is not built, the
same operations in numpy (slower, the same bits).

Dropout semantics are torch's inverted dropout: each unit is kept with
probability 1 - p and scaled by 1 / (1 - p), masks independent across units,
passes and windows. Masks come from 16-bit uniforms (four per raw 64-bit draw
of a seeded SFC64 generator): a unit is dropped when u < round(p 2^16), which
realizes p to within 2^-17 (0.2 becomes 0.199997), and kept units are scaled
by 1 / (1 - that p) so each pass stays unbiased. Every window draws fresh raw
bits, consumed in order, unit-major (each unit's S passes in a row): the
first dropout's active units, then all units of each later dropout. Nothing
is recycled or skipped; a batch is its windows one after another.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ebrake_estimator.calibration import band_scale, checked_bands
from ebrake_estimator.mlp_weights import MlpWeights, sorted_pairs

if TYPE_CHECKING:
    from ebrake_estimator.mc_kernel import Kernel, NumpyKernel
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
    slip_edges, band_scales : tuple of float
        Window-slip bands and their variance multipliers, as in
        ``calibration.Calibration`` (empty: none); the window slip is the mean
        slip of the window's pairs.
    """

    samples: int = 500
    seed: int = 0
    observation_variance: float = 0.0
    variance_scale: float = 1.0
    slip_edges: tuple[float, ...] = ()
    band_scales: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if self.samples < 1:
            raise ValueError(f"McDropoutConfig.samples must be >= 1, got {self.samples}")
        if self.seed < 0:
            raise ValueError(f"McDropoutConfig.seed must be >= 0, got {self.seed}")
        for name in ("observation_variance", "variance_scale"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"McDropoutConfig.{name} must be a finite number >= 0, got {value!r}")
        edges, scales = checked_bands("McDropoutConfig", self.slip_edges, self.band_scales)
        object.__setattr__(self, "slip_edges", edges)
        object.__setattr__(self, "band_scales", scales)

    def band_scale(self, window_slip: float) -> float:
        """Variance multiplier for a window of mean slip ``window_slip``: 1 without bands (scalar, for one window)."""
        if not self.band_scales:
            return 1.0
        return self.band_scales[bisect.bisect_right(self.slip_edges, window_slip)]


@dataclass(frozen=True)
class McEstimate:
    """MC-dropout prediction for one window.

    Attributes
    ----------
    mean : float
        Predicted optimal slip, eq. (11), dimensionless.
    sigma : float
        sqrt(band scale x (variance_scale x MC variance + Sigma)), eq. (12), slip.
    mc_variance : float
        Variance of the S passes (1/S normalization, as eq. 12), slip^2.
    window_slip : float
        Mean slip of the window's pairs, dimensionless (what selects the band).
    samples : np.ndarray or None
        The S pass outputs (float32, a copy), when asked for.
    ood_score : float
        Out-of-distribution score, dimensionless (``ood.OodModel``; 0 when the predictor has none).
    """

    mean: float
    sigma: float
    mc_variance: float
    window_slip: float
    samples: np.ndarray | None = None
    ood_score: float = 0.0


@dataclass(frozen=True)
class McBatchEstimate:
    """MC-dropout predictions for B windows: arrays of shape (B,), ``samples`` (B, S) when asked for.

    ``ood_score`` (B,) is None when the predictor has no out-of-distribution model.
    """

    mean: np.ndarray
    sigma: np.ndarray
    mc_variance: np.ndarray
    window_slip: np.ndarray
    samples: np.ndarray | None = None
    ood_score: np.ndarray | None = None


def _dropout(p: float) -> tuple[np.uint16, float]:
    """16-bit drop threshold and the inverted-dropout scale for probability ``p``."""
    threshold = min(round(p * _LEVELS), _LEVELS - 1)
    return np.uint16(threshold), _LEVELS / (_LEVELS - threshold)


class McDropoutPredictor:
    """MC-dropout mean and sigma of a SlipMLP, computed by the MC-dropout kernel from a copy of its weights.

    The kernel is the compiled one, or its numpy equivalent as ``mc_kernel.backend()`` says when the
    predictor is made.

    Parameters
    ----------
    model : MlpWeights or SlipMLP
        The network's weights, or a SlipMLP whose ``body`` is [Linear, ReLU,
        Dropout] x layers and whose ``head`` is a Linear to one output; its
        weights are copied (later training does not affect the predictor).
    config : McDropoutConfig
        Passes, seed and the eq. (12) variance terms.
    """

    def __init__(self, model: MlpWeights | SlipMLP, config: McDropoutConfig = McDropoutConfig()) -> None:
        # Imported here: the least-squares baseline imports this module for McEstimate and must not load the kernel.
        from ebrake_estimator import mc_kernel

        self._config = config
        if not isinstance(model, MlpWeights):
            # Only a torch model needs torch: the runtime path hands over MlpWeights from a .npz artifact.
            from ebrake_estimator.model import mlp_weights

            model = mlp_weights(model)
        weights = model
        self._sort = weights.sort_pairs
        hidden = weights.hidden
        # Normalization folded into the first Linear, in float64 (about 1e-15 from exact, where torch's float32
        # is 1e-7): h1 = x @ W + c with W = W1^T / s and c = b1 - m @ W.
        w1 = weights.weights[0].T / weights.input_std[:, None]
        self._w1 = np.ascontiguousarray(w1)
        self._b1 = np.ascontiguousarray(weights.biases[0] - weights.input_mean @ w1)
        self._inputs, self._hidden = self._w1.shape
        # Stochastic Linear k, scaled by 1 / keep of dropout k, bias in the last column; the head fills row 0.
        drops = weights.dropout
        self._weights = np.zeros((len(drops), hidden, hidden + 1), dtype=np.float32)
        self._thresholds = np.empty(len(drops), dtype=np.uint16)
        for k, (w, b, p) in enumerate(zip(weights.weights[1:], weights.biases[1:], drops, strict=True)):
            self._thresholds[k], scale = _dropout(p)
            rows = w.shape[0]
            self._weights[k, :rows, :hidden] = w * scale
            self._weights[k, :rows, hidden] = b
        self._state = mc_kernel.seed_state(config.seed)
        self._out = np.empty((1, config.samples), dtype=np.float32)
        self._kernel: Kernel | NumpyKernel = mc_kernel.make_kernel(
            self._w1, self._b1, self._weights, self._thresholds, self._state, config.samples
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
        from ebrake_estimator.mc_kernel import seed_state

        if seed < 0:
            raise ValueError(f"seed must be >= 0, got {seed}")
        self._state[:] = seed_state(seed)

    def _sigma(self, mc_variance: np.ndarray, window_slip: np.ndarray) -> np.ndarray:
        c = self._config
        scale = band_scale(c.slip_edges, c.band_scales, window_slip)
        return np.sqrt(scale * (c.variance_scale * mc_variance + c.observation_variance))

    def predict(self, window: ArrayLike, return_samples: bool = False) -> McEstimate:
        """MC-dropout estimate for one window.

        Parameters
        ----------
        window : array_like, shape (2 n,)
            Raw interleaved pairs [lambda_1, mu_1, ...], dimensionless, finite.
        return_samples : bool
            Also return the S pass outputs.

        Returns
        -------
        McEstimate
            Mean, sigma, MC variance (and samples).

        Raises
        ------
        ValueError
            For a window of another shape or with a NaN or infinite value (no mask is drawn then).
        """
        x = np.ascontiguousarray(window, dtype=np.float64)
        if x.shape != (self._inputs,):
            raise ValueError(f"window must have shape ({self._inputs},), got {x.shape}")
        if self._sort:
            x = np.ascontiguousarray(sorted_pairs(x[None, :])[0])
        out = self._out[0]
        moments = self._kernel.window(x, out)
        if moments is None:
            raise ValueError("window must be finite, got a NaN or infinite value")
        mean, mc_variance, window_slip = moments
        c = self._config
        return McEstimate(
            mean=mean,
            sigma=math.sqrt(c.band_scale(window_slip) * (c.variance_scale * mc_variance + c.observation_variance)),
            mc_variance=mc_variance,
            window_slip=window_slip,
            samples=out.copy() if return_samples else None,
        )

    def predict_batch(self, windows: ArrayLike, return_samples: bool = False) -> McBatchEstimate:
        """MC-dropout estimates for many windows, S fresh passes each, as :meth:`predict` on each in turn.

        Parameters
        ----------
        windows : array_like, shape (B, 2 n)
            Raw interleaved windows, dimensionless, finite.
        return_samples : bool
            Also return the (B, S) pass outputs.

        Returns
        -------
        McBatchEstimate
            Mean, sigma and MC variance of shape (B,) (and samples).

        Raises
        ------
        ValueError
            For another shape, or a NaN or infinite value anywhere (checked before any mask is drawn).
        """
        x = np.ascontiguousarray(windows, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self._inputs:
            raise ValueError(f"windows must have shape (B, {self._inputs}), got {x.shape}")
        if not np.isfinite(x).all():
            rows = np.flatnonzero(~np.isfinite(x).all(axis=1))
            raise ValueError(f"windows must be finite, got a NaN or infinite value in rows {rows[:10].tolist()}")
        if self._sort:
            x = np.ascontiguousarray(sorted_pairs(x))
        results = np.empty((x.shape[0], 3))
        samples = np.empty((x.shape[0], self._config.samples), dtype=np.float32) if return_samples else None
        out = samples if samples is not None and x.shape[0] > 0 else self._out
        self._kernel.windows(x, out, results)
        mean, mc_variance, window_slip = (np.ascontiguousarray(results[:, i]) for i in range(3))
        return McBatchEstimate(
            mean=mean,
            sigma=self._sigma(mc_variance, window_slip),
            mc_variance=mc_variance,
            window_slip=window_slip,
            samples=samples,
        )
