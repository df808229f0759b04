#!/usr/bin/env python3
"""Latency of one window through a runtime artifact's predictor (MC passes, calibration and OOD score).

    .venv/bin/python scripts/bench_ensemble.py [--estimator src/ebrake_estimator/models/slip_estimator.npz]

Prints min/p50/p90/p99 of the wall time per ``predict`` call, S = 500 passes in total, on one
thread; run it next to ``bench_estimator.py`` (the paper's configuration) on the same machine.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from ebrake_estimator.artifact_error import ArtifactError
from ebrake_estimator.estimator_artifact import DEFAULT_ESTIMATOR
from ebrake_estimator.pipeline import load_predictor


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--estimator", type=Path, default=DEFAULT_ESTIMATOR, help="runtime artifact (.npz)")
    parser.add_argument("--calls", type=int, default=5000, help="timed calls")
    parser.add_argument("--samples", type=int, default=500, help="total MC passes S")
    args = parser.parse_args(argv)
    if args.calls < 100:
        parser.error(f"--calls must be >= 100, got {args.calls}")
    try:
        predictor = load_predictor(args.estimator, samples=args.samples)
    except ArtifactError as exc:
        parser.error(str(exc))
    rng = np.random.default_rng(0)
    slip = rng.uniform(0.01, 0.3, (args.calls, 15))
    x = np.empty((args.calls, 30))
    x[:, 0::2], x[:, 1::2] = slip, 0.8 * (1.0 - np.exp(-30.0 * slip)) - 0.3 * slip
    for row in x[:50]:
        predictor.predict(row)
    times = np.empty(args.calls)
    for i, row in enumerate(x):
        start = time.perf_counter()
        predictor.predict(row)
        times[i] = time.perf_counter() - start
    us = np.percentile(times * 1e6, [0, 50, 90, 99])
    members = getattr(predictor, "members", 1)
    print(f"{args.estimator.name}: {members} member(s), S = {args.samples}, {args.calls} calls, per window [us]: "
          f"min {us[0]:.1f}, p50 {us[1]:.1f}, p90 {us[2]:.1f}, p99 {us[3]:.1f}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
