"""Campaign specs: expansion, content keys, parameters by name, bad input named before anything runs, the store."""

from __future__ import annotations

import math
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml

from ebrake_bringup.campaign.landing import run_landing
from ebrake_bringup.campaign.parameters import resolve
from ebrake_bringup.campaign.registry import TABLE_I, scenario_groups
from ebrake_bringup.campaign.spec import SpecError, default_context, load_spec, parse_spec
from ebrake_bringup.campaign.store import ResultStore
from ebrake_bringup.closed_loop import run_closed_loop
from ebrake_common.aircraft import load_aircraft
from ebrake_controller.parameters import load_controller_config
from ebrake_estimator.estimator_artifact import DEFAULT_ESTIMATOR as DEFAULT_ARTIFACT
from ebrake_sim.plant import LandingConfig
from ebrake_sim.sensors import load_sensors

SPECS = Path(__file__).resolve().parents[1] / "scripts" / "campaigns"
CONTEXT = default_context(DEFAULT_ARTIFACT)


def _spec(**fields) -> dict:
    doc = {"scenarios": ["Dry"], "policies": ["oracle"], "seeds": [0]}
    doc.update(fields)
    return doc


def _parse(doc: dict, base: Path = SPECS):
    return parse_spec(doc, base, CONTEXT)


def test_checked_in_specs_expand_to_their_stated_sizes():
    assert len(load_spec(SPECS / "tiny.yaml", CONTEXT).landings) == 2 * 2 * 2 * 2
    serial = load_spec(SPECS / "table_i_serial.yaml", CONTEXT)
    assert len(serial.landings) == 15 * 4 * 3
    assert [x.scenario for x in serial.landings[::12]] == list(TABLE_I)
    fleet = load_spec(SPECS / "fleet_10k.yaml", CONTEXT)
    assert len(fleet.landings) == 10_000
    assert len({x.key for x in fleet.landings}) == 10_000


def test_draws_are_reproducible_in_range_and_follow_their_seed():
    draws = {"count": 50, "seed": 3, "parameters": {"mass": {"uniform": [4000.0, 4500.0]},
                                                    "sensor_noise_scale": {"choice": [0.5, 2.0]}}}  # fmt: skip
    a = _parse(_spec(draws=draws))
    b = _parse(_spec(draws=draws))
    assert [x.params for x in a.landings] == [x.params for x in b.landings]
    masses = [x.param_dict["aircraft.mass"] for x in a.landings]
    assert all(4000.0 <= m <= 4500.0 for m in masses) and len(set(masses)) == 50
    assert {x.param_dict["sensors.noise_scale"] for x in a.landings} == {0.5, 2.0}
    other = _parse(_spec(draws={**draws, "seed": 4}))
    assert [x.param_dict["aircraft.mass"] for x in other.landings] != masses


def test_key_is_a_function_of_the_landing_inputs_not_of_the_spec_around_it():
    whole = _parse(_spec(scenarios=["Dry", "Wet"], policies=["oracle", "fixed@0.1"], seeds=[0, 1]))
    alone = _parse(_spec(scenarios=["Wet"], policies=["fixed@0.10"], seeds=[1]))
    assert alone.landings[0].key in {x.key for x in whole.landings}
    assert len({x.key for x in whole.landings}) == 8
    # A different input, a different key: the model artifact is an input.
    changed = parse_spec(_spec(scenarios=["Wet"], policies=["fixed@0.10"], seeds=[1]), SPECS,
                         {**CONTEXT, "model_sha256": "0" * 64})  # fmt: skip
    assert changed.landings[0].key != alone.landings[0].key


def test_groups_and_user_files(tmp_path):
    runway = tmp_path / "runways" / "icy.yaml"
    runway.parent.mkdir()
    runway.write_text(yaml.safe_dump({"name": "Icy", "surfaces": {"ice": {"b1": 0.05, "b2": 306.39, "b3": 0.0}},
                                      "segments": [{"start": 0.0, "surface": "dry"},
                                                   {"start": 30.0, "surface": "ice"}]}))  # fmt: skip
    campaign = _parse(_spec(scenarios=["table_i", "runways/icy.yaml"]), base=tmp_path)
    assert [x.scenario for x in campaign.landings] == [*TABLE_I, "Icy"]
    assert campaign.landings[-1].scenario_source == str(runway)
    groups = scenario_groups()
    assert set(groups["shipped"]) >= set(TABLE_I)
    assert _parse(_spec(scenarios=["off_family"])).landings[0].scenario_source in groups["off_family"]


