#!/usr/bin/env python3
"""RLS delta-method sigma against the spread of its lambda* over noise seeds (docs/estimator.md, RLS).

    . scripts/bootstrap.sh && python scripts/check_rls_sigma.py [--seeds 40]

A curve inside the regressor's span (no model bias), a 2 Hz slip sweep over [0, 0.5] at 1 kHz for
3 s, Gaussian friction noise; prints, per noise level, the standard deviation of the final lambda*
over the seeds and the mean reported sigma.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from ebrake_estimator.baseline import regressor
from ebrake_estimator.rls import RlsTracker

THETA = np.array([0.3, -0.4, -0.5, 0.6, -0.35])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=40, help="noise seeds per level, >= 2")
    args = parser.parse_args(argv)
    if args.seeds < 2:
        parser.error(f"--seeds must be an integer >= 2, got {args.seeds}")
    t = np.arange(0.0, 3.0, 1e-3)
    slip = 0.25 - 0.25 * np.cos(2.0 * math.pi * 2.0 * t)
    clean = regressor(slip) @ THETA
    for noise in (0.005, 0.02):
        stars, sigmas = [], []
        for seed in range(args.seeds):
            mu = clean + np.random.default_rng(seed).normal(0.0, noise, slip.size)
            rls = RlsTracker()
            for lam, f in zip(slip.tolist(), mu.tolist(), strict=True):
                rls.update(lam, f)
            est = rls.estimate()
            stars.append(est.optimal_slip)
            sigmas.append(est.sigma)
        spread = float(np.std(stars, ddof=1))
        print(f"noise {noise}: lambda* std over {args.seeds} seeds {spread:.3g}, mean sigma {np.mean(sigmas):.3g}"
              f" (ratio {np.mean(sigmas) / spread:.2f})")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
