"""Actuator presets: the registry, its ranges, and every way a run selects one (scenario file, run argument)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from ebrake_bringup.closed_loop import run_closed_loop
from ebrake_common.actuator import load_actuator
from ebrake_controller.parameters import load_controller_config
from ebrake_sim.actuator_presets import ACTUATOR_PRESETS, ActuatorPreset, actuator_preset, resolve_actuator
from ebrake_sim.runway import load_scenario, scenario_dir

ROOT = Path(__file__).resolve().parent.parent


def test_slow_preset_is_the_aircraft_files_actuator():
    assert actuator_preset("slow") == load_actuator()
    assert resolve_actuator(None) == load_actuator()


def test_presets_get_faster_and_share_the_torque_limit():
    slow, medium, fast = (ACTUATOR_PRESETS[n] for n in ("slow", "medium", "fast"))
    assert slow.time_constant > medium.time_constant > fast.time_constant
    assert slow.rate_limit < medium.rate_limit < fast.rate_limit
    assert slow.max_torque == medium.max_torque == fast.max_torque == load_actuator().max_torque
    # A brake that avoids the dry-to-snow lock needs 122-255 kN m/s (issue 13): only fast has it.
    assert fast.rate_limit > 255e3 > medium.rate_limit


def test_unknown_preset_is_refused_naming_the_allowed_values():
    with pytest.raises(ValueError, match=r"unknown actuator preset 'turbo'; allowed: slow, medium, fast"):
        actuator_preset("turbo")
    with pytest.raises(ValueError, match=r"allowed: slow, medium, fast"):
        run_closed_loop("Dry", load_controller_config(policy="fixed"), actuator="turbo")


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("time_constant", 0.5, r"time_constant must be a finite number in \[0.001, 0.1\] s, got 0.5"),
        ("rate_limit", 10.0, r"rate_limit must be a finite number in \[1000, 1e\+07\] N m/s, got 10.0"),
        ("max_torque", float("nan"), r"max_torque must be a finite number in \[1000, 50000\] N m, got nan"),
    ],
)
def test_out_of_range_preset_values_are_refused_with_the_range(field, value, message):
    values = {"name": "x", "time_constant": 0.01, "rate_limit": 1e5, "max_torque": 8e3, "source": "test"}
    with pytest.raises(ValueError, match=message):
        ActuatorPreset(**{**values, field: value})


def _scenario_file(tmp_path: Path, actuator: str) -> Path:
    doc = yaml.safe_load((scenario_dir() / "dsw.yaml").read_text())
    path = tmp_path / f"dsw_{actuator}.yaml"
    path.write_text(yaml.safe_dump({**doc, "actuator": actuator}))
    return path


def test_scenario_file_field_selects_the_actuator_and_a_run_argument_overrides_it(tmp_path):
    config = load_controller_config(policy="fixed", fixed_setpoint=0.1)
    fast_file = _scenario_file(tmp_path, "fast")
    assert load_scenario(fast_file).actuator == "fast"
    from_file = run_closed_loop(str(fast_file), config, seed=1)
    by_argument = run_closed_loop("DSW", config, seed=1, actuator="fast")
    default = run_closed_loop("DSW", config, seed=1)
    overridden = run_closed_loop(str(fast_file), config, seed=1, actuator="slow")
    assert (from_file.actuator, by_argument.actuator, default.actuator, overridden.actuator) == (
        "fast", "fast", "slow", "slow")  # fmt: skip
    # Same plant, same seed: the file's field and the argument give the same run, to the bit.
    assert from_file.landing.stopping_distance == by_argument.landing.stopping_distance
    assert overridden.landing.stopping_distance == default.landing.stopping_distance
    assert from_file.landing.stopping_distance != default.landing.stopping_distance
    # The faster brake sheds the dry torque on the snow change faster: its applied-torque drop is steeper.
    rate = [abs(r.landing.torque[1:, 0] - r.landing.torque[:-1, 0]).max() / r.landing.dt for r in (from_file, default)]
    assert rate[1] <= ACTUATOR_PRESETS["slow"].rate_limit * (1 + 1e-9) < rate[0]


def test_scenario_file_with_unknown_preset_is_refused(tmp_path):
    with pytest.raises(ValueError, match=r"actuator: unknown actuator preset 'turbo'; allowed: slow, medium, fast"):
        load_scenario(_scenario_file(tmp_path, "turbo"))


@pytest.mark.parametrize("script", ["campaign.py", "run_landing.py"])
def test_scripts_refuse_an_unknown_preset_at_once(script, tmp_path):
    done = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / script), "--actuator", "turbo", "--out", str(tmp_path / "o")],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 2
    assert "turbo" in done.stderr and "slow" in done.stderr and "fast" in done.stderr
    assert not (tmp_path / "o").exists()
