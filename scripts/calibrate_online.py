#!/usr/bin/env python3
"""Online calibration of sigma: refit a runtime artifact's calibration on the windows the running estimator forms.

The offline calibration is fitted on windows drawn from noise-free-plus-noise curves. Online the
estimator sees pairs reconstructed from the wheel dynamics (filtered derivatives, lag in fast
transients), and its errors are larger than sigma says: in the paper's open-loop experiment the
committed artifact covers 62-82 % instead of 95 %. This script

1. runs rolls in process with :class:`~ebrake_estimator.pipeline.EstimatorPipeline`, the code the
   estimator node runs (the graph equals the in-process loop to the last digit, tested), and keeps
   every formed estimate (OK or DEGRADED) with its MC variance, window slip and the true lambda*:
   the paper's open-loop sinusoid (``ebrake_sim.sinusoid_brake``) and closed-loop landings under
   the ``mlp`` policy;
2. fits the same calibration form (maximum likelihood of ``mc_scale`` and ``sigma_obs``, then
   split-conformal scales per window-slip band, ``ebrake_estimator.calibration``) on the
   calibration rolls: in-family roads Dry and Snow, seeds 100-104;
3. evaluates both calibrations on rolls it never fitted on: Wet (the paper's experiment; a road of
   the training family, but not of this fit), seeds 0-4, and off-family roads (standard-table
   roads and unseen friction laws), open and closed loop;
4. writes the artifact with the online calibration (same networks, same OOD model).

Closed-loop rolls run with the committed calibration (its sigma decides DEGRADED, which the
policies read), so both calibrations are scored on the same windows.

Writes into ``--out`` (new or empty): ``slip_estimator_online.npz``, ``metrics.json``,
``report.md`` and ``coverage.png``.

Example::

    python scripts/calibrate_online.py --out out/online_calibration
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

import numpy as np

from ebrake_common.aircraft import load_aircraft
from ebrake_estimator.artifact_error import ArtifactError
from ebrake_estimator.calibration import SLIP_BAND_EDGES, Calibration, conformal_bands, fit_max_likelihood
from ebrake_estimator.ensemble import EnsemblePredictor
from ebrake_estimator.estimate import STATUS_DEGRADED, STATUS_OK, STATUS_STALE, STATUS_WARMING_UP
from ebrake_estimator.estimator_artifact import (
    DEFAULT_ESTIMATOR,
    EstimatorArtifact,
    load_estimator_artifact,
    save_estimator_artifact,
)
from ebrake_estimator.mc_dropout import McEstimate
from ebrake_estimator.metrics import LOW_SLIP, coverage, gaussian_nll, rmse
from ebrake_estimator.pipeline import EstimatorPipeline, EstimatorSettings
from ebrake_sim.landing import LandingConfig, simulate_landing
from ebrake_sim.runway import road_scenario
from ebrake_sim.sinusoid_brake import SinusoidBrake

CALIBRATION_ROADS = ("Dry", "Snow")
CALIBRATION_SEEDS = (100, 101, 102, 103, 104)
EVALUATION_SEEDS = (0, 1, 2, 3, 4)
IN_FAMILY_ROADS = ("Wet",)
OFF_FAMILY_ROADS = ("concrete_dry", "cobblestone_wet", "mf_dry", "kiencke_wet")
"""Single-surface runways of surfaces the estimator was not trained on (ebrake_sim.runway surfaces)."""
OPEN_LOOP_MAX_TIME = 120.0
MIN_BAND_WINDOWS = 200
"""Fewest calibration windows per slip band (the 0.95 quantile needs 19; 200 keeps its error near 1.5 %)."""


class RecordingPredictor(EnsemblePredictor):
    """The ensemble predictor, keeping each window's :class:`McEstimate` (MC variance, window slip) as it runs."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.records: list[McEstimate] = []

    def predict(self, window) -> McEstimate:
        estimate = super().predict(window)
        self.records.append(estimate)
        return estimate


