#!/usr/bin/env python3
"""Build the runtime estimator artifacts (.npz) from trained member networks: calibration, OOD model, choice.

    .venv/bin/python scripts/build_estimator.py --members out/cube/member{0,1,2,3,4}.pt

From the same members it builds two candidates, both calibrated on the validation curves only:

- ``mc_dropout``: the first member alone, MC dropout with S = 500 (the paper's method);
- ``ensemble``: all K members, S / K passes each (a deep ensemble of MC-dropout nets).

Each gets the calibration chain of ``train_estimator.py`` (maximum likelihood, conformal, slip
bands) and the OOD model (friction envelope of the training curves; for the ensemble also the
member disagreement, scaled to its ``--spread-quantile`` on validation per slip band). The one with
the lower validation NLL is written to ``--output`` (the committed ``slip_estimator.npz``), the
MC-dropout candidate always to ``--mc-output``. Test curves are not touched here.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import astuple, replace
from pathlib import Path

import numpy as np

from ebrake_estimator.artifact import ArtifactError, load_artifact
from ebrake_estimator.calibration import (
    SIGMA_FLOOR,
    SLIP_BAND_EDGES,
    Calibration,
    conformal_bands,
    conformal_rescale,
    fit_max_likelihood,
)
from ebrake_estimator.curve_family import curve_with_optimal_slip
from ebrake_estimator.dataset import DatasetConfig, build_split, curve_splits
from ebrake_estimator.ensemble import EnsemblePredictor
from ebrake_estimator.estimator_artifact import (
    DEFAULT_ESTIMATOR,
    PAPER_ESTIMATOR,
    save_estimator_artifact,
)
from ebrake_estimator.metrics import summarize
from ebrake_estimator.model import mlp_weights
from ebrake_estimator.ood import OodModel, envelope, fit_spread_scales

ENVELOPE_GRID = np.linspace(0.0, 1.0, 401)
"""Slips at which the training curves' friction band is tabulated."""
MU_TOLERANCE_NOISE = 3.0
"""Friction excess beyond the envelope that scores 1, in units of the dataset's friction noise."""
SLIP_TOLERANCE = 0.05
"""Slip beyond the largest training slip that scores 1."""
LIBRARY_CURVES = 200
"""Curves of a path family's library (8 times the 24 training curves' density)."""
FIT_B2 = tuple(float(v) for v in np.geomspace(3.0, 400.0, 16))
"""b2 values of the misfit term's Burckhardt fits (the cube spans b2 of 4-175, the table 6.5-306)."""