@pytest.mark.parametrize(
    ("fields", "named"),
    [
        ({"scenarios": ["Dry", "Slush"]}, "scenarios[1]: unknown scenario 'Slush'"),
        ({"scenarios": ["missing/file.yaml"]}, "scenarios[0]"),
        ({"policies": ["oracle", "bang_bang"]}, "policies[1]: unknown policy 'bang_bang'"),
        ({"policies": [{"fixed": [1.5]}]}, "SetpointParams.fixed_setpoint"),
        ({"seeds": [0, -1]}, "seeds[1]"),
        ({"grid": {"aircraft.wingspan": [1.0]}}, "grid.aircraft.wingspan: unknown parameter 'aircraft.wingspan'"),
        ({"grid": {"mass": [4000.0, -10.0]}}, "AircraftParams.mass must be a finite number > 0 kg, got -10.0"),
        ({"constants": {"controller.sliding_mode.reaching_gain": -1.0}}, "controller.sliding_mode.reaching_gain"),
        ({"constants": {"sensor_noise_scale": -1.0}}, "sensors.noise_scale must be a finite number >= 0"),
        ({"constants": {"touchdown_speed": 2.0}}, "LandingConfig.touchdown_speed"),
        ({"grid": {"actuator": ["no_such_preset"]}}, "unknown actuator preset 'no_such_preset'"),
        ({"draws": {"count": 2, "parameters": {"mass": {"gauss": [1, 2]}}}}, "draws.parameters.aircraft.mass"),
        ({"draws": {"count": 0, "parameters": {"mass": {"uniform": [1, 2]}}}}, "draws.count"),
        ({"graph": {"count": 5}}, "graph.count"),
        ({"landings": 3}, "unknown key(s) ['landings']"),
    ],
)
def test_bad_spec_fails_naming_the_field(fields, named):
    with pytest.raises(SpecError) as info:
        _parse(_spec(**fields))
    assert named in str(info.value)


def test_spec_file_is_read_with_safe_yaml(tmp_path):
    path = tmp_path / "evil.yaml"
    path.write_text("scenarios: !!python/object/apply:os.system ['echo pwned']\npolicies: [oracle]\nseeds: [0]\n")
    with pytest.raises(SpecError, match="not valid YAML"):
        load_spec(path, CONTEXT)


def test_parameters_by_name_reach_the_configs():
    base_sensors = load_sensors()
    r = resolve({"mass": 4000, "sensor_noise_scale": 2.0, "actuator.time_constant": 0.005,
                 "controller.sliding_mode.reaching_gain": 30, "landing.stop_speed": 6.0}, "fixed", 0.11)  # fmt: skip
    assert r.aircraft.mass == 4000.0 and isinstance(r.aircraft.mass, float)
    assert r.aircraft.wheel_radius == load_aircraft().wheel_radius
    assert r.landing.sensors.speed_noise == 2.0 * base_sensors.speed_noise
    assert r.landing.sensors.torque_noise == 2.0 * base_sensors.torque_noise
    assert r.landing.actuator.time_constant == 0.005 and r.landing.stop_speed == 6.0
    assert r.controller_config.gains.reaching_gain == 30.0
    assert r.controller_config.setpoint.fixed_setpoint == 0.11
    assert r.controller_config == load_controller_config(policy="fixed", fixed_setpoint=0.11,
                                                         sliding_mode__reaching_gain=30.0)  # fmt: skip
    assert resolve({}, "oracle").landing == LandingConfig()


