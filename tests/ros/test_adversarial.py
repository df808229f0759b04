"""Forged and abnormal inputs, parameters and files, against the real nodes (issue 11, items 7-15).

Plain DDS lets anyone in the domain publish on any topic; these tests play that attacker with
real publishers in the session's reserved domain, and bad users with real node executables.
Each test fails on the code before the fix it covers (see docs/faults.md, "Forged inputs").
"""

from __future__ import annotations

import time

import numpy as np
import pytest
import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header

from ebrake_bringup.graph import wait_for_publishers, wait_for_subscribers
from ebrake_bringup.processes import start_node
from ebrake_common.actuator import load_actuator
from ebrake_common.aircraft import load_aircraft
from ebrake_controller.controller import Controller
from ebrake_controller.controller_node import ESTIMATE_QOS, ControllerNode
from ebrake_controller.parameters import load_controller_config
from ebrake_controller.truth_buffer import TRUTH_AHEAD_STEPS
from ebrake_msgs.msg import BrakeCommand, FrictionEstimate, GroundSpeed, GroundTruth, SimStatus, WheelStates
from ebrake_sim.landing import LandingConfig, Measurement, Plant, simulate_landing
from ebrake_sim.laws import SlipPI

SIM_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
BURST_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
"""For a burst of publishes: a keep-last writer drops the oldest unacknowledged samples past its depth."""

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
    assert node.wait(timeout=180) == 2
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


# -- 8 and 9: an impostor on /brake_command; a command answering a step the plant has not reached ----------

SESSION, IMPOSTOR_TORQUE, RATE_HZ, MAX_TIME = 0x5EC2E7_0F_5E55_1011, 8000.0, 200.0, 1.0
EARLY = {40, 90}
"""Steps k after which the test controller answers k + 1 at once (as the controller does on measurements forged
for step k + 1) and then leaves the real step k + 1 unanswered (it rejects its measurements as duplicates)."""
EARLY_TORQUE = (1234.0, 2345.0)


def _slip_law() -> SlipPI:
    return SlipPI(target_slip=0.1, wheel_radius=load_aircraft().wheel_radius, kp=2.0e4, ki=2.0e5, max_torque=8000.0)


class _EarlyAt:
    """Reference law: ``law``, except EARLY_TORQUE at each step k + 1 for k in EARLY (law state evolves as on ROS)."""

    def __init__(self, law: SlipPI) -> None:
        self.law = law

    def __call__(self, m: Measurement) -> tuple[float, float]:
        command = self.law(m)
        return EARLY_TORQUE if m.step - 1 in EARLY else command


def test_sim_applies_only_the_paired_controller_and_early_answers(ros_env, test_node, tmp_path):
    sim = start_node(
        "ebrake_sim", "sim_node", ros_env, node_name="sim", log_dir=tmp_path,
        params={"scenario": "Dry", "seed": 3, "rate_hz": RATE_HZ, "max_time": MAX_TIME, "session": SESSION,
                "lockstep_timeout": 2.0, "min_subscribers": 1, "start_timeout": 30.0}, use_sim_time=False,
    )  # fmt: skip
    speeds: dict[int, GroundSpeed] = {}
    wheels: dict[int, WheelStates] = {}
    truths: dict[int, GroundTruth] = {}
    statuses: list[SimStatus] = []
    diagnostics: list[DiagnosticArray] = []
    node = test_node
    node.create_subscription(GroundSpeed, "/ground_speed", lambda m: speeds.__setitem__(m.step, m), SIM_QOS)
    node.create_subscription(WheelStates, "/wheel_states", lambda m: wheels.__setitem__(m.step, m), SIM_QOS)
    node.create_subscription(GroundTruth, "/ground_truth", lambda m: truths.__setitem__(m.step, m), SIM_QOS)
    node.create_subscription(SimStatus, "/sim_status", statuses.append, SIM_QOS)
    node.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, 10)
    impostor = node.create_publisher(BrakeCommand, "/brake_command", SIM_QOS)
    controller = node.create_publisher(BrakeCommand, "/brake_command", SIM_QOS)
    law = _slip_law()
    answered, deadline = -1, time.monotonic() + 120.0
    try:
        while not (statuses and statuses[-1].state != SimStatus.STATE_RUNNING):
            assert time.monotonic() < deadline, sim.log_tail()
            assert sim.returncode in (None, 0), sim.log_tail()
            rclpy.spin_once(node, timeout_sec=0.01)
            k = answered + 1
            if k in speeds and k in wheels:
                s, w = speeds.pop(k), wheels.pop(k)
                m = Measurement(k, k * (1.0 / RATE_HZ), s.speed, tuple(w.angular_rate.tolist()),
                                tuple(w.brake_torque.tolist()))  # fmt: skip
                torque = law(m)
                answered = k
                # The impostor answers first, at full torque, without the session (or with a guessed one).
                impostor.publish(BrakeCommand(step=k, session=k % 2, torque=[IMPOSTOR_TORQUE] * 2))
                if k in EARLY:  # sent first: it certainly reaches the plant while it is at step k
                    controller.publish(BrakeCommand(step=k + 1, session=SESSION, torque=list(EARLY_TORQUE)))
                if k - 1 not in EARLY:  # else answered early, before the plant was there
                    controller.publish(BrakeCommand(step=k, session=SESSION, torque=list(torque)))
        assert sim.wait(timeout=10.0) == 0, sim.log_tail()
        end = time.monotonic() + 1.0
        while time.monotonic() < end and statuses[-1].step not in truths:
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        sim.stop()
    reference = simulate_landing("Dry", None, _EarlyAt(_slip_law()), LandingConfig(rate_hz=RATE_HZ, max_time=MAX_TIME),
                                 seed=3)  # fmt: skip
    final = statuses[-1]
    assert final.missed_steps == 0, "an early answer cost the plant a lockstep_timeout"
    assert final.step == len(reference) - 1
    applied = np.array([list(truths[k].brake_torque) for k in range(len(reference))])
    assert np.array_equal(applied, reference.torque), "the impostor's command (or a wrong one) was applied"
    # Every step's impostor command was counted (the sim's final line; /diagnostics carries the same counters).
    assert f"foreign {final.step}, early {len(EARLY)}," in sim.log_tail(), sim.log_tail()
    counters = {kv.key: kv.value for kv in diagnostics[-1].status[0].values}
    assert int(counters["foreign_commands"]) > 0, counters


