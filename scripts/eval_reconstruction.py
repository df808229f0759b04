#!/usr/bin/env python3
"""Reconstruction error of the (slip, friction) pairs in braked landings, against the simulator's ground truth.

Each landing is an in-process closed loop (``run_closed_loop``) under the ``oracle``
set-point policy (the controller regulates the slip at the true lambda*, so the error
measured is the reconstruction's, not the estimator's), with sensor noise on. The
measured signals go through ``reconstruct_batch`` with the default
``ReconstructionConfig`` (matched low-pass) and, for comparison, with
``filter_signals=False`` (derivative only); every valid pair is compared with the true
slip and friction of both wheels:

- at the same instant, and
- against the truth delayed by the filter's lag, 2 tau (20 samples at the default tau =
  10 ms and 1 kHz): the low-pass L(s) = 1 / (tau s + 1)^2 delays a ramp by 2 tau, and
  the matched pair is the (slip, friction) of the low-passed motion.

It also reports the delay (0 to 3 lags) that minimizes each RMSE, which checks the
stated lag, and the fraction of samples rejected, by reason. Prints a table and writes
``metrics.json`` and ``dsw_mu.png`` (reconstructed against true friction on DSW, seed 0,
left wheel) into ``--out``.

Example::

    python scripts/eval_reconstruction.py --out out/eval_reconstruction --seeds 0 1 2
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # reports are files; no display is needed or assumed
import matplotlib.pyplot as plt
import numpy as np

from ebrake_bringup.closed_loop import run_closed_loop
from ebrake_common.aircraft import AircraftParams, load_aircraft
from ebrake_controller.parameters import load_controller_config
from ebrake_estimator.reconstruction import (
    ReconstructionBatch,
    ReconstructionConfig,
    Rejection,
    reconstruct_batch,
)
from ebrake_sim.landing import LandingConfig, LandingResult

SCENARIOS = ("Dry", "Wet", "Snow", "DSW")
"""The three reference roads and the paper's first multi-transition scenario (Dry -> Snow -> Wet)."""
MODES = {"matched": ReconstructionConfig(), "derivative_only": ReconstructionConfig(filter_signals=False)}
"""The reconstruction as the estimator runs it (default) and without the matched low-pass of v, w, T_b."""
MAX_DELAY_LAGS = 3
"""The delay search spans 0 to this many lags."""


def lag_samples(config: ReconstructionConfig, dt: float) -> int:
    """The matched low-pass's lag 2 tau, in samples of ``dt`` seconds (rounded)."""
    return round(2.0 * config.time_constant / dt)


@dataclass(frozen=True)
class ErrorSums:
    """Sums of squared errors over valid pairs, both wheels, for truth delays 0..D samples (poolable over landings).

    Attributes
    ----------
    valid : np.ndarray
        (D + 1,) number of valid pairs whose delayed truth exists.
    slip, mu : np.ndarray
        (D + 1,) sums of squared slip and friction errors, 1.
    """

    valid: np.ndarray
    slip: np.ndarray
    mu: np.ndarray

    def __add__(self, other: ErrorSums) -> ErrorSums:
        return ErrorSums(self.valid + other.valid, self.slip + other.slip, self.mu + other.mu)

    def rmse(self, delay: int) -> tuple[float, float]:
        """RMSE of slip and of friction against the truth delayed by ``delay`` samples."""
        n = self.valid[delay]
        return float(math.sqrt(self.slip[delay] / n)), float(math.sqrt(self.mu[delay] / n))

    def best_delay(self) -> tuple[int, int]:
        """Delays (samples) that minimize the slip and the friction RMSE."""
        n = self.valid
        return int(np.argmin(self.slip / n)), int(np.argmin(self.mu / n))


def error_sums(landing: LandingResult, batch: ReconstructionBatch, max_delay: int) -> ErrorSums:
    """Squared errors of the valid pairs against the truth delayed by 0..``max_delay`` samples.

    Pair k is compared with truth k - d; pairs with k < d have no delayed truth and are left out.
    """
    valid = np.zeros(max_delay + 1)
    slip = np.zeros(max_delay + 1)
    mu = np.zeros(max_delay + 1)
    for d in range(max_delay + 1):
        ok = batch.valid[d:]
        valid[d] = ok.sum()
        slip[d] = np.sum((batch.slip[d:][ok] - landing.slip[: len(landing) - d][ok]) ** 2)
        mu[d] = np.sum((batch.mu[d:][ok] - landing.friction[: len(landing) - d][ok]) ** 2)
    return ErrorSums(valid, slip, mu)


