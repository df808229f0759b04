"""The command is finite and within [0, min(pilot demand, max torque)] whatever the inputs (randomized, NaN, inf)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ebrake_common.actuator import load_actuator
from ebrake_common.aircraft import load_aircraft
from ebrake_controller.controller import Controller
from ebrake_controller.interfaces import MODE_NAMES, Measurement, SlipEstimate
from ebrake_controller.parameters import load_controller_config
from ebrake_controller.setpoint import POLICIES

AIRCRAFT = load_aircraft()
ACTUATOR = load_actuator()
SPECIALS = (math.nan, math.inf, -math.inf, 0.0, -0.0, 1e-300, -1e-300, 1e300, -1e300, 5e-324)


def value(rng: np.random.Generator, typical: float) -> float:
    """Mostly plausible, sometimes garbage: a special float, a sign flip, or a wild magnitude."""
    pick = rng.random()
    if pick < 0.15:
        return float(rng.choice(SPECIALS))
    if pick < 0.25:
        return float(typical * 10.0 ** rng.uniform(-8, 8) * rng.choice((-1.0, 1.0)))
    return float(typical * rng.uniform(0.0, 1.5))


def estimate(rng: np.random.Generator, step: int, time: float) -> SlipEstimate:
    return SlipEstimate(
        step=int(rng.integers(-5, step + 5)),
        time=value(rng, time) if rng.random() < 0.3 else time - rng.uniform(0.0, 0.1),
        wheel=int(rng.choice((0, 1, 0, 1, 2, -1))),
        optimal_slip=value(rng, 0.15),
        sigma=value(rng, 0.02),
        normalized_sigma=value(rng, 0.2),
        status=int(rng.integers(0, 6)),
        ood_score=value(rng, 1.0),
        out_of_distribution=bool(rng.random() < 0.5),
    )


@pytest.mark.parametrize("policy", POLICIES)
def test_random_inputs_never_break_the_bounds(policy):
    rng = np.random.default_rng(sum(map(ord, policy)))
    for _ in range(60):
        pilot = float(rng.choice((0.0, 500.0, 3000.0, 8000.0, 20000.0)))
        config = load_controller_config(
            policy=policy, pilot__torque=pilot, pilot__ramp_time=float(rng.uniform(0, 0.05))
        )
        controller = Controller(config, AIRCRAFT, ACTUATOR)
        time = 0.0
        for step in range(60):
            time += float(rng.choice((1e-3, 1e-3, 1e-3, 0.0, -1e-3, 0.03)))
            stamp = value(rng, time) if rng.random() < 0.05 else time
            speed = value(rng, 50.0)
            m = Measurement(
                step,
                stamp,
                speed,
                (value(rng, 200.0), value(rng, 200.0)),
                (value(rng, 5000.0), value(rng, 5000.0)),
            )
            estimates = [estimate(rng, step, time) for _ in range(int(rng.integers(0, 3)))]
            truth = None if rng.random() < 0.2 else (value(rng, 0.15), value(rng, 0.15))
            now = None if rng.random() < 0.8 else value(rng, time)
            out = controller.command(m, estimates, truth, now)
            demand = config.pilot.demand(stamp if now is None else now)
            cap = min(demand, ACTUATOR.max_torque)
            for torque in out.torque:
                assert math.isfinite(torque)
                assert 0.0 <= torque <= cap
            assert out.pilot_demand == demand
            assert all(mode in MODE_NAMES for mode in out.mode)
            assert isinstance(out.status, str) and out.status
