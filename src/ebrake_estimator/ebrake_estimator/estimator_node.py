"""ROS 2 node ``estimator``: online optimal-slip estimate with MC-dropout uncertainty, per wheel.

Thin shell around :class:`ebrake_estimator.pipeline.EstimatorPipeline` (the same object the
in-process closed loop runs): it pairs ``/ground_speed`` and ``/wheel_states`` of one plant
step, feeds them to the pipeline, and publishes each wheel's ``/friction_estimate`` on the
pipeline's ticks (every ``decimation`` plant steps, i.e. at plant rate / decimation on sim
time).

A missing, corrupt or incompatible model file stops the node at startup with an error naming
the path and the problem (exit status 2). Out-of-range parameters are rejected with the reason.
Bad measurements (NaN, inf, negative or low speed) never reach the network: the pipeline drops
them and counts them, and the count is published in ``FrictionEstimate.rejected``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import rclpy
from ament_index_python.packages import get_package_share_directory
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from ebrake_estimator.artifact import ArtifactError
from ebrake_estimator.baseline import BaselinePredictor
from ebrake_estimator.estimate import SlipEstimate
from ebrake_estimator.pipeline import EstimatorPipeline, EstimatorSettings, load_predictor
from ebrake_msgs.msg import FrictionEstimate, GroundSpeed, WheelStates
from ebrake_sim.aircraft import load_aircraft
from ebrake_sim.sensors import Measurement

KINDS = ("mlp", "baseline")
QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
ESTIMATE_QOS = QoSProfile(
    depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
"""Estimates are latched: a subscription matched a moment after a tick still gets it."""


def _float_param(description: str, low: float, high: float) -> ParameterDescriptor:
    return ParameterDescriptor(
        description=description, floating_point_range=[FloatingPointRange(from_value=low, to_value=high)]
    )


def _int_param(description: str, low: int, high: int) -> ParameterDescriptor:
    return ParameterDescriptor(description=description, integer_range=[IntegerRange(from_value=low, to_value=high)])


class EstimatorNode(Node):
    """Subscribes to the measurements, publishes ``/friction_estimate`` (one message per wheel per tick)."""

    def __init__(self) -> None:
        super().__init__("estimator")
        defaults = EstimatorSettings()
        p = self.declare_parameter
        kind = p("kind", "mlp", ParameterDescriptor(description=f"estimator: one of {KINDS}")).value
        model_path = p(
            "model_path", "", ParameterDescriptor(description="trained artifact (.pt); empty: the package's model")
        ).value
        samples = p("samples", defaults.samples, _int_param("MC-dropout passes S, 1", 2, 100_000)).value
        window = p("window", defaults.window, _int_param("pairs n per window (must match the model), 1", 1, 1000)).value
        decimation = p(
            "decimation", defaults.decimation, _int_param("estimate every N plant steps (rate on sim time), 1", 1, 1000)
        ).value
        seed = p("seed", 0, _int_param("seed of the MC-dropout masks, 1", 0, 2**31 - 1)).value
        degraded = p(
            "degraded_threshold",
            defaults.degraded_threshold,
            _float_param("normalized sigma above which the estimate is DEGRADED, 1", 0.0, 10.0),
        ).value
        stale = p(
            "stale_time", defaults.stale_time, _float_param("age of the newest pair beyond which STALE, s", 0.0, 10.0)
        ).value
        aircraft_file = p(
            "aircraft_file", "", ParameterDescriptor(description="aircraft YAML for the load model; empty: P180")
        ).value
        if kind not in KINDS:
            raise ValueError(f"parameter kind must be one of {KINDS}, got {kind!r}")
        settings = EstimatorSettings(
            decimation=decimation, window=window, samples=samples, degraded_threshold=degraded, stale_time=stale
        )
        if kind == "mlp":
            share = Path(get_package_share_directory("ebrake_estimator"))
            path = Path(model_path) if model_path else share / "models" / "slip_mlp.pt"
            predictor = load_predictor(path, samples=samples, window=window)
        else:
            predictor = BaselinePredictor(window=window, samples=samples)
        self.pipeline = EstimatorPipeline(predictor, load_aircraft(aircraft_file or None), settings)
        # The first prediction pays for lazy allocations (~0.1 s); pay it now, not at the first tick of the roll.
        predictor.predict(np.full(2 * window, 0.05))
        self.pipeline.reset(seed)
        self._speed: GroundSpeed | None = None
        self._wheels: WheelStates | None = None
        self._out = [FrictionEstimate(), FrictionEstimate()]
        for i, msg in enumerate(self._out):
            msg.wheel = i
            msg.window_size = window
            msg.samples = samples
        self._pub = self.create_publisher(FrictionEstimate, "/friction_estimate", ESTIMATE_QOS)
        self.create_subscription(GroundSpeed, "/ground_speed", self._on_speed, QOS)
        self.create_subscription(WheelStates, "/wheel_states", self._on_wheels, QOS)
        self.get_logger().info(
            f"estimator {kind}: S={samples}, n={window}, every {decimation} steps, model "
            f"{path if kind == 'mlp' else '(baseline, no uncertainty: sigma = 0)'}"
        )

    def _on_speed(self, msg: GroundSpeed) -> None:
        self._speed = msg
        self._pair()

    def _on_wheels(self, msg: WheelStates) -> None:
        self._wheels = msg
        self._pair()

    def _pair(self) -> None:
        """Feed the pipeline once both measurements of the same step are in (they arrive in either order)."""
        speed, wheels = self._speed, self._wheels
        if speed is None or wheels is None or speed.step != wheels.step:
            return
        self._speed = self._wheels = None
        stamp = wheels.header.stamp
        measurement = Measurement(
            step=wheels.step,
            time=stamp.sec + 1e-9 * stamp.nanosec,
            speed=speed.speed,
            wheel_rates=(float(wheels.angular_rate[0]), float(wheels.angular_rate[1])),
            torques=(float(wheels.brake_torque[0]), float(wheels.brake_torque[1])),
        )
        for estimate in self.pipeline.update(measurement):
            self._publish(estimate)

    def _publish(self, est: SlipEstimate) -> None:
        msg = self._out[est.wheel]
        msg.header.stamp.sec = int(est.time)
        msg.header.stamp.nanosec = int(round((est.time - int(est.time)) * 1e9)) % 1_000_000_000
        msg.step = est.step
        msg.optimal_slip = float(est.optimal_slip)
        msg.sigma = float(est.sigma)
        msg.normalized_sigma = float(est.normalized_sigma)
        slip, mu = self.pipeline.latest_pair(est.wheel)
        msg.slip = float(slip)
        msg.friction = float(mu)
        msg.window_fill = self.pipeline.window_fill(est.wheel)
        msg.rejected = self.pipeline.rejected(est.wheel)
        msg.status = est.status
        self._pub.publish(msg)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run ebrake_estimator estimator_node``."""
    rclpy.init(args=args)
    node = None
    try:
        node = EstimatorNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ArtifactError, ValueError, FileNotFoundError) as exc:
        # Bad model or parameters: say exactly what and stop; there is nothing safe to publish.
        print(f"[estimator] fatal: {exc}", file=sys.stderr)
        sys.exit(2)
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