@dataclass(frozen=True)
class LandingEvaluation:
    """One braked landing and its reconstruction.

    Attributes
    ----------
    landing : LandingResult
        The plant's record (truth and measurements).
    batch : ReconstructionBatch
        Pairs and rejection reasons, per sample and wheel.
    config : ReconstructionConfig
        The rules applied.
    """

    landing: LandingResult
    batch: ReconstructionBatch
    config: ReconstructionConfig

    @property
    def lag(self) -> int:
        """The filter's lag 2 tau, samples."""
        return lag_samples(self.config, self.landing.dt)

    def sums(self) -> ErrorSums:
        """Squared errors for truth delays 0..MAX_DELAY_LAGS lags."""
        return error_sums(self.landing, self.batch, MAX_DELAY_LAGS * self.lag)

    def rejected(self) -> dict[str, int]:
        """Wheel-samples rejected, by reason name (both wheels)."""
        return {r.name.lower(): int(np.sum(self.batch.reason == r.value)) for r in Rejection}

    def max_abs_error(self) -> tuple[float, float]:
        """Largest |slip error| and |friction error| at the same instant over the valid pairs."""
        v = self.batch.valid
        slip = np.abs(self.batch.slip[v] - self.landing.slip[v])
        mu = np.abs(self.batch.mu[v] - self.landing.friction[v])
        return (float(slip.max()), float(mu.max())) if v.any() else (math.nan, math.nan)


def braked_landing(
    scenario: str,
    seed: int,
    sensor_noise: bool = True,
    max_time: float = 120.0,
    aircraft: AircraftParams | None = None,
) -> LandingResult:
    """A closed-loop landing under the ``oracle`` policy (slip regulated at the true lambda*)."""
    aircraft = aircraft if aircraft is not None else load_aircraft()
    controller = load_controller_config(policy="oracle")
    config = LandingConfig(sensor_noise=sensor_noise, max_time=max_time)
    return run_closed_loop(scenario, controller, None, aircraft, config, seed).landing


def evaluate_landing(
    landing: LandingResult,
    config: ReconstructionConfig = MODES["matched"],
    aircraft: AircraftParams | None = None,
) -> LandingEvaluation:
    """Reconstruct the pairs of a landing from its measured signals (what the estimator sees).

    Parameters
    ----------
    landing : LandingResult
        A recorded landing (measured speed, wheel rates and torques, and the truth).
    config : ReconstructionConfig
        Filter and validity rules; default ``ReconstructionConfig()``, as the estimator runs it.
    aircraft : AircraftParams, optional
        Wheel radius, inertia and load model; default the simulator's P180.
    """
    aircraft = aircraft if aircraft is not None else load_aircraft()
    batch = reconstruct_batch(
        landing.time, landing.measured_speed, landing.measured_wheel_rate, landing.measured_torque, aircraft, config
    )
    return LandingEvaluation(landing, batch, config)


@dataclass
class ScenarioSummary:
    """Pooled figures of one scenario and reconstruction mode over its seeds."""

    scenario: str
    mode: str
    lag: int
    dt: float
    samples: int = 0
    sums: ErrorSums | None = None
    rejected: dict[str, int] = field(default_factory=dict)
    max_abs_slip: float = 0.0
    max_abs_mu: float = 0.0

    def add(self, evaluation: LandingEvaluation) -> None:
        """Pool one landing's evaluation."""
        sums = evaluation.sums()
        self.sums = sums if self.sums is None else self.sums + sums
        self.samples += evaluation.batch.reason.size
        for name, count in evaluation.rejected().items():
            self.rejected[name] = self.rejected.get(name, 0) + count
        slip, mu = evaluation.max_abs_error()
        self.max_abs_slip, self.max_abs_mu = max(self.max_abs_slip, slip), max(self.max_abs_mu, mu)

    def as_dict(self) -> dict[str, object]:
        """The figures of the table and the JSON."""
        same = self.sums.rmse(0)
        delayed = self.sums.rmse(self.lag)
        best = self.sums.best_delay()
        return {
            "scenario": self.scenario,
            "mode": self.mode,
            "wheel_samples": self.samples,
            "valid_fraction": float(self.sums.valid[0] / self.samples),
            "rmse_slip": same[0],
            "rmse_mu": same[1],
            "lag_samples": self.lag,
            "lag_s": self.lag * self.dt,
            "rmse_slip_delayed": delayed[0],
            "rmse_mu_delayed": delayed[1],
            "best_delay_slip_samples": best[0],
            "best_delay_mu_samples": best[1],
            "max_abs_slip_error": self.max_abs_slip,
            "max_abs_mu_error": self.max_abs_mu,
            "rejected_fraction": {k: v / self.samples for k, v in self.rejected.items() if v},
        }


