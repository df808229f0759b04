"""The controller's parameter file, its names, and the constants shared with the messages."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from ebrake_controller import interfaces
from ebrake_controller.parameters import PARAMETERS, default_parameter_file, load_controller_config, read_parameters

MSG_DIR = Path(__file__).resolve().parents[1] / "src" / "ebrake_msgs" / "msg"


def constants(msg: str, prefix: str) -> dict[str, int]:
    text = (MSG_DIR / msg).read_text()
    return {name: int(value) for name, value in re.findall(rf"^uint8\s+({prefix}\w+)\s*=\s*(\d+)", text, re.MULTILINE)}


@pytest.mark.parametrize(("msg", "prefix"), [("BrakeCommand.msg", "MODE_"), ("FrictionEstimate.msg", "STATUS_")])
def test_constants_match_the_messages(msg, prefix):
    found = constants(msg, prefix)
    assert found
    assert {name: getattr(interfaces, name) for name in found} == found


def test_parameter_file_names_every_parameter_once():
    assert set(read_parameters()) == set(PARAMETERS)
    assert default_parameter_file().name == "controller.yaml"


def test_default_file_gives_a_valid_config_and_overrides_apply():
    config = load_controller_config(policy="oracle", sliding_mode__reaching_gain=30)
    assert config.setpoint.policy == "oracle"
    assert config.gains.reaching_gain == 30.0
    assert config.setpoint.fallback_setpoint <= config.setpoint.fixed_setpoint


def test_parameter_file_errors_name_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        read_parameters(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("controller: {a: 1}\n")
    with pytest.raises(ValueError, match="ros__parameters"):
        read_parameters(bad)
    bad.write_text("[unclosed\n")
    with pytest.raises(ValueError, match="not valid YAML"):
        read_parameters(bad)
