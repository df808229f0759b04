"""The estimator node, in its own process, publishes what the estimator core computes."""

from __future__ import annotations

import math
import time

import pytest
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from ebrake_bringup.graph import wait_for_subscribers
from ebrake_common.aircraft import load_aircraft
from ebrake_estimator.estimate import STATUS_OK, STATUS_WARMING_UP, USABLE_STATUSES
from ebrake_estimator.pipeline import EstimatorPipeline, make_predictor
from ebrake_msgs.msg import FrictionEstimate, GroundSpeed, WheelStates
from ebrake_sim.landing import simulate_landing
from ebrake_sim.laws import SlipPI
from ebrake_sim.plant import LandingConfig

STEPS = 400
SEED = 5


def _measurements():
    """Measured signals of the first STEPS steps of a slip-regulated landing on wet."""
    law = SlipPI(0.12, 0.25, 2e4, 2e5, 8000.0)
    result = simulate_landing("Wet", None, law, LandingConfig(max_time=STEPS / 1000.0), seed=SEED)
    return [
        (int(result.step[k]), float(result.time[k]), float(result.measured_speed[k]),
         tuple(map(float, result.measured_wheel_rate[k])), tuple(map(float, result.measured_torque[k])))
        for k in range(min(STEPS, len(result.step)))
    ]  # fmt: skip


def _publish(node, speed_pub, wheel_pub, rows, corrupt_step: int, got: list) -> None:
    """Publish like the lockstep graph does: never more than one estimator tick ahead of the estimates."""
    for step, t, v, rates, torques in rows:
        if step % 10 == 0:
            deadline = time.monotonic() + 10.0
            while len(got) < step // 10 * 2 and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.01)
        sec, nsec = int(t), int(round((t - int(t)) * 1e9)) % 1_000_000_000
        speed = GroundSpeed(step=step, speed=math.nan if step == corrupt_step else v)
        speed.header.stamp.sec, speed.header.stamp.nanosec = sec, nsec
        wheels = WheelStates(step=step, angular_rate=list(rates), brake_torque=list(torques))
        wheels.header.stamp.sec, wheels.header.stamp.nanosec = sec, nsec
        speed_pub.publish(speed)
        wheel_pub.publish(wheels)
        rclpy.spin_once(node, timeout_sec=0.0)


@pytest.mark.parametrize("kind", ["mlp", "rls"])
def test_node_estimates_equal_the_core_and_reject_bad_pairs(ros_env, test_node, launcher, kind):
    rows = _measurements()
    corrupt = 250
    launcher.start(
        "ebrake_estimator", "estimator_node", ros_env, node_name="estimator", params={"seed": SEED, "kind": kind}
    )
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    got: list[FrictionEstimate] = []
    est_qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    test_node.create_subscription(FrictionEstimate, "/friction_estimate", got.append, est_qos)
    speed_pub = test_node.create_publisher(GroundSpeed, "/ground_speed", qos)
    wheel_pub = test_node.create_publisher(WheelStates, "/wheel_states", qos)
    wait_for_subscribers(test_node, "/wheel_states", 1, timeout=30)
    wait_for_subscribers(test_node, "/ground_speed", 1, timeout=30)
    _publish(test_node, speed_pub, wheel_pub, rows, corrupt, got)
    expected_ticks = len([r for r in rows if r[0] % 10 == 0]) * 2
    deadline = time.monotonic() + 30
    while len(got) < expected_ticks and time.monotonic() < deadline:
        rclpy.spin_once(test_node, timeout_sec=0.05)
    assert len(got) == expected_ticks

    # The same measurements through the core, with the step the node saw corrupted the same way.
    from ebrake_common.measurement import Measurement

    pipeline = EstimatorPipeline(make_predictor(kind), load_aircraft())
    pipeline.reset(SEED)
    want = []
    for step, t, v, rates, torques in rows:
        # The node takes a step's time from its step (the plant's k dt), not from the stamp's sec + 1e-9 nanosec,
        # which can differ in the last bit: the MLP's float32 input would hide that, RLS's float64 fit does not.
        want += pipeline.update(Measurement(step, t, math.nan if step == corrupt else v, rates, torques))
    for msg, est in zip(sorted(got, key=lambda m: (m.step, m.wheel)), want, strict=True):
        assert (msg.step, msg.wheel, msg.status) == (est.step, est.wheel, est.status)
        if est.status in USABLE_STATUSES:
            assert msg.optimal_slip == est.optimal_slip and msg.sigma == est.sigma
    statuses = {m.status for m in got}
    assert STATUS_WARMING_UP in statuses and statuses & (USABLE_STATUSES if kind == "rls" else {STATUS_OK})
    after = [m for m in got if m.step > corrupt]
    before = [m for m in got if m.step < corrupt]
    assert min(m.rejected for m in after) > max(m.rejected for m in before[-2:]), "NaN speed not counted"


def test_corrupt_model_stops_the_node_naming_the_path(ros_env, launcher, tmp_path):
    bad = tmp_path / "corrupt.pt"
    bad.write_bytes(b"not a torch file")
    node = launcher.start("ebrake_estimator", "estimator_node", ros_env, node_name="estimator",
                          params={"model_path": str(bad)})  # fmt: skip
    assert node.wait(timeout=60) == 2
    assert str(bad) in node.log_tail()


def test_inconsistent_evidence_parameters_stop_the_node_naming_the_field(ros_env, launcher):
    # Each value is inside its declared range; together they are not: a block longer than a quarter horizon.
    node = launcher.start("ebrake_estimator", "estimator_node", ros_env, node_name="estimator",
                          params={"evidence.horizon": 0.1, "evidence.block": 0.05})  # fmt: skip
    assert node.wait(timeout=60) == 2
    assert "PeakEvidenceParams.block" in node.log_tail()


def test_a_step_completed_by_an_executor_turn_is_fed_and_answered(ros_domain, test_node):
    """The executor's turn for parameter services also dispatches ready measurements to the node's callbacks: the
    step they complete must be estimated there and then. Before, it waited for the next measurement, which the
    lockstep simulator never sends before the estimate: two CI runs of WD stalled 10 s at a tick step."""
    from rclpy.executors import SingleThreadedExecutor

    from ebrake_estimator.estimator_node import EstimatorNode

    node = EstimatorNode()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        got: list[FrictionEstimate] = []
        latched = DurabilityPolicy.TRANSIENT_LOCAL
        est_qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=latched)
        test_node.create_subscription(FrictionEstimate, "/friction_estimate", got.append, est_qos)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        speed_pub = test_node.create_publisher(GroundSpeed, "/ground_speed", qos)
        wheel_pub = test_node.create_publisher(WheelStates, "/wheel_states", qos)
        deadline = time.monotonic() + 30
        while (speed_pub.get_subscription_count() < 1 or wheel_pub.get_subscription_count() < 1) and (
            time.monotonic() < deadline
        ):
            time.sleep(0.05)
        step, _, v, rates, torques = _measurements()[0]
        speed = GroundSpeed(step=step, speed=v)
        wheels = WheelStates(step=step, angular_rate=list(rates), brake_torque=list(torques))
        speed_pub.publish(speed)
        wheel_pub.publish(wheels)
        # Only executor turns take the measurements here, never the node's own waiter.
        deadline = time.monotonic() + 10
        while len(got) < 2 and time.monotonic() < deadline:
            node.service_turn(executor)
            rclpy.spin_once(test_node, timeout_sec=0.01)
        assert sorted((m.step, m.wheel) for m in got) == [(0, 0), (0, 1)]
    finally:
        executor.shutdown()
        node.destroy_node()