def plot_dsw(evaluation: LandingEvaluation, path: Path) -> None:
    """Reconstructed against true friction over time (left wheel), with a zoom on the dry -> snow transition."""
    landing, batch = evaluation.landing, evaluation.batch
    t = landing.time
    fig, (full, zoom) = plt.subplots(2, 1, figsize=(9, 7))
    for ax in (full, zoom):
        ax.plot(t, landing.friction[:, 0], color="k", lw=1.0, label="true mu")
        ax.plot(t, batch.mu[:, 0], color="C0", lw=0.8, label="reconstructed mu (matched low-pass)")
        lag = evaluation.lag * landing.dt
        ax.plot(t + lag, landing.friction[:, 0], color="C1", lw=0.8, ls="--", label=f"true mu delayed {lag * 1e3:g} ms")
        ax.set_ylabel("friction mu")
    changes = np.flatnonzero(landing.surface[1:, 0] != landing.surface[:-1, 0]) + 1
    for k in changes:
        full.axvline(t[k], color="0.6", ls=":", lw=0.8)
    if changes.size:
        centre = t[changes[0]]
        zoom.set_xlim(centre - 0.15, centre + 0.35)
        zoom.set_title(f"zoom: {landing.surface[changes[0] - 1, 0]} -> {landing.surface[changes[0], 0]}")
    full.set_title(f"{landing.scenario}, seed {landing.seed}, left wheel, sensor noise on")
    full.legend(loc="upper right", fontsize=8)
    zoom.set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def format_table(rows: list[dict[str, object]]) -> str:
    """Markdown table of the pooled figures."""
    lines = [
        "| scenario | mode | valid | RMSE lambda | RMSE mu | RMSE lambda, truth -2 tau | RMSE mu, truth -2 tau"
        " | best delay lambda / mu [samples] | rejected |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        rejected = ", ".join(f"{k} {v:.4f}" for k, v in r["rejected_fraction"].items())
        lines.append(
            f"| {r['scenario']} | {r['mode']} | {r['valid_fraction']:.4f} | {r['rmse_slip']:.2e} | {r['rmse_mu']:.2e} |"
            f" {r['rmse_slip_delayed']:.2e} | {r['rmse_mu_delayed']:.2e} |"
            f" {r['best_delay_slip_samples']} / {r['best_delay_mu_samples']} | {rejected} |"
        )
    return "\n".join(lines)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("out/eval_reconstruction"), help="output folder")
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), help="scenario names")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2], help="sensor-noise seeds")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    started = time.monotonic()
    aircraft = load_aircraft()
    summaries: dict[tuple[str, str], ScenarioSummary] = {}
    dsw: LandingEvaluation | None = None
    for scenario in args.scenarios:
        for seed in args.seeds:
            landing = braked_landing(scenario, seed, aircraft=aircraft)
            for mode, config in MODES.items():
                evaluation = evaluate_landing(landing, config, aircraft)
                key = (scenario, mode)
                if key not in summaries:
                    summaries[key] = ScenarioSummary(scenario, mode, evaluation.lag, landing.dt)
                summaries[key].add(evaluation)
                if scenario.upper() == "DSW" and mode == "matched" and dsw is None:
                    dsw = evaluation
    rows = [s.as_dict() for s in summaries.values()]
    args.out.mkdir(parents=True, exist_ok=True)
    if dsw is not None:
        plot_dsw(dsw, args.out / "dsw_mu.png")
    command = "python scripts/eval_reconstruction.py " + " ".join(argv if argv is not None else sys.argv[1:])
    report = {
        "command": command.strip(),
        "policy": "oracle",
        "sensor_noise": True,
        "seeds": args.seeds,
        "reconstruction": {mode: asdict(config) for mode, config in MODES.items()},
        "results": rows,
        "wall_time_s": round(time.monotonic() - started, 1),
    }
    (args.out / "metrics.json").write_text(json.dumps(report, indent=2) + "\n")
    print(format_table(rows))
    print(f"wall time {report['wall_time_s']} s; {args.out / 'metrics.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