# -- 7. forged /clock: negative (rclpy's handler raises) and far ahead (would be a step 2**31 s away) -------


def _spin_until(node, predicate, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            return False
        rclpy.spin_once(node, timeout_sec=0.02)
    return True


def _counters(diagnostics: list[DiagnosticArray], name: str) -> dict[str, str]:
    entries = [s for d in diagnostics for s in d.status if s.name == name]
    return {kv.key: kv.value for kv in entries[-1].values} if entries else {}


def test_forged_clock_and_huge_frame_id_neither_kill_the_nodes_nor_become_a_step(ros_env, test_node, launcher):
    node = test_node
    estimator = launcher.start("ebrake_estimator", "estimator_node", ros_env, node_name="estimator")
    controller = launcher.start("ebrake_controller", "controller_node", ros_env, node_name="controller",
                                params={"policy": "fixed"})  # fmt: skip
    commands: list[BrakeCommand] = []
    diagnostics: list[DiagnosticArray] = []
    node.create_subscription(BrakeCommand, "/brake_command", commands.append, SIM_QOS)
    node.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, 100)
    speed = node.create_publisher(GroundSpeed, "/ground_speed", SIM_QOS)
    wheels = node.create_publisher(WheelStates, "/wheel_states", SIM_QOS)
    clock = node.create_publisher(Clock, "/clock", SIM_QOS)
    wait_for_publishers(node, "/brake_command", 1, timeout=180.0)  # the controller heard its inputs
    wait_for_subscribers(node, "/ground_speed", 2, timeout=180.0)  # and the estimator is up
    forged = [Clock(clock=Time(sec=-1)), Clock(clock=Time(sec=2**31 - 1)), Clock(clock=Time(sec=5, nanosec=2**32 - 1))]
    for msg in forged:  # apart: the /clock readers keep the newest message only
        clock.publish(msg)
        _spin_until(node, lambda: False, 0.5)
    assert estimator.returncode is None, estimator.log_tail()
    assert controller.returncode is None, controller.log_tail()
    assert not commands, [c.step for c in commands]  # no step was made of a forged tick
    # The graph still runs: step 0 is measured and answered; a copy with a huge frame_id (item 10) is refused unread.
    wheels.publish(WheelStates(header=Header(frame_id="x" * 100_000), step=0, angular_rate=[200.0, 200.0]))
    speed.publish(GroundSpeed(step=0, speed=60.0))
    wheels.publish(WheelStates(step=0, angular_rate=[200.0, 200.0], brake_torque=[0.0, 0.0]))
    assert _spin_until(node, lambda: any(c.step == 0 for c in commands), 10.0), controller.log_tail()
    ctl = _counters(diagnostics, "controller: inputs")
    est = _counters(diagnostics, "estimator: inputs")
    assert int(ctl.get("rejected /clock clock (ros time)", 0)) >= 1, ctl  # rclpy's handler, guarded
    assert int(ctl.get("rejected /clock clock", 0)) >= 1, ctl  # the controller's own step announcements
    assert int(est.get("rejected /clock clock (ros time)", 0)) >= 1, est
    refused = "header.frame_id = '<100000 characters>'"
    for process in (estimator, controller):
        # The estimator takes its inputs on its own schedule: the refusal may be logged after the controller's answer.
        _spin_until(node, lambda p=process: refused in p.log_tail(), 10.0)
        log = process.log_tail()
        # Each /clock reader keeps the newest message only: under load a later one may replace an earlier one.
        assert "negative time" in log or "beyond the longest roll" in log, log
        assert refused in log, log


