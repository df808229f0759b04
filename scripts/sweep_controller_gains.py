#!/usr/bin/env python3
"""Sweep the sliding mode gains and the observer filter with the oracle set point, in-process.

    .venv/bin/python scripts/sweep_controller_gains.py                       # the grid of docs/controller.md
    .venv/bin/python scripts/sweep_controller_gains.py --grid 20:0.1:0.002 40:0.1:0.002

Each grid point is ``k:phi:tau[:ki]`` (reaching gain 1/s, boundary layer, observer time
constant s, conditional-integrator gain 1/s, default 0). With the oracle set point the
figures isolate the slip loop from the estimator: total stopping distance, slip scatter
about lambda* in steady braking on the fixed roads, and the time a wheel spends locked
after the high-to-low transitions.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ebrake_bringup.closed_loop import run_closed_loop
from ebrake_bringup.metrics import compute_metrics
from ebrake_controller.interfaces import MODE_REGULATING
from ebrake_controller.parameters import load_controller_config

SCENARIOS = ("Dry", "Snow", "DWD", "DSW", "WDS", "SD")
GRID = (
    "5:0.02:0.002",
    "10:0.05:0.002",
    "20:0.1:0.002",
    "40:0.2:0.002",
    "100:0.1:0.002",
    "20:0.1:0.001",
    "20:0.1:0.005",
    "20:0.1:0.01",
    "20:0.1:0.002:5",
    "20:0.1:0.002:20",
)
"""Default grid: the bandwidth k / phi at 250, 200 and 1000 1/s, the observer lag, the integrator."""


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grid", nargs="+", default=list(GRID), help="points k:phi:tau[:ki]")
    parser.add_argument("--seed", type=int, default=0, help="sensor-noise seed")
    args = parser.parse_args(argv)
    print(f"oracle set point, seed {args.seed}; steady = after 1 s, both wheels regulating")
    print("| k (1/s) | phi | k/phi (1/s) | tau_obs (ms) | k_i (1/s) | total distance (m) | slip std Dry |"
          " slip std Snow | locked DWD, DSW, WDS (ms) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    for point in args.grid:
        k, phi, tau, ki = ([float(x) for x in point.split(":")] + [0.0])[:4]
        config = load_controller_config(
            policy="oracle",
            sliding_mode__reaching_gain=k,
            sliding_mode__boundary_layer=phi,
            sliding_mode__integral_gain=ki,
            observer_time_constant=tau,
        )
        total, scatter, locked = 0.0, {}, {}
        for scenario in SCENARIOS:
            result = run_closed_loop(scenario, config, seed=args.seed)
            metrics = compute_metrics(result)
            total += metrics.stopping_distance
            rows = (result.landing.time >= 1.0) & (result.mode == MODE_REGULATING).all(axis=1)
            scatter[scenario] = float(np.std(result.landing.slip[rows] - result.landing.optimal_slip[rows]))
            locked[scenario] = metrics.locked_time * 1e3
        print(f"| {k:g} | {phi:g} | {k / phi:g} | {tau * 1e3:g} | {ki:g} | {total:.1f} | {scatter['Dry']:.4f} | "
              f"{scatter['Snow']:.4f} | {locked['DWD']:.0f}, {locked['DSW']:.0f}, {locked['WDS']:.0f} |",
              flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