class RecordingPipeline(EstimatorPipeline):
    """The estimator pipeline over a :class:`RecordingPredictor`, keeping each formed estimate with its record.

    ``ticks`` holds (step, wheel, mean, MC variance, window slip, OOD score) per OK or DEGRADED estimate.
    """

    predictor: RecordingPredictor

    def reset(self, seed: int) -> None:
        super().reset(seed)
        self.ticks: list[tuple[int, int, float, float, float, float]] = []

    def update(self, measurement):
        estimates = super().update(measurement)
        for e in estimates:
            if e.status in (STATUS_STALE, STATUS_WARMING_UP):
                continue  # no window went through the predictor
            record = self.predictor.records.pop(0)
            if e.status in (STATUS_OK, STATUS_DEGRADED):
                self.ticks.append((e.step, e.wheel, e.optimal_slip, record.mc_variance, record.window_slip,
                                   e.ood_score))  # fmt: skip
        return estimates


@dataclass
class Windows:
    """Formed estimates of some rolls: the online mean, MC variance, window slip, OOD score and true lambda*."""

    mean: list[float]
    mc_variance: list[float]
    slip: list[float]
    ood: list[float]
    truth: list[float]

    @classmethod
    def empty(cls) -> Windows:
        return cls(*([] for _ in fields(cls)))

    def extend(self, other: Windows) -> None:
        for f in fields(self):
            getattr(self, f.name).extend(getattr(other, f.name))

    def arrays(self) -> dict[str, np.ndarray]:
        return {f.name: np.asarray(getattr(self, f.name)) for f in fields(self)}


def roll_windows(
    artifact: EstimatorArtifact, road: str, seed: int, loop: str, max_time: float = OPEN_LOOP_MAX_TIME
) -> Windows:
    """One roll (``open``: the sinusoid; ``closed``: an mlp landing) and its formed estimates.

    ``max_time`` (s) ends an open-loop roll early (closed-loop landings run to their end).
    """
    from ebrake_bringup.closed_loop import run_closed_loop
    from ebrake_controller.parameters import load_controller_config

    predictor = RecordingPredictor(artifact.members, artifact.calibration, samples=500, ood=artifact.ood)
    pipeline = RecordingPipeline(predictor, load_aircraft(), EstimatorSettings())
    scenario = road_scenario(road)
    if loop == "open":
        brake = SinusoidBrake()
        pipeline.reset(seed)

        def law(m):
            pipeline.update(m)
            torque = brake.torque(m.time)
            return (torque, torque)

        landing = simulate_landing(scenario, None, law, LandingConfig(max_time=max_time), seed=seed)
    else:
        landing = run_closed_loop(scenario, load_controller_config(policy="mlp"), pipeline, seed=seed).landing
    out = Windows.empty()
    for step, wheel, mean, mc_variance, slip, ood in pipeline.ticks:
        out.mean.append(mean)
        out.mc_variance.append(mc_variance)
        out.slip.append(slip)
        out.ood.append(ood)
        out.truth.append(float(landing.optimal_slip[step, wheel]))
    return out


def populated_edges(slip: np.ndarray, edges: tuple[float, ...], minimum: int) -> tuple[float, ...]:
    """``edges`` less those whose removal merges a band of fewer than ``minimum`` windows into its neighbour.

    Online the estimator forms no window above slip 0.3 (a wheel that deep in slip locks, and its
    pairs go stale) and few below 0.01, so the offline bands need merging at the ends.
    """
    kept = list(edges)
    while kept:
        counts = np.bincount(np.searchsorted(kept, slip, side="right"), minlength=len(kept) + 1)
        sparse = int(np.argmin(counts))
        if counts[sparse] >= minimum:
            break
        # Merge with the neighbour: the edge below it, or above it for the lowest band.
        del kept[sparse - 1 if sparse > 0 else 0]
    return tuple(kept)


