"""The controller's parameter file, its names, and the constants shared with the messages."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from ebrake_controller import interfaces
from ebrake_controller.parameters import (
    PARAMETERS,
    config_from_parameters,
    default_parameter_file,
    load_controller_config,
    read_parameters,
)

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


ORDERED = ("fixed_setpoint", "fallback_setpoint", "conservative_setpoint")
"""Set points that ``SetpointParams`` keeps within [min_setpoint, max_setpoint]."""


def _accepted(name: str, value: object) -> bool:
    """Whether the core takes ``value`` for ``name``, the others at their defaults but for room in the set-point order.

    For a set point or a clip limit the others move (strictly inside (0, 1)) so that only ``name``'s
    own check can refuse a value in (0, 1).
    """
    values = read_parameters()
    if name in (*ORDERED, "min_setpoint", "max_setpoint") and isinstance(value, float):
        low = value if name == "min_setpoint" else min(value, 0.5) / 2
        high = value if name == "max_setpoint" else (1.0 + max(value, 0.5)) / 2
        values.update(min_setpoint=low, max_setpoint=high)
        values.update({other: min(max(values[other], low), high) for other in ORDERED})
    values[name] = value
    try:
        config_from_parameters(values)
    except ValueError:
        return False
    return True


@pytest.mark.parametrize("name", sorted(PARAMETERS))
def test_each_parameter_range_is_the_closed_hull_of_what_the_core_accepts(name):
    spec, default = PARAMETERS[name], read_parameters()[name]
    if spec.choices:
        assert all(_accepted(name, choice) for choice in spec.choices)
        assert not _accepted(name, "not_a_" + name) and default in spec.choices
        return
    assert isinstance(default, float) and spec.low <= default <= spec.high, (spec, default)
    for end, inward in ((spec.low, 1.0), (spec.high, -1.0)):
        if math.isinf(end):
            assert not _accepted(name, end)  # the core wants a finite number: the descriptor's end is open
            continue
        # Nothing beyond the end is accepted (the descriptor refuses nothing the core takes) ...
        assert not _accepted(name, math.nextafter(end, -inward * math.inf)), (name, end)
        # ... and the end itself is, or just inside it if the core's interval is open there (no wider than the core).
        assert _accepted(name, end) or _accepted(name, end + inward * 1e-9 * max(1.0, abs(end))), (name, end)
