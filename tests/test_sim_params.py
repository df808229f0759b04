"""Aircraft, actuator and sensor parameters: the shipped file, eq. (3), and errors on bad input."""

from __future__ import annotations

import dataclasses
import math

import pytest
import yaml

from ebrake_common.actuator import ActuatorParams, load_actuator
from ebrake_common.aircraft import default_aircraft_file, load_aircraft
from ebrake_common.friction import ROADS
from ebrake_sim.plant import LandingConfig
from ebrake_sim.sensors import SensorParams, load_sensors


def test_default_file_is_a_p180_with_every_value_sourced():
    aircraft = load_aircraft()
    assert aircraft.mass == 4965.0 and aircraft.wheel_radius == 0.25 and aircraft.touchdown_speed == 50.0
    assert aircraft.load_share == 0.45
    doc = yaml.safe_load(default_aircraft_file().read_text())
    for section in ("aircraft", "actuator", "sensors"):
        for name, entry in doc[section].items():
            assert entry["source"] in ("public", "assumption"), f"{section}.{name}"
            assert entry["ref"] and entry["unit"], f"{section}.{name} lacks a unit or a reference"
    assert load_actuator().max_torque > aircraft.wheel_radius * ROADS["dry"].peak_friction * aircraft.normal_load(0.0)
    assert isinstance(load_sensors(), SensorParams)


def test_lift_unloads_the_wheels_and_the_load_is_never_negative():
    aircraft = load_aircraft()
    weight_share = aircraft.load_share * aircraft.mass * aircraft.gravity
    assert aircraft.normal_load(0.0) == pytest.approx(weight_share)
    v = 50.0
    assert aircraft.normal_load(v) == pytest.approx(
        weight_share - aircraft.load_share * aircraft.lift_coefficient * v * v
    )
    assert aircraft.normal_load(50.0) < aircraft.normal_load(20.0) < aircraft.normal_load(0.0)
    assert aircraft.normal_load(aircraft.lift_off_speed) == pytest.approx(0.0, abs=1e-9)
    assert aircraft.normal_load(2.0 * aircraft.lift_off_speed) == 0.0


def test_minimum_roll_distance_matches_its_closed_form():
    aircraft = load_aircraft()
    mu, vs, v0 = ROADS["dry"].peak_friction, 5.0, aircraft.touchdown_speed
    # dx = M v dv / (A + B v^2) with A = 2 mu Q_g M g, B = K_D - 2 mu Q_g K_P: a logarithm.
    a = 2.0 * mu * aircraft.load_share * aircraft.mass * aircraft.gravity
    b = aircraft.drag_coefficient - 2.0 * mu * aircraft.load_share * aircraft.lift_coefficient
    closed = aircraft.mass / (2.0 * b) * math.log((a + b * v0**2) / (a + b * vs**2))
    assert aircraft.minimum_roll_distance(mu, vs) == pytest.approx(closed, rel=1e-10)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("mass", 0.0, "AircraftParams.mass must be a finite number > 0 kg, got 0.0"),
        ("mass", -4965.0, "AircraftParams.mass must be a finite number > 0 kg, got -4965.0"),
        ("wheel_radius", 0.0, "AircraftParams.wheel_radius must be a finite number > 0 m"),
        ("wheel_radius", -0.25, "AircraftParams.wheel_radius must be a finite number > 0 m"),
        ("wheel_inertia", 0.0, "AircraftParams.wheel_inertia must be a finite number > 0 kg m^2"),
        ("wheel_inertia", math.nan, "AircraftParams.wheel_inertia must be a finite number > 0 kg m^2, got nan"),
        ("load_share", 0.6, "AircraftParams.load_share must be a finite number in (0, 0.5]"),
        ("drag_coefficient", -1.0, "AircraftParams.drag_coefficient must be a finite number >= 0"),
        ("touchdown_speed", math.inf, "AircraftParams.touchdown_speed must be a finite number > 0 m/s"),
    ],
)
def test_bad_aircraft_values_name_the_field_and_range(field, value, message):
    with pytest.raises(ValueError, match="^" + message.replace("(", r"\(").replace("[", r"\[").replace("^", r"\^")):
        dataclasses.replace(load_aircraft(), **{field: value})


def test_bad_aircraft_file_names_the_file_and_field(tmp_path):
    doc = yaml.safe_load(default_aircraft_file().read_text())
    doc["aircraft"]["mass"]["value"] = -1.0
    bad = tmp_path / "negative_mass.yaml"
    bad.write_text(yaml.safe_dump(doc))
    with pytest.raises(ValueError, match="AircraftParams.mass must be a finite number > 0 kg, got -1.0"):
        load_aircraft(bad)
    doc["aircraft"]["mass"] = 4965.0  # plain numbers are accepted too
    doc["aircraft"]["wingspan"] = 14.0
    bad.write_text(yaml.safe_dump(doc))
    with pytest.raises(ValueError, match=r"aircraft: unknown parameter\(s\) \['wingspan'\]"):
        load_aircraft(bad)
    del doc["aircraft"]["wingspan"], doc["aircraft"]["wheel_radius"]
    bad.write_text(yaml.safe_dump(doc))
    with pytest.raises(ValueError, match=r"missing parameter\(s\) \['wheel_radius'\]"):
        load_aircraft(bad)
    bad.write_text("aircraft: {mass: [1, 2\n")
    with pytest.raises(ValueError, match="is not valid YAML"):
        load_aircraft(bad)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_aircraft(tmp_path / "missing.yaml")


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: ActuatorParams(0.0, 4.0e4, 8.0e3), "ActuatorParams.time_constant must be a finite number > 0 s"),
        (lambda: ActuatorParams(0.02, -1.0, 8.0e3), "ActuatorParams.rate_limit must be a finite number > 0 N m/s"),
        (lambda: ActuatorParams(0.02, 4.0e4, math.nan), "ActuatorParams.max_torque must be a finite number > 0 N m"),
        (lambda: SensorParams(-0.1, 0.0, 0.0), "SensorParams.speed_noise must be a finite number >= 0 m/s"),
        (lambda: SensorParams(0.0, 0.0, 0.0, -4), "SensorParams.encoder_counts must be an integer >= 0"),
        (lambda: LandingConfig(rate_hz=5.0), r"LandingConfig.rate_hz must be a finite number in \[10, 100000\] Hz"),
        (lambda: LandingConfig(stop_speed=0.0), "LandingConfig.stop_speed must be a finite number >= 0.5 m/s"),
        (lambda: LandingConfig(initial_slip=1.5), r"LandingConfig.initial_slip must be a finite number in \[0, 1\]"),
        (lambda: LandingConfig(initial_torque=9.0e3), r"LandingConfig.initial_torque must be .* in \[0, 8000\] N m"),
    ],
)
def test_bad_simulation_parameters_name_the_field_and_range(make, message):
    with pytest.raises(ValueError, match=message):
        make()