# -- 12. after a stall with one topic far ahead, the estimator feeds each step once, ticks in order --------


def test_estimator_feeds_each_step_once_after_one_topic_ran_ahead(ros_env, test_node, launcher):
    node = test_node
    launcher.start("ebrake_estimator", "estimator_node", ros_env, node_name="estimator", params={"samples": 10})
    estimates: list[FrictionEstimate] = []
    node.create_subscription(FrictionEstimate, "/friction_estimate", estimates.append, ESTIMATE_QOS)
    speed = node.create_publisher(GroundSpeed, "/ground_speed", BURST_QOS)  # 121 at once: a depth of 100 lost 0-20
    wheels = node.create_publisher(WheelStates, "/wheel_states", BURST_QOS)
    wait_for_subscribers(node, "/wheel_states", 1, timeout=180.0)
    wait_for_publishers(node, "/friction_estimate", 1, timeout=180.0)
    steps = range(121)
    stamp = [Time(sec=k // 1000, nanosec=(k % 1000) * 1_000_000) for k in steps]
    for k in steps:  # /ground_speed 120 steps ahead of /wheel_states (MOVED_ON_STEPS is 50)
        speed.publish(GroundSpeed(header=Header(stamp=stamp[k]), step=k, speed=60.0 - 0.01 * k))
    _spin_until(node, lambda: False, 1.0)
    for k in steps:
        wheels.publish(WheelStates(header=Header(stamp=stamp[k]), step=k, angular_rate=[190.0, 190.0],
                                   brake_torque=[1000.0, 1000.0]))  # fmt: skip
    ticks = len(range(0, 121, 10))
    assert _spin_until(node, lambda: len(estimates) >= 2 * ticks, 20.0), [m.step for m in estimates]
    _spin_until(node, lambda: False, 1.0)  # a step fed twice would tick again now
    for wheel in (0, 1):
        got = [m.step for m in estimates if m.wheel == wheel]
        assert got == list(range(0, 121, 10)), got


# -- 13. the oracle validates /ground_truth and keeps a bounded history ------------------------------------


def test_oracle_rejects_forged_ground_truth_and_bounds_its_history(ros_domain):
    node = ControllerNode(parameter_overrides=[Parameter("policy", value="oracle")])
    try:
        on_truth = node._subs[3].callback  # the /ground_truth subscription's own handler
        for k in range(1, 20001):  # a forged stream of future steps, stamped right
            on_truth(GroundTruth(header=Header(stamp=Time(sec=k // 1000, nanosec=(k % 1000) * 1_000_000)), step=k,
                                 optimal_slip=[0.1, 0.1]))  # fmt: skip
        assert len(node._truth) <= TRUTH_AHEAD_STEPS
        on_truth(GroundTruth(step=0, optimal_slip=[float("nan"), 0.1]))
        on_truth(GroundTruth(step=0, optimal_slip=[0.1, 1.5]))
        on_truth(GroundTruth(header=Header(stamp=Time(sec=3)), step=0, optimal_slip=[0.1, 0.1]))
        assert node.guard.counts["/ground_truth optimal_slip[0]"] == 1
        assert node.guard.counts["/ground_truth optimal_slip[1]"] == 1
        assert node.guard.counts["/ground_truth header.stamp"] == 1
        assert node.guard.counts["/ground_truth step"] >= 20000 - 2 * TRUTH_AHEAD_STEPS
        on_truth(GroundTruth(step=0, optimal_slip=[0.17, 0.13]))
        assert node._truth[0] == (0.17, 0.13)
    finally:
        node.destroy_node()
