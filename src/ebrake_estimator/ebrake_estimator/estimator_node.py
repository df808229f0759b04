"""ROS 2 node ``estimator``: online optimal-slip estimate with MC-dropout uncertainty, per wheel.

Thin shell around :class:`ebrake_estimator.pipeline.EstimatorPipeline` (the object the in-process closed
loop runs): each step's two measurements, checked (:mod:`ebrake_common.ros.input_guard`) and paired
(:class:`~ebrake_estimator.step_pairing.StepPairing`), feed the pipeline, and each wheel's
``/friction_estimate`` goes out on its ticks (every ``decimation`` plant steps). Parameters, statuses,
what is rejected and the exit statuses: docs/nodes.md, ``estimator_node``.
"""

from __future__ import annotations

import faulthandler
import math
import sys
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from ebrake_common.aircraft import load_aircraft
from ebrake_common.plant_step import StepClock, step_problem
from ebrake_common.ros.clock_guard import guard_time_source
from ebrake_common.ros.input_guard import (
    DIAGNOSTICS_TOPIC,
    InputGuard,
    checked_speed,
    checked_wheels,
    declare_limits,
    frame_id_problem,
    guard_parameters,
    stamp_seconds,
)
from ebrake_common.ros.shutdown import STARTUP_ERRORS, run_node
from ebrake_common.ros.startup_parameters import declare_table
from ebrake_common.ros.wait_set import SubscriptionWaiter
from ebrake_common.step_reach import StepReach
from ebrake_estimator.artifact_error import ArtifactError
from ebrake_estimator.estimate import SlipEstimate
from ebrake_estimator.estimator_artifact import DEFAULT_ESTIMATOR
from ebrake_estimator.estimator_parameters import parameter_table
from ebrake_estimator.peak_evidence import PARAMETER_TABLE, PeakEvidenceParams
from ebrake_estimator.pipeline import KINDS, EstimatorPipeline, EstimatorSettings, make_predictor
from ebrake_estimator.step_pairing import MAX_OPEN_STEPS, StepPairing
from ebrake_msgs.msg import FrictionEstimate, GroundSpeed, WheelStates

