#!/usr/bin/env python3
"""Generate the dataset, train the optimal-slip MLP, calibrate its uncertainty and write the artifact.

Reproduces the committed artifact (src/ebrake_estimator/models/slip_mlp.pt) with the defaults (three
networks, dropout 0.2, 0.1 and 0.05, the one best on the validation curves kept; 5 min on one core):

    .venv/bin/python scripts/train_estimator.py --dataset braking --training adam

and the paper's recipe on the paper's dataset (10 min on one core) with:

    .venv/bin/python scripts/train_estimator.py --dataset paper --training paper --dropout 0.2 --output out/paper.pt

Prints the generation time, the training time and the validation/test figures;
the same figures are stored in the artifact's ``metrics``.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch

from ebrake_estimator.artifact import DEFAULT_ARTIFACT, save_artifact
from ebrake_estimator.calibration import (
    conformal_bands,
    conformal_rescale,
    fit_max_likelihood,
    mc_dropout,
    residual_sigma,
)
from ebrake_estimator.dataset import DATASET_CONFIGS, build_split
from ebrake_estimator.metrics import summarize
from ebrake_estimator.model import MlpConfig
from ebrake_estimator.training import TRAINING_CONFIGS, train

DROPOUT_CANDIDATES = (0.2, 0.1, 0.05)
"""Dropout rates tried by default: the paper's 0.2 and two lower ones, selected on the validation curves."""


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", choices=sorted(DATASET_CONFIGS), default="braking", help="dataset configuration")
    parser.add_argument("--training", choices=sorted(TRAINING_CONFIGS), default="adam", help="training recipe")
    parser.add_argument("--epochs", type=int, help="override the recipe's epochs (the artifact records it)")
    parser.add_argument("--seed", type=int, help="override the training seed")
    parser.add_argument("--lam-star-min", type=float, help="override the dataset's smallest optimal slip")
    parser.add_argument("--lam-star-max", type=float, help="override the dataset's largest optimal slip")
    parser.add_argument(
        "--dropout",
        type=float,
        nargs="+",
        default=list(DROPOUT_CANDIDATES),
        help="dropout p of the hidden layers; with several, one network each and the one with the lowest "
        "validation RMSE of the MC-dropout mean is kept (the paper selects p by cross-validation)",
    )
    parser.add_argument("--hidden", type=int, default=MlpConfig.hidden, help="units per hidden layer")
    parser.add_argument("--sort-pairs", action="store_true", help="the network takes each window sorted by slip")
    parser.add_argument("--output", type=Path, default=DEFAULT_ARTIFACT, help="artifact path")
    parser.add_argument("--samples", type=int, default=500, help="MC-dropout passes S for calibration and metrics")
    parser.add_argument("--eval-stride", type=int, default=10, help="use every k-th validation/test window for MC")
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads (the machine is shared)")
    parser.add_argument("--no-progress", action="store_true", help="no tqdm bar")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)

    data_config = DATASET_CONFIGS[args.dataset]
    for field in ("lam_star_min", "lam_star_max"):
        if getattr(args, field) is not None:
            data_config = replace(data_config, **{field: getattr(args, field)})
    train_config = TRAINING_CONFIGS[args.training]
    if args.epochs is not None:
        train_config = replace(train_config, epochs=args.epochs)
    if args.seed is not None:
        train_config = replace(train_config, seed=args.seed)
    mlp_configs = [
        MlpConfig(window=data_config.window, hidden=args.hidden, dropout=p, sort_pairs=args.sort_pairs)
        for p in args.dropout
    ]

    start = time.perf_counter()
    splits = {split: build_split(data_config, split) for split in ("train", "val", "test")}
    generation_s = time.perf_counter() - start
    sizes = {split: len(ws) for split, ws in splits.items()}
    print(f"dataset {data_config.name}: {sizes} windows generated in {generation_s:.2f} s")

    val, test = splits["val"].every(args.eval_stride), splits["test"].every(args.eval_stride)
    candidates = []
    for mlp_config in mlp_configs:
        result = train(mlp_config, train_config, splits["train"], val, not args.no_progress)
        val_mean, val_var = mc_dropout(result.model, val.x, samples=args.samples, seed=1)
        val_rmse = float(np.sqrt(np.mean((val_mean - val.target) ** 2)))
        final = result.history[-1]
        print(
            f"training {train_config.name}, dropout {mlp_config.dropout}: {result.seconds:.1f} s, final loss "
            f"{final['train_loss']:.4f}, val RMSE {final['val_rmse']:.5f} (dropout off), "
            f"{val_rmse:.5f} (MC-dropout mean, S = {args.samples})"
        )
        candidates.append((val_rmse, mlp_config, result, val_mean, val_var))
    val_rmse, mlp_config, result, val_mean, val_var = min(candidates, key=lambda c: c[0])
    if len(candidates) > 1:
        print(f"selected dropout {mlp_config.dropout} (lowest validation RMSE of the MC-dropout mean)")
    selection = [{"dropout": c[1].dropout, "val_rmse_mc": c[0], "training_seconds": c[2].seconds} for c in candidates]

    uncalibrated = residual_sigma(val_mean, val_var, val.target)
    likelihood = fit_max_likelihood(val_mean, val_var, val.target)
    marginal = conformal_rescale(likelihood, val_mean, val_var, val.target, level=0.95)
    calibrated = conformal_bands(marginal, val_mean, val_var, val.target, val.slip, level=0.95)
    calibrations = {
        "uncalibrated": uncalibrated,
        "max_likelihood": likelihood,
        "conformal": marginal,
        "calibrated": calibrated,
    }
    test_mean, test_var = mc_dropout(result.model, test.x, samples=args.samples, seed=2)
    metrics = {
        "generation_seconds": generation_s,
        "training_seconds": result.seconds,
        "dropout_selection": selection,
        "mc_samples": args.samples,
        "eval_stride": args.eval_stride,
        "calibrations": {name: asdict(c) for name, c in calibrations.items()},
        "val": {
            name: summarize(val_mean, val.target, val.slip, c.std(val_var, val.slip))
            for name, c in calibrations.items()
        },
        "test": {
            name: summarize(test_mean, test.target, test.slip, c.std(test_var, test.slip))
            for name, c in calibrations.items()
        },
    }
    training = {**asdict(train_config), "seconds": result.seconds, "history": result.history}
    path = save_artifact(
        args.output,
        result.model,
        calibrated,
        uncalibrated,
        training=training,
        dataset=asdict(data_config),
        dataset_hash=data_config.settings_hash(),
        metrics=metrics,
    )
    for name, c in calibrations.items():
        t = metrics["test"][name]["all"]
        print(
            f"{name:>15}: Sigma {c.sigma_obs:.3e}, MC scale {c.mc_scale:.3f}; test RMSE {t['rmse']:.5f}, "
            f"NLL {t['nll']:.3f}, 95% coverage {t['coverage']:.3f}"
        )
    print(json.dumps(metrics["test"]["calibrated"], indent=1))
    print(f"wrote {path} ({path.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
