#!/usr/bin/env python3
"""How much of the friction curve a closed-loop window sees: the slip range spanned by its pairs.

Runs mlp landings in process (the estimator node's pipeline) on single-surface runways and prints,
per runway, the median and 90th percentile of max - min slip over the 15 pairs of every formed
estimate (OK or DEGRADED). A window spanning a tiny range is one point of the curve: its lambda*
can only come from the training family's map of that point (docs/estimator.md, "Online calibration").

    python scripts/window_span.py --roads Wet cobblestone_wet mf_dry --seed 0
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ebrake_common.aircraft import load_aircraft
from ebrake_estimator.estimate import STATUS_DEGRADED, STATUS_OK
from ebrake_estimator.pipeline import EstimatorPipeline, load_predictor
from ebrake_sim.runway import road_scenario


class SpanRecorder(EstimatorPipeline):
    """The estimator pipeline, keeping the slip span of the window of every formed estimate."""

    spans: list[float]

    def reset(self, seed: int) -> None:
        super().reset(seed)
        self.spans = []

    def update(self, measurement):
        estimates = super().update(measurement)
        for e in estimates:
            if e.status in (STATUS_OK, STATUS_DEGRADED):
                self.spans.append(float(np.ptp(self.window_pairs(e.wheel)[0::2])))
        return estimates


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--roads", nargs="+", default=["Wet", "cobblestone_wet", "mf_dry"],
                        help="scenario names or surface names (one surface under both wheels)")  # fmt: skip
    parser.add_argument("--seed", type=int, default=0, help="sensor-noise and mask seed, >= 0")
    args = parser.parse_args(argv)
    if args.seed < 0:
        parser.error(f"--seed must be >= 0, got {args.seed}")
    try:
        scenarios = [road_scenario(road) for road in args.roads]  # a bad name fails here, before any landing
    except ValueError as exc:
        parser.error(str(exc))
    from ebrake_bringup.closed_loop import run_closed_loop
    from ebrake_controller.parameters import load_controller_config

    for road, scenario in zip(args.roads, scenarios, strict=True):
        pipeline = SpanRecorder(load_predictor(), load_aircraft())
        run_closed_loop(scenario, load_controller_config(policy="mlp"), pipeline, seed=args.seed)
        s = np.array(pipeline.spans)
        print(f"{road}: window slip span median {np.median(s):.4f}, p90 {np.quantile(s, 0.9):.4f} ({s.size} windows)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