FIGURES = ("rmse", "bias", "coverage_95", "coverage_68", "mean_sigma", "nll", "flagged")


def _band_figures(mean: np.ndarray, sigma: np.ndarray, truth: np.ndarray, ood: np.ndarray) -> dict[str, float]:
    """The ``FIGURES`` of some (at least one) estimates: slip units, coverages and flagged share as fractions."""
    return {
        "rmse": rmse(mean, truth),
        "bias": float(np.mean(mean - truth)),
        "coverage_95": coverage(mean, sigma, truth, 0.95),
        "coverage_68": coverage(mean, sigma, truth, 0.68),
        "mean_sigma": float(np.mean(sigma)),
        "nll": gaussian_nll(mean, sigma, truth),
        "flagged": float(np.mean(ood >= 1.0)),
    }


def _scores(calibration: Calibration, w: dict[str, np.ndarray]) -> dict[str, object]:
    sigma = calibration.std(w["mc_variance"], w["slip"])
    out: dict[str, object] = {}
    for band, sel in (("all", np.ones(w["mean"].size, bool)), ("low", w["slip"] < LOW_SLIP),
                      ("high", w["slip"] >= LOW_SLIP)):  # fmt: skip
        m, s, t, ood = w["mean"][sel], sigma[sel], w["truth"][sel], w["ood"][sel]
        # A band without windows has no figures (null in metrics.json, "-" in the report).
        out[band] = {"n": int(sel.sum()), **(_band_figures(m, s, t, ood) if sel.any() else dict.fromkeys(FIGURES))}
    return out


def _fmt(v: object, digits: int = 4) -> str:
    return "-" if v is None else f"{v:.{digits}f}" if isinstance(v, float) else str(v)