def calibrate(mean: np.ndarray, mc_var: np.ndarray, truth: np.ndarray, slip: np.ndarray) -> Calibration:
    """The calibration chain of the training script, fitted on validation."""
    likelihood = fit_max_likelihood(mean, mc_var, truth)
    marginal = conformal_rescale(likelihood, mean, mc_var, truth, level=0.95)
    return conformal_bands(marginal, mean, mc_var, truth, slip, level=0.95)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--members", type=Path, nargs="+", required=True, help="trained .pt member artifacts")
    parser.add_argument("--output", type=Path, default=DEFAULT_ESTIMATOR, help="the chosen method's artifact")
    parser.add_argument("--mc-output", type=Path, default=PAPER_ESTIMATOR, help="the MC-dropout candidate")
    parser.add_argument("--samples", type=int, default=500, help="total MC passes S")
    parser.add_argument("--spread-quantile", type=float, default=0.98, help="validation quantile that scores 1")
    parser.add_argument("--misfit-quantile", type=float, default=0.99, help="validation quantile that scores 1")
    parser.add_argument("--eval-stride", type=int, default=5, help="every k-th validation window")
    args = parser.parse_args(argv)
    if args.samples % len(args.members):
        parser.error(f"--samples {args.samples} must be a multiple of the {len(args.members)} members")
    for name in ("spread_quantile", "misfit_quantile"):
        if not 0.0 < getattr(args, name) < 1.0:
            parser.error(f"--{name.replace('_', '-')} must be in (0, 1), got {getattr(args, name)}")
    try:
        trained = [load_artifact(path) for path in args.members]
    except ArtifactError as exc:
        parser.error(str(exc))
    hashes = {t.dataset_hash for t in trained}
    if len(hashes) != 1:
        parser.error(f"members were trained on different datasets: {sorted(hashes)}")
    dataset = DatasetConfig(**trained[0].dataset)
    if dataset.settings_hash() != trained[0].dataset_hash:
        parser.error(f"{args.members[0]}: dataset settings do not hash to the recorded provenance")
    members = tuple(mlp_weights(t.model) for t in trained)

    start = time.perf_counter()
    val = build_split(dataset, "val").every(args.eval_stride)
    train_curves = [curve for _, curve in curve_splits(dataset)["train"]]
    grid, low, high = envelope(np.array([np.asarray(c.mu(ENVELOPE_GRID)) for c in train_curves]), ENVELOPE_GRID)
    slip_high = min(dataset.slip_max + 0.5 * dataset.span_max + 3.0 * dataset.noise_slip, 1.0)
    unit = OodModel(grid, low, high, MU_TOLERANCE_NOISE * dataset.noise_mu, slip_high, SLIP_TOLERANCE, fit_b2=FIT_B2)
    fit_scale = float(np.quantile(unit.misfit_score(val.x), args.misfit_quantile))
    base_ood = OodModel(
        grid, low, high, unit.mu_tolerance, slip_high, SLIP_TOLERANCE, fit_b2=FIT_B2, fit_scale=fit_scale
    )
    if dataset.cube is None:
        # A one-parameter family: also ask whether any curve of the family fits the window.
        stars = np.linspace(dataset.lam_star_min, dataset.lam_star_max, LIBRARY_CURVES)
        library = tuple(astuple(curve_with_optimal_slip(float(v))) for v in stars)
        unit = replace(base_ood, library=library)
        base_ood = replace(unit, library_scale=float(np.quantile(unit.library_score(val.x), args.misfit_quantile)))
    raw = Calibration(sigma_obs=SIGMA_FLOOR, mc_scale=1.0, method="raw")
    seconds = time.perf_counter() - start
    print(f"validation {len(val)} windows, envelope of {len(train_curves)} training curves ({seconds:.1f} s)")

    candidates = {}
    options = (("mc_dropout", members[:1]), ("ensemble", members)) if len(members) > 1 else (("mc_dropout", members),)
    for method, chosen in options:
        predictor = EnsemblePredictor(chosen, raw, samples=args.samples, seed=1)
        est = predictor.predict_batch(val.x)
        calibration = calibrate(est.mean, est.mc_variance, val.target, val.slip)
        ood = base_ood
        if len(chosen) > 1:
            predictor.reseed(1)
            spread = fit_spread_scales(predictor.member_means(val.x), val.slip, SLIP_BAND_EDGES, args.spread_quantile)
            ood = replace(base_ood, spread_edges=SLIP_BAND_EDGES, spread_scales=spread)
        calibrated = EnsemblePredictor(chosen, calibration, samples=args.samples, seed=1, ood=ood)
        out = calibrated.predict_batch(val.x)
        summary = summarize(out.mean, val.target, val.slip, out.sigma)
        flagged = float(np.mean(out.ood_score >= 1.0))
        candidates[method] = (chosen, calibration, ood, summary, flagged)
        a = summary["all"]
        print(
            f"{method:>10} (K = {len(chosen)}): validation RMSE {a['rmse']:.5f}, NLL {a['nll']:.3f}, "
            f"95% coverage {a['coverage']:.3f}, flagged {flagged:.3f}"
        )
    choice = min(candidates, key=lambda m: candidates[m][3]["all"]["nll"])
    print(f"chosen on validation NLL: {choice}")
    training = {
        "members": [str(p) for p in args.members],
        "member_training": [{k: v for k, v in t.training.items() if k != "history"} for t in trained],
        "samples": args.samples,
        "spread_quantile": args.spread_quantile,
        "misfit_quantile": args.misfit_quantile,
        "eval_stride": args.eval_stride,
    }
    for method, path in ((choice, args.output), ("mc_dropout", args.mc_output)):
        chosen, calibration, ood, summary, flagged = candidates[method]
        metrics = {
            "val": summary,
            "val_flagged": flagged,
            "selection": {
                m: {"val_nll": c[3]["all"]["nll"], "val_rmse": c[3]["all"]["rmse"]} for m, c in candidates.items()
            },
        }
        save_estimator_artifact(path, chosen, calibration, ood, method, dataset, training, metrics)
        print(f"wrote {path} ({method}, {path.stat().st_size} bytes)")
    print(json.dumps({m: c[3]["all"] for m, c in candidates.items()}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
