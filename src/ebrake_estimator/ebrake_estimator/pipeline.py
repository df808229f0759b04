"""The estimator core as the closed loop runs it: reconstruction -> window -> MC dropout, decimated, with a status.

Per plant step k and wheel, the measurement goes through the (slip, friction)
reconstruction of ``ebrake_estimator.reconstruction`` into that wheel's
``SlipWindow``; when k is a multiple of ``decimation`` an estimate is formed for
each wheel (left first, then right: the MC-dropout masks are drawn in that order,
which is what makes the run a function of the seed):

- STALE when the newest valid pair is older than ``stale_time``,
- WARMING_UP while the window is not full,
- INVALID when the MC-dropout mean is not a finite slip in (0, 1),
- DEGRADED when sigma / mean exceeds ``degraded_threshold``, else OK.

With an :class:`~ebrake_estimator.rls.RlsPredictor` (kind ``rls``) each wheel's valid pairs also
stream into that wheel's RLS tracker, and the estimate on a tick is the tracker's: the same
statuses, and DEGRADED also when the tracker says its peak is at the end of the covered slip range.

The estimate carries ``step`` = k (the tick, so a lockstep consumer can wait for it)
and ``time`` = the time of the newest pair in the window. The ROS estimator node must
run this same sequence for the graph to match the in-process loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ebrake_common.measurement import Measurement
from ebrake_estimator.artifact_error import ArtifactError
from ebrake_estimator.baseline import BaselinePredictor
from ebrake_estimator.ensemble import EnsemblePredictor
from ebrake_estimator.estimate import (
    OOD_FLAG,
    STATUS_DEGRADED,
    STATUS_INVALID,
    STATUS_OK,
    STATUS_STALE,
    STATUS_WARMING_UP,
    SlipEstimate,
)
from ebrake_estimator.estimator_artifact import DEFAULT_ESTIMATOR, load_estimator_artifact
from ebrake_estimator.mc_dropout import McDropoutPredictor
from ebrake_estimator.peak_evidence import PeakEvidence, PeakEvidenceParams
from ebrake_estimator.reconstruction import ReconstructionConfig, WheelDynamics, WheelReconstructor
from ebrake_estimator.rls import RlsPredictor
from ebrake_estimator.window import SlipWindow

WHEELS = 2
KINDS = ("mlp", "baseline", "rls")
"""Estimator kinds: the MC-dropout MLP, the window least-squares baseline (sigma 0), streaming RLS."""


@dataclass(frozen=True)
class EstimatorSettings:
    """How often and how the in-process estimator runs.

    Parameters
    ----------
    decimation : int
        Estimate every ``decimation`` plant steps, in [1, window]: with decimation <= n
        every pair is in at least one estimated window. The default 10 is 100 Hz at 1 kHz:
        an estimate is at most 9 ms old, well inside the controller's 50 ms staleness
        limit, and two wheels at S = 500 fit the 10 ms budget of a real-time tick.
    window : int
        Pairs n per window, >= 1 (the paper's 15; must match the model).
    samples : int
        MC-dropout passes S, >= 2 (the paper's 500).
    degraded_threshold : float
        Normalized sigma above which an estimate is DEGRADED, finite, > 0.
    stale_time : float
        Age of the newest valid pair beyond which the estimate is STALE, s, finite, > 0.
    """

    decimation: int = 10
    window: int = 15
    samples: int = 500
    degraded_threshold: float = 0.25
    stale_time: float = 0.05

    def __post_init__(self) -> None:
        owner = "EstimatorSettings"
        if not (isinstance(self.window, int) and self.window >= 1):
            raise ValueError(f"{owner}.window must be an integer >= 1, got {self.window!r}")
        if not (isinstance(self.decimation, int) and 1 <= self.decimation <= self.window):
            raise ValueError(
                f"{owner}.decimation must be an integer in [1, window={self.window}], got {self.decimation!r}"
            )
        if not (isinstance(self.samples, int) and self.samples >= 2):
            raise ValueError(f"{owner}.samples must be an integer >= 2, got {self.samples!r}")
        for name, unit in (("degraded_threshold", ""), ("stale_time", " s")):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
                raise ValueError(f"{owner}.{name} must be a finite number > 0{unit}, got {value!r}")


def load_predictor(path: str | Path = DEFAULT_ESTIMATOR, samples: int = 500, window: int = 15) -> EnsemblePredictor:
    """Predictor of a trained artifact, with the artifact's calibration of sigma and its OOD model.

    A runtime ``.npz`` artifact (:mod:`ebrake_estimator.estimator_artifact`) loads without torch; a
    training ``.pt`` artifact (:mod:`ebrake_estimator.artifact`, one network, no OOD model) needs torch.

    Raises
    ------
    ebrake_estimator.artifact_error.ArtifactError
        Missing, unreadable or incompatible artifact.
    """
    path = Path(path)
    if path.suffix == ".pt":
        # Training artifacts are torch files; only this branch loads torch.
        from ebrake_estimator.artifact import load_artifact
        from ebrake_estimator.model import mlp_weights

        legacy = load_artifact(path, expected_window=window)
        return EnsemblePredictor([mlp_weights(legacy.model)], legacy.calibration, samples=samples)
    artifact = load_estimator_artifact(path, expected_window=window)
    if samples % len(artifact.members):
        raise ArtifactError(
            path, f"{len(artifact.members)} members cannot share S = {samples} passes evenly: choose a multiple"
        )
    return EnsemblePredictor(artifact.members, artifact.calibration, samples=samples, ood=artifact.ood)


def make_predictor(
    kind: str, path: str | Path = DEFAULT_ESTIMATOR, samples: int = 500, window: int = 15
) -> EnsemblePredictor | BaselinePredictor | RlsPredictor:
    """The predictor of estimator ``kind`` (one of ``KINDS``); ``path`` is read for ``mlp`` only.

    Raises
    ------
    ValueError
        Unknown kind (the message lists ``KINDS``).
    ebrake_estimator.artifact.ArtifactError
        ``mlp`` with a missing, unreadable or incompatible artifact.
    """
    if kind == "mlp":
        return load_predictor(path, samples=samples, window=window)
    if kind == "baseline":
        return BaselinePredictor(window=window, samples=samples)
    if kind == "rls":
        return RlsPredictor(window=window, samples=samples)
    raise ValueError(f"estimator kind must be one of {KINDS}, got {kind!r}")


class EstimatorPipeline:
    """Both wheels' reconstruction, windows and MC-dropout estimates.

    Parameters
    ----------
    predictor : EnsemblePredictor, McDropoutPredictor, BaselinePredictor or RlsPredictor
        The trained model's predictor (shared by the wheels), or a baseline.
    wheel : WheelDynamics
        Wheel radius, inertia and load model for the reconstruction (an AircraftParams).
    settings : EstimatorSettings, optional
        Decimation, window, S, status thresholds; default ``EstimatorSettings()``.
    reconstruction : ReconstructionConfig, optional
        Filter and validity rules of the reconstruction; default ``ReconstructionConfig()``.
    evidence : PeakEvidenceParams, optional
        Horizon and decision rule of the tire evidence on lambda*; default ``PeakEvidenceParams()``.
    """

    def __init__(
        self,
        predictor: EnsemblePredictor | McDropoutPredictor | BaselinePredictor | RlsPredictor,
        wheel: WheelDynamics,
        settings: EstimatorSettings | None = None,
        reconstruction: ReconstructionConfig | None = None,
        evidence: PeakEvidenceParams | None = None,
    ) -> None:
        settings = settings if settings is not None else EstimatorSettings()
        if predictor.inputs != 2 * settings.window:
            raise ValueError(f"predictor takes {predictor.inputs} inputs but the window gives {2 * settings.window}")
        if predictor.config.samples != settings.samples:
            raise ValueError(
                f"predictor runs S = {predictor.config.samples} passes, settings ask for {settings.samples}"
            )
        self.predictor = predictor
        self.settings = settings
        self._wheel = wheel
        self._reconstruction = reconstruction if reconstruction is not None else ReconstructionConfig()
        self._evidence_params = evidence if evidence is not None else PeakEvidenceParams()
        self.reset(0)

    def reset(self, seed: int) -> None:
        """New run: empty windows, fresh filters, MC-dropout masks reseeded with ``seed`` (>= 0)."""
        self.predictor.reseed(seed)
        self._reconstructors = [WheelReconstructor(self._wheel, self._reconstruction) for _ in range(WHEELS)]
        self._windows = [SlipWindow(self.settings.window) for _ in range(WHEELS)]
        self._newest = [-math.inf] * WHEELS
        self._evidence = [PeakEvidence(self._evidence_params) for _ in range(WHEELS)]
        self._trackers = self.predictor.trackers(WHEELS) if isinstance(self.predictor, RlsPredictor) else None

    def update(self, measurement: Measurement) -> list[SlipEstimate]:
        """Take the measurement of one step; return the two wheels' estimates on a tick, else an empty list."""
        m = measurement
        for i in range(WHEELS):
            pair = self._reconstructors[i].update(m.speed, m.wheel_rates[i], m.torques[i], m.time)
            if self._windows[i].push(pair):
                self._newest[i] = m.time
                self._evidence[i].push(m.time, *pair)
                if self._trackers is not None:
                    self._trackers[i].update(*pair)
        if m.step % self.settings.decimation:
            return []
        return [self._estimate(i, m) for i in range(WHEELS)]

    def latest_pair(self, wheel: int) -> tuple[float, float]:
        """Newest (slip, friction) pair of ``wheel`` in its window, (NaN, NaN) while it is empty."""
        return self._windows[wheel].newest()

    def window_pairs(self, wheel: int) -> np.ndarray:
        """The pairs in the window of ``wheel``, interleaved, oldest first: the input of its next estimate."""
        return self._windows[wheel].array()

    def window_fill(self, wheel: int) -> int:
        """Valid pairs in the window of ``wheel``."""
        return self._windows[wheel].fill

    def rejected(self, wheel: int) -> int:
        """Measurements of ``wheel`` whose pair was rejected since the last reset (NaN, inf, low speed, ...)."""
        return self._windows[wheel].rejected

    def _estimate(self, i: int, m: Measurement) -> SlipEstimate:
        s = self.settings
        window = self._windows[i]
        stamp = self._newest[i] if math.isfinite(self._newest[i]) else m.time
        if window.fill and m.time - self._newest[i] > s.stale_time:
            self._evidence[i].clear()
            return SlipEstimate(m.step, stamp, i, math.nan, math.nan, math.nan, STATUS_STALE)
        if not window.full:
            return SlipEstimate(m.step, stamp, i, math.nan, math.nan, math.nan, STATUS_WARMING_UP)
        ood = 0.0
        if self._trackers is None:
            est = self.predictor.predict(window.array())
            mean, sigma, degraded, ood = est.mean, est.sigma, False, est.ood_score
        else:
            fit = self._trackers[i].estimate()
            mean, sigma, degraded = fit.optimal_slip, fit.sigma, fit.status == STATUS_DEGRADED
        flagged = bool(ood >= OOD_FLAG)
        if not (math.isfinite(mean) and math.isfinite(sigma) and 0.0 < mean < 1.0):
            return SlipEstimate(m.step, stamp, i, mean, sigma, math.nan, STATUS_INVALID, ood, flagged)
        nu = sigma / mean
        status = STATUS_DEGRADED if degraded or nu > s.degraded_threshold else STATUS_OK
        tire = self._evidence[i].update(m.time, mean)
        return SlipEstimate(
            m.step, stamp, i, mean, sigma, nu, status, ood, flagged, tire.low, tire.high, tire.contradicted
        )
