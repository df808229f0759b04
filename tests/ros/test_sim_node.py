"""The ebrake_sim node, as a separate process, against a controller in the test process.

In lockstep the node's trajectory must equal the in-process run bit for bit for the same
scenario, seed and torque law, including a rejected (NaN) command, a missed step and a
stale command, which the node answers by holding the last valid command.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from ebrake_bringup.graph import wait_for_publishers
from ebrake_bringup.processes import start_node
from ebrake_common.aircraft import load_aircraft
from ebrake_msgs.msg import BrakeCommand, GroundSpeed, GroundTruth, SimStatus, WheelStates
from ebrake_sim.command_gate import EARLY_STEPS
from ebrake_sim.landing import LandingConfig, Measurement, simulate_landing
from ebrake_sim.laws import SlipPI
from ebrake_sim.skip_ahead import SkipAheadSchedule

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
SEED, RATE_HZ = 7, 200.0
SURFACES = {"DSW": {"dry", "snow", "wet"}, "OffSplit": {"cobblestone_wet", "worn_grooved"}}
"""Scenario -> the left wheel's surfaces over the roll (OffSplit: off-family laws, the plant_rhs path)."""
NAN_STEP, SKIPPED_STEP, STALE_STEP = 20, 30, 40
LOCKSTEP_TIMEOUT = 2.0  # generous: a spurious miss on a loaded machine would break the identity check


def _law() -> SlipPI:
    return SlipPI(target_slip=0.1, wheel_radius=load_aircraft().wheel_radius, kp=2.0e4, ki=2.0e5, max_torque=8000.0)


class HeldAt:
    """The reference law: ``law`` except at the given steps, where the previous command is held."""

    def __init__(self, law: SlipPI, held: set[int]) -> None:
        self.law, self.held, self.last = law, held, (0.0, 0.0)

    def __call__(self, m: Measurement) -> tuple[float, float]:
        command = self.law(m)  # called at every step so its state evolves as on the ROS side
        if m.step not in self.held:
            self.last = command
        return self.last


def _run_controller(node, sim, timeout: float = 60.0) -> tuple[dict[int, GroundTruth], list[SimStatus]]:
    """Answer every step like the reference law; returns the ground truth by step and the statuses."""
    speeds: dict[int, GroundSpeed] = {}
    wheels: dict[int, WheelStates] = {}
    truths: dict[int, GroundTruth] = {}
    statuses: list[SimStatus] = []
    node.create_subscription(GroundSpeed, "/ground_speed", lambda m: speeds.__setitem__(m.step, m), QOS)
    node.create_subscription(WheelStates, "/wheel_states", lambda m: wheels.__setitem__(m.step, m), QOS)
    node.create_subscription(GroundTruth, "/ground_truth", lambda m: truths.__setitem__(m.step, m), QOS)
    node.create_subscription(SimStatus, "/sim_status", statuses.append, QOS)
    publisher = node.create_publisher(BrakeCommand, "/brake_command", QOS)
    law = _law()
    answered = -1
    deadline = time.monotonic() + timeout
    while not (statuses and statuses[-1].state != SimStatus.STATE_RUNNING):
        assert time.monotonic() < deadline, f"roll not finished in {timeout} s\n{sim.log_tail()}"
        assert sim.returncode in (None, 0), sim.log_tail()
        rclpy.spin_once(node, timeout_sec=0.01)
        k = answered + 1
        if k in speeds and k in wheels:
            s, w = speeds.pop(k), wheels.pop(k)
            # Time as the plant computes it (k dt); k / rate can differ in the last bit and so the law's output.
            m = Measurement(k, k * (1.0 / RATE_HZ), s.speed, (float(w.angular_rate[0]), float(w.angular_rate[1])),
                            (float(w.brake_torque[0]), float(w.brake_torque[1])))  # fmt: skip
            torque = law(m)
            answered = k
            if k == SKIPPED_STEP:
                continue
            if k == NAN_STEP:
                torque = (math.nan, torque[1])
            if k == STALE_STEP:
                # Beyond EARLY_STEPS: not kept for later (a nearer one would be, see test_adversarial).
                publisher.publish(BrakeCommand(step=k + EARLY_STEPS + 5, torque=[1.0e4, 1.0e4]))
            publisher.publish(BrakeCommand(step=k, torque=list(torque)))
    # The final state is published just before the status; let the last messages drain.
    end = time.monotonic() + 1.0
    while time.monotonic() < end and statuses[-1].step not in truths:
        rclpy.spin_once(node, timeout_sec=0.05)
    return truths, statuses