def test_actuator_presets_come_from_the_registry_and_the_scenario(tmp_path):
    from ebrake_sim.actuator_presets import ACTUATOR_PRESETS

    for name, preset in ACTUATOR_PRESETS.items():
        assert resolve({"actuator": name}, "oracle").landing.actuator == preset.params
    runway = tmp_path / "fast.yaml"
    runway.write_text(yaml.safe_dump({"name": "F", "actuator": "fast", "segments": [{"start": 0.0, "surface": "dry"}]}))
    campaign = _parse(_spec(scenarios=[str(runway)], grid={"actuator.rate_limit": [50000.0]}), base=tmp_path)
    landing = campaign.landings[0]
    assert landing.scenario_actuator == "fast"
    resolved = resolve(landing.param_dict, "oracle", None, landing.scenario_actuator)
    fast = ACTUATOR_PRESETS["fast"].params
    assert resolved.landing.actuator == type(fast)(fast.time_constant, 50000.0, fast.max_torque)


def test_a_row_is_the_landing_run_alone(tmp_path):
    """The task's row equals a direct run of the closed loop with the same inputs (same process)."""
    campaign = _parse(_spec(constants={"touchdown_speed": 20.0, "mass": 4500.0}, policies=["mlp"], seeds=[4]))
    landing = campaign.landings[0]
    context = {**CONTEXT, "model": str(DEFAULT_ARTIFACT), "code_commit": "test"}
    row = run_landing(landing, "in_process", campaign.parameter_names, context, str(tmp_path))
    assert row["status"] == "ok", row["error"]
    from ebrake_estimator.pipeline import EstimatorPipeline, load_predictor

    aircraft = load_aircraft()
    aircraft = type(aircraft)(**{**aircraft.__dict__, "mass": 4500.0})
    direct = run_closed_loop("Dry", load_controller_config(policy="mlp"), EstimatorPipeline(load_predictor(), aircraft),
                             aircraft=aircraft, landing_config=LandingConfig(touchdown_speed=20.0), seed=4)  # fmt: skip
    assert row["stopping_distance"] == direct.landing.stopping_distance
    assert row["steps"] == len(direct.landing) and row["param.aircraft.mass"] == 4500.0


def test_a_landing_that_raises_is_a_failed_row(tmp_path):
    runway = tmp_path / "r.yaml"
    runway.write_text(yaml.safe_dump({"name": "R", "segments": [{"start": 0.0, "surface": "wet"}]}))
    campaign = _parse(_spec(scenarios=[str(runway)]), base=tmp_path)
    runway.write_text(yaml.safe_dump({"name": "R", "segments": [{"start": 0.0, "surface": "snow"}]}))
    context = {**CONTEXT, "model": str(DEFAULT_ARTIFACT), "code_commit": "test"}
    row = run_landing(campaign.landings[0], "in_process", (), context, str(tmp_path))
    assert row["status"] == "failed" and "changed since the campaign was expanded" in row["error"]
    assert math.isnan(row["stopping_distance"])


def test_store_keeps_every_written_row_once_and_prefers_ok(tmp_path):
    store = ResultStore(tmp_path)
    rows = [{"key": f"k{i}", "runner": "in_process", "status": "ok", "x": 0.1 * i, "n": None} for i in range(5)]
    store.write_part(rows[:3])
    store.write_part([{**rows[3], "status": "failed", "x": math.nan}])
    store.write_part([rows[3], rows[4], rows[0]])  # a retried landing and a duplicate
    assert not list(tmp_path.rglob("*.tmp"))
    assert store.finished(include_failed=False) == {(f"k{i}", "in_process") for i in range(5)}
    merged = store.merge()
    assert [r["key"] for r in merged] == [f"k{i}" for i in range(5)]
    assert [r["x"] for r in merged] == [r["x"] for r in rows] and merged[3]["status"] == "ok"
    assert pq.read_table(tmp_path / "results.parquet").column("x").to_pylist() == [r["x"] for r in rows]
    csv_rows = (tmp_path / "results.csv").read_text().splitlines()
    assert csv_rows[0] == "key,runner,status,x,n"
    assert [float(line.split(",")[3]) for line in csv_rows[1:]] == [r["x"] for r in rows]
    assert len(store.part_files()) == 3
