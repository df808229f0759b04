#!/usr/bin/env python3
"""Cost of one controller step per policy: Controller.command on the measurements of a real landing.

Records the measurements and estimates of one in-process landing (``--scenario``, ``mlp``), then replays the same
stream through a fresh ``Controller`` of each policy and times every ``command`` call (wall clock,
``time.perf_counter_ns``). Prints p50, p99 and max per policy, in microseconds; nothing is asserted (timings belong
in benchmarks, not tests). Run it on a quiet machine and compare policies within one run only.

Example::

    python scripts/bench_controller.py --scenario OffSplit --policies mlp probe uncertainty_aware
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from ebrake_controller.setpoint import POLICIES

REPEATS = 3
"""Replays of the stream per policy; the figures pool all of them."""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="OffSplit", help="scenario name or YAML path")
    parser.add_argument("--policies", nargs="+", default=["mlp", "probe"], choices=POLICIES)
    args = parser.parse_args(argv)

    from ebrake_common.actuator import load_actuator
    from ebrake_common.aircraft import load_aircraft
    from ebrake_controller.controller import Controller
    from ebrake_controller.parameters import load_controller_config
    from ebrake_estimator.pipeline import EstimatorPipeline, load_predictor
    from ebrake_sim.plant import LandingConfig, Plant
    from ebrake_sim.runway import load_scenario

    aircraft, actuator = load_aircraft(), load_actuator()
    plant = Plant(load_scenario(args.scenario), aircraft, LandingConfig(actuator=actuator))
    plant.reset(0)
    pipeline = EstimatorPipeline(load_predictor(), aircraft)
    pipeline.reset(0)
    driver = Controller(load_controller_config(policy="mlp"), aircraft, actuator)
    stream = []
    while not plant.finished:
        m = plant.measure()
        estimates = pipeline.update(m)
        truth = plant.truth().optimal_slip
        stream.append((m, estimates, truth))
        plant.step(driver.command(m, estimates).torque)
    print(f"{args.scenario}: {len(stream)} steps recorded (mlp drove the plant); {REPEATS} replays per policy")
    for policy in args.policies:
        took = []
        for _ in range(REPEATS):
            controller = Controller(load_controller_config(policy=policy), aircraft, actuator)
            for m, estimates, truth in stream:
                start = time.perf_counter_ns()
                controller.command(m, estimates, truth)
                took.append(time.perf_counter_ns() - start)
        us = np.array(took) / 1e3
        p50, p99 = np.percentile(us, [50, 99])
        print(f"{policy:18s} p50 {p50:6.1f} us  p99 {p99:6.1f} us  max {us.max():8.1f} us  ({len(us)} calls)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