@pytest.mark.parametrize("scenario", sorted(SURFACES))
def test_lockstep_trajectory_equals_in_process_run(ros_env, test_node, tmp_path, scenario):
    sim = start_node(
        "ebrake_sim", "sim_node", ros_env, node_name="sim", log_dir=tmp_path,
        params={"scenario": scenario, "seed": SEED, "rate_hz": RATE_HZ, "sensor_noise": True,
                "lockstep_timeout": LOCKSTEP_TIMEOUT, "min_subscribers": 1, "start_timeout": 30.0},
        use_sim_time=False,
    )  # fmt: skip
    try:
        truths, statuses = _run_controller(test_node, sim)
        assert sim.wait(timeout=10.0) == 0, sim.log_tail()
    finally:
        sim.stop()

    reference = simulate_landing(
        scenario, None, HeldAt(_law(), {NAN_STEP, SKIPPED_STEP}), LandingConfig(rate_hz=RATE_HZ), seed=SEED
    )
    final = statuses[-1]
    assert final.state == SimStatus.STATE_FINISHED and final.reason == reference.reason
    assert (final.missed_steps, final.rejected_commands) == (1, 1)
    assert final.step == len(reference) - 1 == max(truths)
    assert sorted(truths) == list(range(len(reference))), "a ground-truth message was lost"
    got = {
        "position": [truths[k].position for k in range(len(reference))],
        "speed": [truths[k].speed for k in range(len(reference))],
        "wheel_rate": [list(truths[k].angular_rate) for k in range(len(reference))],
        "slip": [list(truths[k].slip) for k in range(len(reference))],
        "friction": [list(truths[k].friction) for k in range(len(reference))],
        "torque": [list(truths[k].brake_torque) for k in range(len(reference))],
        "surface": [list(truths[k].surface) for k in range(len(reference))],
        "optimal_slip": [list(truths[k].optimal_slip) for k in range(len(reference))],
    }
    for name, values in got.items():
        expected = getattr(reference, name)
        assert np.array_equal(np.array(values), expected), f"{name} differs from the in-process run"
    assert set(reference.surface[:, 0]) == SURFACES[scenario]


def test_skip_ahead_schedule_counts_a_late_step_once():
    dt = 1e-3
    schedule = SkipAheadSchedule(dt, start=10.0)
    assert schedule.wait(10.0004) == pytest.approx(0.0006)  # step 0 on time: the rest of its period
    schedule.advance()
    # Step 1 (due 10.002) ends 20 periods late: one miss, the overrun is the slip, no waiting.
    assert schedule.wait(10.022) == 0.0
    assert (schedule.misses, schedule.slip, schedule.last_overrun) == (1, pytest.approx(0.020), pytest.approx(0.020))
    # The following steps get full periods from there; an anchored schedule (step k due at
    # 10 + (k + 1) dt) would count each of them late until about step 21.
    for k in range(2, 30):
        schedule.advance()
        assert schedule.wait(10.022 + (k - 2) * dt + 0.0002) == pytest.approx(dt - 0.0002), k
    assert schedule.misses == 1 and schedule.slip == pytest.approx(0.020)
    schedule.advance()
    schedule.wait(schedule.deadline + 0.003)
    assert (schedule.misses, schedule.slip) == (2, pytest.approx(0.023))
    with pytest.raises(ValueError, match="period"):
        SkipAheadSchedule(0.0, start=0.0)