NOTES = {
    "baseline": "(window least squares, no uncertainty: sigma = 0)",
    "rls": "(streaming RLS, sigma from its covariance: see ebrake_estimator.rls)",
}
QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
ESTIMATE_QOS = QoSProfile(
    depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
"""Estimates are latched: a subscription matched a moment after a tick still gets it. The history is also what a
reliable reader that fell behind is repaired from, so it is as deep as the simulator's (2,500 steps of ticks)."""
SPEED, WHEELS = "/ground_speed", "/wheel_states"
REACH_STEPS_PER_S = 10_000.0
"""Fastest the simulator can run ahead of this node, steps per wall s; with ``MAX_OPEN_STEPS`` of slack it bounds the
steps a message may claim (ebrake_common.step_reach): a forged step far ahead cannot put every real one out of order."""
DIAGNOSTICS_EVERY = 100
"""Fed steps between two /diagnostics messages; one also follows a new rejection (>= 10 steps apart)."""
DIAGNOSTICS_MIN_GAP = 10
SERVICE_EVERY = 200
"""Loop turns between two executor turns (parameter services, graph events)."""
IDLE_WAIT_S = 0.05
"""Longest wait per loop turn, wall s (bounds the reaction to SIGINT)."""


class EstimatorNode(Node):
    """Subscribes to the measurements, publishes ``/friction_estimate`` (one message per wheel per tick)."""

    def __init__(self) -> None:
        super().__init__("estimator")
        p = declare_table(self, parameter_table())
        kind, model_path, samples, window = p["kind"], p["model_path"], p["samples"], p["window"]
        decimation, seed, aircraft_file = p["decimation"], p["seed"], p["aircraft_file"]
        degraded, stale = p["degraded_threshold"], p["stale_time"]
        evidence = {name: p[f"evidence.{name}"] for name, *_ in PARAMETER_TABLE}
        self._step_clock = StepClock(p["rate_hz"])
        self._limits = declare_limits(self, read_only=True)
        self.guard = InputGuard(self.get_logger(), "estimator: inputs")
        guard_parameters(self, self.guard, lambda name: True, on_reject=self._diagnostics_now)
        guard_time_source(self, self.guard, on_reject=self._diagnostics_now)
        if kind not in KINDS:
            raise ValueError(f"parameter kind must be one of {KINDS}, got {kind!r}")
        settings = EstimatorSettings(
            decimation=decimation, window=window, samples=samples, degraded_threshold=degraded, stale_time=stale
        )
        path = Path(model_path) if model_path else DEFAULT_ESTIMATOR
        try:
            predictor = make_predictor(kind, path, samples=samples, window=window)
        except ArtifactError as exc:
            raise ValueError(f"parameter model_path: {exc}") from None
        try:
            evidence_params = PeakEvidenceParams(**evidence)
        except ValueError as exc:
            raise ValueError(f"parameter evidence.*: {exc}") from None
        self.pipeline = EstimatorPipeline(
            predictor, load_aircraft(aircraft_file or None), settings, evidence=evidence_params
        )
        # The first prediction pays for lazy allocations (docs/nodes.md); pay it now, not at the roll's first tick.
        predictor.predict(np.full(2 * window, 0.05))
        self.pipeline.reset(seed)
        self._pairing = StepPairing((SPEED, WHEELS))
        self._reach = StepReach(REACH_STEPS_PER_S, MAX_OPEN_STEPS)
        self._diag_step, self._diag_total = -DIAGNOSTICS_EVERY, -1
        self._pub_diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self._out = [FrictionEstimate(), FrictionEstimate()]
        for i, msg in enumerate(self._out):
            msg.wheel = i
            msg.window_size = window
            msg.samples = samples
        self._pub = self.create_publisher(FrictionEstimate, "/friction_estimate", ESTIMATE_QOS)
        subs = [
            self.create_subscription(GroundSpeed, SPEED, self._on_speed, QOS),
            self.create_subscription(WheelStates, WHEELS, self._on_wheels, QOS),
        ]
        # The measurements are waited on directly (an executor turn per message is too costly, see
        # ebrake_common.ros.wait_set); the executor gets a turn now and then for parameter services.
        self._waiter = SubscriptionWaiter(self, subs)
        self._executor: SingleThreadedExecutor | None = None
        self.get_logger().info(
            f"estimator {kind}: S={samples}, n={window}, every {decimation} steps, model "
            f"{path if kind == 'mlp' else NOTES[kind]}"
        )

    def _accept(self, topic: str, msg) -> tuple[list | None, bool]:
        """The open step a message fills and whether its values may be used (None: dropped, out of sequence).

        A message whose stamp does not match its step is rejected; it still fills its part (as NaN)
        when its step is plausible (already open, or the topic's next), so the step can be fed.
        """
        if frame_id_problem(self.guard, topic, msg):
            return None, False
        k = msg.step
        stamp = msg.header.stamp
        why = self._step_clock.stamp_problem(k, stamp.sec, stamp.nanosec)
        pairing = self._pairing
        if why is not None:
            self.guard.reject(topic, "header.stamp", stamp_seconds(stamp), why, k)
            if pairing.takes_bad_stamp(topic, k):
                return pairing.part(k, self._step_clock.time(k)), False
            return None, False
        why = self._reach.problem(k) or step_problem(k, pairing.last[topic])
        if why is None and pairing.already_fed(k):
            why = f"late: step {pairing.last_fed} already fed"
        if why is not None:
            self.guard.reject(topic, "step", k, why, k)
            return None, False
        self._reach.accepted(k)
        return pairing.take(topic, k, self._step_clock.time(k)), True

    def _on_speed(self, msg: GroundSpeed) -> None:
        part, usable = self._accept(SPEED, msg)
        if part is None:
            return
        part[0] = checked_speed(self.guard, self._limits, SPEED, msg) if usable else math.nan

    def _on_wheels(self, msg: WheelStates) -> None:
        part, usable = self._accept(WHEELS, msg)
        if part is None:
            return
        nan_pair = (math.nan, math.nan)
        part[1] = checked_wheels(self.guard, self._limits, WHEELS, msg) if usable else (nan_pair, nan_pair)

    def _feed(self) -> None:
        """Feed the steps the pairing hands on (called after each batch of messages) and publish their ticks."""
        guard = self.guard
        for measurement in self._pairing.ready():
            for estimate in self.pipeline.update(measurement):
                self._publish(estimate)
            k = measurement.step
            if k % DIAGNOSTICS_EVERY == 0 or (
                guard.total != self._diag_total and k - self._diag_step >= DIAGNOSTICS_MIN_GAP
            ):
                self._publish_diagnostics(k)

    def _publish_diagnostics(self, k: int) -> None:
        self._diag_step, self._diag_total = k, self.guard.total
        extra = {"fed_step": k, "steps_fed": self._pairing.fed}
        self._pub_diag.publish(self.guard.diagnostics(self._step_clock.stamp_ns(k), extra))

    def _diagnostics_now(self) -> None:
        """/diagnostics now, stamped with the last fed step (a parameter was rejected between steps)."""
        self._publish_diagnostics(max(self._pairing.last_fed, 0))

    def destroy_node(self) -> None:
        """Release the executor and the lockstep wait set first, then the node (see ``SubscriptionWaiter.destroy``)."""
        if self._executor is not None:
            self._executor.shutdown()
        self._waiter.destroy()
        super().destroy_node()

    def spin_roll(self) -> None:
        """The node's loop: take the measurements as they come; serve parameters between them."""
        executor = self._executor = SingleThreadedExecutor()
        executor.add_node(self)
        turns = 0
        while rclpy.ok():
            taken = self._waiter.spin_once(IDLE_WAIT_S)
            if taken:
                self._feed()
            turns += 1
            if turns % SERVICE_EVERY == 0 or not taken:
                self.service_turn(executor)

    def service_turn(self, executor: SingleThreadedExecutor) -> None:
        """One executor turn (parameter services, graph events), then feed what it completed.

        The executor also dispatches a measurement that is ready to the same callbacks as the waiter
        does; if that was the last part of a step, nothing else would feed it in lockstep (the
        simulator waits for this step's estimate), and the graph stalled until ``stall_timeout``.
        """
        executor.spin_once(timeout_sec=0.0)
        self._feed()

    def _publish(self, est: SlipEstimate) -> None:
        msg = self._out[est.wheel]
        msg.header.stamp.sec = int(est.time)
        msg.header.stamp.nanosec = int(round((est.time - int(est.time)) * 1e9)) % 1_000_000_000
        msg.step = est.step
        msg.optimal_slip = float(est.optimal_slip)
        msg.sigma = float(est.sigma)
        msg.normalized_sigma = float(est.normalized_sigma)
        msg.ood_score = float(est.ood_score)
        msg.out_of_distribution = bool(est.out_of_distribution)
        msg.peak_low = float(est.peak_low)
        msg.peak_high = float(est.peak_high)
        msg.contradicted = bool(est.contradicted)
        slip, mu = self.pipeline.latest_pair(est.wheel)
        msg.slip = float(slip)
        msg.friction = float(mu)
        msg.window_fill = self.pipeline.window_fill(est.wheel)
        msg.rejected = self.pipeline.rejected(est.wheel)
        msg.status = est.status
        self._pub.publish(msg)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run ebrake_estimator estimator_node``; SIGINT, SIGTERM or SIGHUP stop it with status 0."""
    # A crash in native code (rcl, DDS, the MC-dropout kernel) then leaves the Python stacks of every thread in the log.
    faulthandler.enable()
    sys.exit(run_node(EstimatorNode, EstimatorNode.spin_roll, "estimator", args, (*STARTUP_ERRORS, ArtifactError)))


if __name__ == "__main__":
    main()
