"""Forged and abnormal inputs, parameters and files, against the real nodes (issue 11, items 7-15).

Plain DDS lets anyone in the domain publish on any topic; these tests play that attacker with
real publishers in the session's reserved domain, and bad users with real node executables.
Each test fails on the code before the fix it covers (see docs/faults.md, "Forged inputs").
"""

from __future__ import annotations

import pytest
from rclpy.parameter import Parameter

from ebrake_controller.controller import Controller
from ebrake_controller.controller_node import ControllerNode
from ebrake_controller.parameters import load_controller_config
from ebrake_sim.actuator import load_actuator
from ebrake_sim.aircraft import load_aircraft
from ebrake_sim.landing import LandingConfig, Plant

# -- 15. startup parameter errors: one line naming the parameter and its range, exit status 2 -------------

BAD_STARTUP = [
    ("ebrake_controller", "controller_node", "pilot.torque", 8000, "floating-point"),
    ("ebrake_controller", "controller_node", "input_wait", 100.0, "[0, 10]"),
    ("ebrake_controller", "controller_node", "limits.max_speed", ".nan", "[0, 1000]"),
    ("ebrake_controller", "controller_node", "decimation", 0, "[1, 1000]"),
    ("ebrake_estimator", "estimator_node", "samples", 1, "[2, 100000]"),
    ("ebrake_estimator", "estimator_node", "decimation", 0, "[1, 1000]"),
    ("ebrake_estimator", "estimator_node", "model_path", "/etc/passwd", "cannot be read"),
]


@pytest.mark.parametrize(("package", "executable", "name", "value", "allowed"), BAD_STARTUP)
def test_bad_startup_parameter_is_one_line_and_exit_2(ros_env, launcher, package, executable, name, value, allowed):
    node = launcher.start(package, executable, ros_env, params={name: value})
    assert node.wait(timeout=60) == 2
    lines = [line for line in node.log_tail().splitlines() if line.strip()]
    assert len(lines) == 1, lines  # no traceback
    assert "fatal" in lines[0] and name.split(".")[-1] in lines[0] and allowed in lines[0], lines[0]


# -- 14. runtime gain changes reach the control law; startup-only parameters are read-only -----------------

NEW_GAINS = {"sliding_mode.reaching_gain": 5.0, "sliding_mode.boundary_layer": 0.2, "observer_time_constant": 0.05}


def _torques(controller: Controller, steps: int = 400) -> list[tuple[float, float]]:
    """Commands of ``controller`` closing the loop on a Dry plant from touchdown (fixed policy, no estimator)."""
    plant = Plant("Dry", load_aircraft(), LandingConfig())
    plant.reset(0)
    out = []
    for _ in range(steps):
        command = controller.command(plant.measure(), [], None).torque
        out.append(command)
        plant.step(command)
    return out


def test_runtime_gain_update_changes_the_control_law(ros_domain):
    node = ControllerNode(parameter_overrides=[Parameter("policy", value="fixed")])
    try:
        results = node.set_parameters([Parameter(name, value=value) for name, value in NEW_GAINS.items()])
        assert all(r.successful for r in results), results
        assert node.get_parameter("sliding_mode.reaching_gain").value == 5.0
        got = _torques(node.core)
    finally:
        node.destroy_node()
    keywords = {name.replace(".", "__"): value for name, value in NEW_GAINS.items()}
    aircraft, actuator = load_aircraft(), load_actuator()
    expected = _torques(Controller(load_controller_config(policy="fixed", **keywords), aircraft, actuator))
    old = _torques(Controller(load_controller_config(policy="fixed"), aircraft, actuator))
    assert expected != old, "the new gains must make a difference for this test to mean anything"
    assert got == expected  # same process, same inputs: the node's law is the one built from the new gains


@pytest.mark.parametrize("name", ["decimation", "lockstep", "input_wait", "rate_hz", "limits.max_speed"])
def test_startup_only_controller_parameter_is_read_only_and_refused(ros_domain, name):
    node = ControllerNode()
    try:
        assert node.describe_parameter(name).read_only
        before = node.get_parameter(name).value
        value = not before if isinstance(before, bool) else before + (1 if isinstance(before, int) else 1.0)
        (result,) = node.set_parameters([Parameter(name, value=value)])
        assert not result.successful
        assert node.get_parameter(name).value == before
        assert node.guard.counts[f"parameter {name}"] == 1  # logged and counted
    finally:
        node.destroy_node()