def test_wall_clock_runs_in_real_time_and_reports_deadlines(ros_env, test_node, tmp_path):
    statuses: list[SimStatus] = []
    clocks: list[int] = []
    diagnostics: dict[int, dict[str, str]] = {}  # stamp (ns) -> the simulator's key/values

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == "sim: inputs":
                stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
                diagnostics[stamp] = {v.key: v.value for v in status.values}

    test_node.create_subscription(SimStatus, "/sim_status", statuses.append, QOS)
    test_node.create_subscription(
        Clock, "/clock", lambda m: clocks.append(m.clock.sec * 1_000_000_000 + m.clock.nanosec), QOS
    )
    test_node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, QOS)
    sim = start_node(
        "ebrake_sim", "sim_node", ros_env, node_name="sim", log_dir=tmp_path,
        params={"mode": "wall_clock", "rate_hz": 1000.0, "max_time": 0.5, "min_subscribers": 0,
                "min_topic_subscribers": "/clock=1,/sim_status=1"},  # this node's readers matched before step 0
        use_sim_time=False,
    )  # fmt: skip
    end_ns = 500_000_000
    try:
        wait_for_publishers(test_node, "/sim_status", 1, timeout=30.0)
        deadline = time.monotonic() + 30.0
        while not (statuses and statuses[-1].state != SimStatus.STATE_RUNNING):
            assert time.monotonic() < deadline and sim.returncode in (None, 0), sim.log_tail()
            rclpy.spin_once(test_node, timeout_sec=0.05)
        assert sim.wait(timeout=10.0) == 0, sim.log_tail()
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline and not (end_ns in diagnostics and clocks and clocks[-1] == end_ns):
            rclpy.spin_once(test_node, timeout_sec=0.05)
    finally:
        sim.stop()
    final = statuses[-1]
    assert final.state == SimStatus.STATE_ABORTED and final.reason == "max_time"
    assert final.step == 500 and final.elapsed == pytest.approx(0.5)
    assert final.deadline_misses <= final.step
    assert "deadline misses" in sim.log_tail(5)
    # In real time /clock goes out every WALL_CLOCK_PERIOD_S of sim time (10 ms, every 10th step) and at
    # the end. Without the start gate on this node's /clock reader a CI run saw only 6 of the last 10
    # (discovery took up to 0.4 s of the 0.5 s roll); with it the whole roll's ticks must arrive.
    assert clocks == list(range(0, end_ns + 1, 10_000_000)), clocks
    final_diagnostics = diagnostics[end_ns]
    slip = float(final_diagnostics["schedule_slip_s"])
    assert int(final_diagnostics["deadline_misses"]) == final.deadline_misses
    assert slip >= 0.0 and (slip > 0.0) == (final.deadline_misses > 0)


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"scenario": "Nope"}, "unknown scenario 'Nope'"),
        ({"rate_hz": 5.0}, "parameter rate_hz must be a floating-point number in [10, 100000], got 5.0"),
        ({"mode": "fast"}, "mode must be one of"),
        ({"seed": 1.5}, "parameter seed must be an integer in [0, 2147483647]"),
        ({"actuator": "turbo"}, "unknown actuator preset 'turbo'; allowed: slow, medium, fast"),
        ({"use_sim_time": True}, "parameter use_sim_time must be false for the simulator: it is the clock source"),
    ],
    ids=[
        "unknown-scenario",
        "rate-out-of-range",
        "bad-mode",
        "seed-not-an-integer",
        "unknown-actuator-preset",
        "sim-time-refused",
    ],
)
def test_bad_parameters_exit_2_with_one_fatal_line(ros_env, tmp_path, params, message):
    sim = start_node(
        "ebrake_sim", "sim_node", ros_env, node_name="sim", log_dir=tmp_path, params=params, use_sim_time=False
    )
    try:
        assert sim.wait(timeout=30.0) == 2
    finally:
        sim.stop()
    lines = [line for line in sim.log_tail().splitlines() if line.strip()]
    assert len(lines) == 1, lines  # no traceback, nothing logged before the refusal
    assert lines[0].startswith("[sim] fatal: ") and message in lines[0], lines[0]
