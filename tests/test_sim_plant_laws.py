"""The plant with any friction law: an inlined law equals the same law called, closed forms on other laws."""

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
from ebrake_sim.plant_rhs import RhsConstants, compile_rhs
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


@pytest.mark.parametrize("scenario", ["DSW", "split_mu_dry_wet", "OffSplit"])
@pytest.mark.parametrize("noise", [True, False])
def test_inlined_burckhardt_equals_the_called_law_bit_for_bit(scenario, noise):
    """Burckhardt written into the generated integrator (OffSplit: beside a called magic formula) and called."""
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


@pytest.mark.parametrize("inline", [True, False])
def test_generated_evaluation_is_each_wheels_law_times_the_load(inline):
    """One point of a mixed pair (Burckhardt left, magic formula right): F_x = mu(lambda) F_z per wheel, bit for bit."""
    left, right = LAWS["cobblestone_wet"], LAWS["mf_dry"]
    a = AIRCRAFT
    constants = RhsConstants(wheel_radius=a.wheel_radius, static_load=a.load_share * a.mass * a.gravity,
                             lift_load=a.load_share * a.lift_coefficient, drag_coefficient=a.drag_coefficient,
                             time_constant=0.02, rate_limit=4.0e4, stiffness_gain=1e-3, max_substeps=100)  # fmt: skip
    rhs = compile_rhs((left, right), constants, inline, track_angles=False)
    assert ("mu_l(" in rhs.source) == (not inline) and "mu_r(" in rhs.source and rhs.step_symmetric is None
    v, wl, wr = 40.0, 0.9 * 40.0 / a.wheel_radius, 1.05 * 40.0 / a.wheel_radius  # slips 0.1 and -0.05
    fl, fr, vv, fz, sl, sr, ml, mr, _ = rhs.evaluate(v, wl, wr)
    assert vv == v * v and fz == constants.static_load - constants.lift_load * vv
    assert fz == pytest.approx(a.normal_load(v), rel=1e-15)  # eq. (3), factored differently
    assert sl == 1.0 - wl * (a.wheel_radius / v) and sr == 1.0 - wr * (a.wheel_radius / v)
    assert (ml, mr) == (left.scalar_functions()[0](sl), right.scalar_functions()[0](sr))
    assert (fl, fr) == (ml * fz, mr * fz) and mr < 0.0  # odd extension at negative slip
