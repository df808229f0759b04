"""The plant with any friction law: the Burckhardt fast path equals the RHS written once, closed forms on other laws."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ebrake_common.aircraft import load_aircraft
from ebrake_common.friction import TABLE_ROADS
from ebrake_sim.kiencke import KIENCKE_ROADS
from ebrake_sim.landing import LandingConfig, Plant, simulate_landing
from ebrake_sim.laws import ConstantTorque, SlipPI
from ebrake_sim.magic_formula import MAGIC_FORMULA_ROADS
from ebrake_sim.runway import Scenario, Segment

AIRCRAFT = load_aircraft()
LAWS = {**TABLE_ROADS, **MAGIC_FORMULA_ROADS, **KIENCKE_ROADS}


def _uniform(name: str) -> Scenario:
    return Scenario(name, (Segment(0.0, (name, name)),), {name: LAWS[name]})


def _rows(plant: Plant, law) -> np.ndarray:
    rows = []
    while not plant.finished:
        m = plant.measure()
        rows.append(plant.log_row())
        plant.step(law(m))
    rows.append(plant.log_row())
    return np.array(rows, dtype=float)


def _pi() -> SlipPI:
    return SlipPI(target_slip=0.1, wheel_radius=AIRCRAFT.wheel_radius, kp=2.0e4, ki=2.0e5, max_torque=8000.0)


@pytest.mark.parametrize("scenario", ["DSW", "split_mu_dry_wet"])
@pytest.mark.parametrize("noise", [True, False])
def test_burckhardt_fast_path_equals_the_rhs_written_once_bit_for_bit(scenario, noise):
    config = LandingConfig(sensor_noise=noise, max_time=3.0)
    for make in (_pi, lambda: ConstantTorque(3000.0)):
        fast = _rows(Plant(scenario, AIRCRAFT, config), make())
        generic = _rows(Plant(scenario, AIRCRAFT, config, fast_path=False), make())
        np.testing.assert_array_equal(fast, generic)


@pytest.mark.parametrize("name", ["mf_dry", "mf_snow", "kiencke_wet", "cobblestone_wet"])
def test_locked_wheels_without_aerodynamics_stop_at_the_closed_form(name):
    """F_x = mu(1) Q_g M g per wheel, a = 2 mu(1) Q_g g, on any law."""
    aircraft = dataclasses.replace(AIRCRAFT, drag_coefficient=0.0, lift_coefficient=0.0)
    config = LandingConfig(sensor_noise=False, initial_slip=1.0, initial_torque=8000.0, stop_speed=0.5)
    r = simulate_landing(_uniform(name), aircraft, ConstantTorque(8000.0), config)
    a = 2.0 * LAWS[name].mu(1.0) * aircraft.load_share * aircraft.gravity
    v0, vs = aircraft.touchdown_speed, config.stop_speed
    assert r.reason == "stopped" and np.all(r.slip == 1.0)
    assert r.stopping_time == pytest.approx((v0 - vs) / a, rel=1e-12)
    assert r.stopping_distance == pytest.approx((v0**2 - vs**2) / (2.0 * a), rel=1e-12)


def test_mixed_law_runway_truth_follows_each_wheels_law():
    scenario = Scenario(
        "mixed",
        (Segment(0.0, ("mf_dry", "kiencke_dry")), Segment(60.0, ("cobblestone_wet", "mf_wet"))),
        {name: LAWS[name] for name in ("mf_dry", "kiencke_dry", "cobblestone_wet", "mf_wet")},
    )
    r = simulate_landing(scenario, AIRCRAFT, _pi(), LandingConfig(sensor_noise=False))
    assert r.reason == "stopped"
    mu = np.array([[LAWS[s].mu(lam) for s, lam in zip(row, lams, strict=True)]
                   for row, lams in zip(r.surface, r.slip, strict=True)])  # fmt: skip
    np.testing.assert_allclose(r.friction, mu, rtol=1e-12, atol=1e-15)
    stars = np.vectorize(lambda s: LAWS[s].optimal_slip)(r.surface)
    np.testing.assert_array_equal(r.optimal_slip, stars)
    assert set(r.surface[-1]) == {"cobblestone_wet", "mf_wet"}
    assert np.all(np.isfinite(r.speed)) and np.all(np.diff(r.position) > 0.0)