def _report(metrics: dict, out: Path, command: str) -> None:
    lines = ["# Online calibration of sigma", "", f"Command: `{command}`", ""]
    cal = metrics["online_calibration"]
    lines += [f"Fitted on {metrics['fit_windows']} formed estimates of {', '.join(CALIBRATION_ROADS)} "
              f"(seeds {CALIBRATION_SEEDS[0]}-{CALIBRATION_SEEDS[-1]}, open and closed loop): "
              f"mc_scale {cal['mc_scale']:.4g}, sigma_obs {cal['sigma_obs']:.3g} (std "
              f"{np.sqrt(cal['sigma_obs']):.4f}), band scales {', '.join(f'{b:.3g}' for b in cal['band_scales'])} "
              f"at window-slip edges {', '.join(map(str, cal['slip_edges']))}.", ""]  # fmt: skip
    lines += ["Evaluated on rolls never fitted on (seeds "
              f"{EVALUATION_SEEDS[0]}-{EVALUATION_SEEDS[-1]}). Window slip below / at or above {LOW_SLIP}.", "",
              "| set | loop | band | n | RMSE | bias | committed 95 % / 68 % cov | online 95 % / 68 % cov "
              "| committed / online mean sigma | flagged |",
              "|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for key, entry in metrics["evaluation"].items():
        road, loop = key.split("/")
        for band in ("low", "high"):
            a, b = entry["committed"][band], entry["online"][band]
            lines.append(
                f"| {road} | {loop} | {band} | {a['n']} | {_fmt(a['rmse'])} | {_fmt(a['bias'])} | "
                f"{_fmt(a['coverage_95'], 3)} / {_fmt(a['coverage_68'], 3)} | "
                f"{_fmt(b['coverage_95'], 3)} / {_fmt(b['coverage_68'], 3)} | "
                f"{_fmt(a['mean_sigma'])} / {_fmt(b['mean_sigma'])} | {_fmt(a['flagged'], 3)} |"
            )
    lines += ["", "Figure: `coverage.png` (95 % coverage per set and band, committed against online).", ""]
    (out / "report.md").write_text("\n".join(lines))


def _plot(metrics: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(metrics["evaluation"])
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True)
    for ax, band in zip(axes, ("low", "high"), strict=True):
        x = np.arange(len(keys))
        for offset, which in ((-0.2, "committed"), (0.2, "online")):
            values = [metrics["evaluation"][k][which][band]["coverage_95"] for k in keys]
            ax.bar(x + offset, [np.nan if v is None else v for v in values], width=0.4, label=which)
        ax.axhspan(0.90, 0.98, color="green", alpha=0.12, label="target [0.90, 0.98]")
        ax.set_xticks(x, keys, rotation=35, ha="right", fontsize=8)
        ax.set_title(f"window slip {'<' if band == 'low' else '>='} {LOW_SLIP}")
        ax.set_ylim(0, 1.02)
    axes[0].set_ylabel("95 % interval coverage")
    axes[1].legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8)
    fig.suptitle("Estimator sigma online: committed calibration against the online one (held-out rolls)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True, help="output folder (new or empty)")
    parser.add_argument("--estimator", type=Path, default=DEFAULT_ESTIMATOR, help="runtime artifact (.npz)")
    args = parser.parse_args(argv)
    if args.out.exists() and any(args.out.iterdir()):
        parser.error(f"--out {args.out} is not empty: choose a new folder (earlier results are never replaced)")
    try:
        artifact = load_estimator_artifact(args.estimator)
    except ArtifactError as exc:
        parser.error(str(exc))
    started = time.monotonic()
    fit = Windows.empty()
    for road in CALIBRATION_ROADS:
        for seed in CALIBRATION_SEEDS:
            for loop in ("open", "closed"):
                fit.extend(roll_windows(artifact, road, seed, loop))
    w = fit.arrays()
    ml = fit_max_likelihood(w["mean"], w["mc_variance"], w["truth"])
    edges = populated_edges(w["slip"], SLIP_BAND_EDGES, MIN_BAND_WINDOWS)
    online = conformal_bands(ml, w["mean"], w["mc_variance"], w["truth"], w["slip"], edges)
    online = replace(online, method=f"{online.method}+online")
    print(f"fitted on {w['mean'].size} windows in {time.monotonic() - started:.0f} s: {online}", flush=True)
    evaluation = {}
    for road in (*IN_FAMILY_ROADS, *OFF_FAMILY_ROADS):
        for loop in ("open", "closed"):
            held = Windows.empty()
            for seed in EVALUATION_SEEDS:
                held.extend(roll_windows(artifact, road, seed, loop))
            h = held.arrays()
            evaluation[f"{road}/{loop}"] = {"committed": _scores(artifact.calibration, h), "online": _scores(online, h)}
            print(f"{road}/{loop}: {json.dumps(evaluation[f'{road}/{loop}']['online']['all'])}", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    metrics = {
        "estimator": str(args.estimator),
        "committed_calibration": asdict(artifact.calibration),
        "online_calibration": asdict(online),
        "fit_windows": int(w["mean"].size),
        "fit_scores": {"committed": _scores(artifact.calibration, w), "online": _scores(online, w)},
        "evaluation": evaluation,
        "wall_s": round(time.monotonic() - started, 1),
    }
    from ebrake_estimator.dataset import DatasetConfig

    save_estimator_artifact(
        args.out / "slip_estimator_online.npz",
        artifact.members,
        online,
        artifact.ood,
        artifact.method,
        DatasetConfig(**artifact.dataset),
        {**artifact.training, "online_calibration": {"roads": CALIBRATION_ROADS, "seeds": CALIBRATION_SEEDS,
                                                     "loops": ["open", "closed"], "script": "calibrate_online.py"}},
        {**artifact.metrics, "online": evaluation},
    )  # fmt: skip
    (args.out / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=False))
    _report(metrics, args.out, "python scripts/calibrate_online.py " + " ".join(argv or sys.argv[1:]))
    _plot(metrics, args.out / "coverage.png")
    print(f"wrote {args.out}/report.md", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
