"""NodeParameters: the controller node's own parameters, their ranges, and the waits and step reach they give.

Also: the controller's step logic imports no rclpy, so it runs and is tested without ROS.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import fields

import pytest

from ebrake_controller.node_parameters import NODE_PARAMETERS, NodeParameters
from ebrake_controller.timeliness import InputWaits

PURE_MODULES = [
    "ebrake_controller.step_assembly",
    "ebrake_controller.timeliness",
    "ebrake_controller.estimate_check",
    "ebrake_controller.truth_buffer",
    "ebrake_controller.node_parameters",
    "ebrake_controller.topics",
]


def test_every_field_is_in_the_table_in_order_and_the_defaults_are_valid():
    assert [f.name for f in fields(NodeParameters)] == list(NODE_PARAMETERS)
    NodeParameters()


@pytest.mark.parametrize(
    ("name", "value"),
    [("decimation", 0), ("input_wait", 10.5), ("stall_timeout", 0.05), ("lost_input_wait", float("nan")),
     ("rate_hz", 5.0), ("session", -1)],
)  # fmt: skip
def test_a_value_outside_its_range_is_refused_naming_the_field(name, value):
    with pytest.raises(ValueError, match=f"NodeParameters.{name} must be in"):
        NodeParameters(**{name: value})


def test_lockstep_waits_are_the_parameters():
    params = NodeParameters(input_wait=0.25, lost_input_wait=0.002, stall_timeout=5.0)
    assert params.waits() == InputWaits(True, 0.25, 0.002, 5.0)


def test_wall_clock_waits_half_a_period_whatever_the_wait_parameters_say():
    params = NodeParameters(lockstep=False, rate_hz=200.0, input_wait=0.25, lost_input_wait=0.1)
    assert params.waits() == InputWaits(False, 0.0025, 0.0025, 10.0)


def test_lockstep_reach_is_one_step_plus_one_per_ms_of_the_simulators_shortest_timeout():
    reach = NodeParameters().reach()
    assert (reach.steps_per_s, reach.slack) == (1000.0, 1)


def test_wall_clock_reach_is_the_step_rate_plus_the_clock_ticks_lead():
    reach = NodeParameters(lockstep=False, rate_hz=500.0).reach()
    assert (reach.steps_per_s, reach.slack) == (500.0, 20)


def test_rate_range_is_the_shared_rate_descriptors():
    from ebrake_common.parameter_table import rate_descriptor

    r = rate_descriptor().floating_point_range[0]
    assert NODE_PARAMETERS["rate_hz"][1] == (r.from_value, r.to_value)


@pytest.mark.parametrize("module", PURE_MODULES)
def test_the_step_logic_imports_no_rclpy(module):
    code = f"import sys, {module}; print('rclpy' in sys.modules)"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip() == "False"
