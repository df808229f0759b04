#!/usr/bin/env python3
"""Cost of one controller step per policy: Controller.command on the measurements of a real landing.

Records the measurements and estimates of one in-process landing (``--scenario``, ``mlp``), then replays the same
stream through a fresh ``Controller`` of each policy and times every ``command`` call (wall clock,
``time.perf_counter_ns``). Prints p50, p99 and max per policy, in microseconds; nothing is asserted (timings belong
in benchmarks, not tests). Run it on a quiet machine and compare policies within one run only.

With ``--node`` the stream goes through a lockstep ``ControllerNode`` instead (in a leased ROS domain, no other
process): the step's messages, built beforehand, are handed to the node's subscription callbacks and the step is
answered once nothing is missing, as its loop does, with a publisher that sends nothing. The time per step is
then the node's own Python work around the core (input checks, step assembly, command message), without DDS,
message conversion and waiting.

Example::

    python scripts/bench_controller.py --scenario OffSplit --policies mlp probe uncertainty_aware
    python scripts/bench_controller.py --node --policies mlp fixed
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from ebrake_controller.setpoint import POLICIES

REPEATS = 3
"""Replays of the stream per policy; the figures pool all of them."""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="OffSplit", help="scenario name or YAML path")
    parser.add_argument("--policies", nargs="+", default=["mlp", "probe"], choices=POLICIES)
    parser.add_argument("--node", action="store_true", help="time the ControllerNode's step, not the core's")
    args = parser.parse_args(argv)

    from ebrake_common.actuator import load_actuator
    from ebrake_common.aircraft import load_aircraft
    from ebrake_controller.controller import Controller
    from ebrake_controller.parameters import load_controller_config
    from ebrake_estimator.pipeline import EstimatorPipeline, load_predictor
    from ebrake_sim.plant import LandingConfig, Plant
    from ebrake_sim.runway import load_scenario

    aircraft, actuator = load_aircraft(), load_actuator()
    plant = Plant(load_scenario(args.scenario), aircraft, LandingConfig(actuator=actuator))
    plant.reset(0)
    pipeline = EstimatorPipeline(load_predictor(), aircraft)
    pipeline.reset(0)
    driver = Controller(load_controller_config(policy="mlp"), aircraft, actuator)
    stream = []
    while not plant.finished:
        m = plant.measure()
        estimates = pipeline.update(m)
        truth = plant.truth().optimal_slip
        stream.append((m, estimates, truth))
        plant.step(driver.command(m, estimates).torque)
    print(f"{args.scenario}: {len(stream)} steps recorded (mlp drove the plant); {REPEATS} replays per policy")
    if args.node:
        _time_node(stream, args.policies)
        return 0
    for policy in args.policies:
        took = []
        for _ in range(REPEATS):
            controller = Controller(load_controller_config(policy=policy), aircraft, actuator)
            for m, estimates, truth in stream:
                start = time.perf_counter_ns()
                controller.command(m, estimates, truth)
                took.append(time.perf_counter_ns() - start)
        _report(policy, took)
    return 0


def _report(policy: str, took: list[int]) -> None:
    us = np.array(took) / 1e3
    p50, p99 = np.percentile(us, [50, 99])
    print(f"{policy:18s} p50 {p50:6.1f} us  p99 {p99:6.1f} us  max {us.max():8.1f} us  ({len(us)} calls)")


class _Unsent:
    """Stands in for the /brake_command publisher: the benchmark times the node, not DDS."""

    def __init__(self) -> None:
        self.count = 0

    def publish(self, msg: object) -> None:
        self.count += 1


def _node_messages(stream: list, rate_hz: float) -> list:
    """Per step: the GroundSpeed, WheelStates, FrictionEstimate and GroundTruth messages the node would take."""
    from ebrake_common.plant_step import StepClock
    from ebrake_msgs.msg import FrictionEstimate, GroundSpeed, GroundTruth, WheelStates

    clock = StepClock(rate_hz)

    def stamped(msg, step: int):
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(clock.stamp_ns(step), 1_000_000_000)
        msg.step = step
        return msg

    steps = []
    for m, estimates, truth in stream:
        speed = stamped(GroundSpeed(), m.step)
        speed.speed = float(m.speed)
        wheels = stamped(WheelStates(), m.step)
        wheels.angular_rate[0], wheels.angular_rate[1] = m.wheel_rates
        wheels.brake_torque[0], wheels.brake_torque[1] = m.torques
        out = []
        for est in estimates:
            msg = stamped(FrictionEstimate(), est.step)
            msg.wheel, msg.status, msg.out_of_distribution = est.wheel, est.status, bool(est.out_of_distribution)
            msg.optimal_slip, msg.sigma, msg.normalized_sigma = est.optimal_slip, est.sigma, est.normalized_sigma
            msg.ood_score, msg.peak_low, msg.peak_high = est.ood_score, est.peak_low, est.peak_high
            msg.contradicted = bool(est.contradicted)
            out.append(msg)
        gt = stamped(GroundTruth(), m.step)
        gt.optimal_slip[0], gt.optimal_slip[1] = truth
        steps.append((speed, wheels, out, gt))
    return steps


def _time_node(stream: list, policies: list[str]) -> None:
    import rclpy
    from rclpy.parameter import Parameter

    from ebrake_bringup.domain import acquire_domain_id, apply_to_current_process
    from ebrake_controller.controller_node import ControllerNode

    lease = acquire_domain_id()
    apply_to_current_process(lease)
    rclpy.init()
    try:
        steps = _node_messages(stream, 1000.0)
        for policy in policies:
            took = []
            for _ in range(REPEATS):
                node = ControllerNode([Parameter("policy", value=policy)])
                try:
                    node._pub = _Unsent()
                    on_speed, on_wheels, on_estimate = (sub.callback for sub in node._subs[:3])
                    on_truth = node._subs[3].callback if policy == "oracle" else None
                    for speed, wheels, estimates, truth in steps:
                        start = time.perf_counter_ns()
                        if on_truth is not None:
                            on_truth(truth)
                        on_speed(speed)
                        on_wheels(wheels)
                        for est in estimates:
                            on_estimate(est)
                        if not node._missing(node._pending):
                            node._answer()
                        took.append(time.perf_counter_ns() - start)
                    if node.guard.total or node._pub.count != len(steps):
                        answered = f"{node._pub.count} of {len(steps)} steps answered"
                        raise RuntimeError(f"{answered}, inputs rejected: {dict(node.guard.counts)}")
                finally:
                    node.destroy_node()
            _report(policy, took)
    finally:
        rclpy.try_shutdown()
        lease.release()


if __name__ == "__main__":
    sys.exit(main())
