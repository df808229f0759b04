"""ROS 2 node ``controller``: sliding mode anti-skid, one /brake_command per plant step.

Thin shell around :class:`ebrake_controller.controller.Controller` (the object the
in-process closed loop runs). For plant step k it waits, bounded by ``input_wait`` wall
seconds, until it has

- both measurements of step k (``/ground_speed`` and ``/wheel_states``),
- for the ``mlp`` and ``uncertainty_aware`` policies, the estimates of the estimator's
  latest tick <= k (ticks every ``decimation`` steps, as the estimator node is set),
- for the ``oracle`` policy, ``/ground_truth`` of step k,

then publishes the command answering step k. In lockstep this makes the graph compute what
the in-process loop computes. What did not arrive in time is treated as missing: a missing
measurement part enters the core as NaN (anti-skid holds, then releases to the pilot's
demand after ``measurement_timeout``), a missing estimate ages into the fallback set point.
With ``lockstep: false`` (wall-clock runs) the node never waits.

Parameter updates at runtime are validated as a whole; an out-of-range or wrong-typed value
is rejected with the reason and the running configuration stays.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from ebrake_controller.controller import Controller
from ebrake_controller.parameters import PARAMETERS, config_from_parameters, read_parameters
from ebrake_estimator.estimate import SlipEstimate
from ebrake_msgs.msg import BrakeCommand, FrictionEstimate, GroundSpeed, GroundTruth, WheelStates
from ebrake_sim.actuator import load_actuator
from ebrake_sim.aircraft import load_aircraft
from ebrake_sim.sensors import Measurement
from ebrake_sim.wait_set import SubscriptionWaiter

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
ESTIMATE_QOS = QoSProfile(
    depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
"""Estimates are latched: a subscription matched a moment after a tick still gets it."""
ESTIMATED_POLICIES = ("mlp", "uncertainty_aware")
SERVICE_EVERY = 200
"""Loop turns between two executor turns (parameter services, graph events)."""
IDLE_WAIT_S = 0.05
"""Longest wait per loop turn when nothing is pending, wall s (bounds the reaction to SIGINT)."""


@dataclass
class _Pending:
    """The plant step being assembled."""

    step: int
    time: float
    deadline: float
    speed: float = math.nan
    rates: tuple[float, float] = (math.nan, math.nan)
    torques: tuple[float, float] = (math.nan, math.nan)
    have_speed: bool = False
    have_wheels: bool = False


def _stamp_seconds(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


class ControllerNode(Node):
    """Subscribes to measurements, estimates (and ground truth for ``oracle``); publishes ``/brake_command``."""

    def __init__(self) -> None:
        super().__init__("controller", automatically_declare_parameters_from_overrides=False)
        defaults = read_parameters()
        for name, (unit, description) in PARAMETERS.items():
            self.declare_parameter(
                name, defaults[name], ParameterDescriptor(description=f"{description} ({unit or '-'})")
            )
        p = self.declare_parameter
        self._decimation = p(
            "decimation",
            10,
            ParameterDescriptor(
                description="estimator tick spacing in plant steps (match the estimator)",
                integer_range=[IntegerRange(from_value=1, to_value=1000)],
            ),
        ).value
        self._lockstep = p("lockstep", True, ParameterDescriptor(description="wait for each step's inputs")).value
        self._input_wait = p(
            "input_wait",
            0.5,
            ParameterDescriptor(
                description="longest wait for a step's inputs, wall s",
                floating_point_range=[FloatingPointRange(from_value=0.0, to_value=10.0)],
            ),
        ).value
        aircraft_file = p("aircraft_file", "", ParameterDescriptor(description="aircraft YAML; empty: P180")).value
        values = {name: self.get_parameter(name).value for name in PARAMETERS}
        self.core = Controller(
            config_from_parameters(values), load_aircraft(aircraft_file or None), load_actuator(aircraft_file or None)
        )
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._pending: _Pending | None = None
        self._estimates: list[SlipEstimate] = []
        self._newest_tick = [-1, -1]
        self._truth: dict[int, tuple[float, float]] = {}
        self._msg = BrakeCommand()
        self._pub = None  # created once the inputs are matched (see wait_for_inputs)
        subs = [
            self.create_subscription(GroundSpeed, "/ground_speed", self._on_speed, QOS),
            self.create_subscription(WheelStates, "/wheel_states", self._on_wheels, QOS),
            self.create_subscription(FrictionEstimate, "/friction_estimate", self._on_estimate, ESTIMATE_QOS),
        ]
        if self.core.config.setpoint.policy == "oracle":
            # Only the oracle reads the truth; the other policies skip 1 kHz of messages they would drop.
            subs.append(self.create_subscription(GroundTruth, "/ground_truth", self._on_truth, QOS))
        self._subs = subs
        self.waiter = SubscriptionWaiter(self, subs)
        self.get_logger().info(
            f"controller: policy {self.core.config.setpoint.policy}, "
            f"{'lockstep' if self._lockstep else 'no waiting'}, estimator tick every {self._decimation} steps"
        )

    # -- parameters ------------------------------------------------------------------------------------------

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        values = {name: self.get_parameter(name).value for name in PARAMETERS}
        for param in params:
            if param.name in PARAMETERS:
                values[param.name] = param.value
            elif param.name in ("decimation", "lockstep", "input_wait", "aircraft_file", "use_sim_time"):
                return SetParametersResult(successful=False, reason=f"{param.name} is read at startup only")
        if (values["policy"] == "oracle") != (self.core.config.setpoint.policy == "oracle"):
            return SetParametersResult(successful=False, reason="policy oracle can only be chosen at startup")
        try:
            config = config_from_parameters(values)
        except (ValueError, TypeError) as exc:
            self.get_logger().warning(f"rejected parameter update {[p.name for p in params]}: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        self.core.reconfigure(config)
        return SetParametersResult(successful=True)

    # -- inputs ----------------------------------------------------------------------------------------------

    def _step_for(self, step: int, stamp) -> _Pending:
        pending = self._pending
        if pending is not None and pending.step != step:
            if step < pending.step:
                return _Pending(step, math.nan, 0.0)  # an old step: assembled and dropped
            self._answer()  # a newer step started: answer the old one with what it has
            pending = None
        if pending is None:
            wait = self._input_wait if self._lockstep else 0.0
            pending = self._pending = _Pending(step, _stamp_seconds(stamp), time.monotonic() + wait)
        return pending

    def _on_speed(self, msg: GroundSpeed) -> None:
        pending = self._step_for(msg.step, msg.header.stamp)
        pending.speed, pending.have_speed = msg.speed, True

    def _on_wheels(self, msg: WheelStates) -> None:
        pending = self._step_for(msg.step, msg.header.stamp)
        pending.rates = (float(msg.angular_rate[0]), float(msg.angular_rate[1]))
        pending.torques = (float(msg.brake_torque[0]), float(msg.brake_torque[1]))
        pending.have_wheels = True

    def _on_estimate(self, msg: FrictionEstimate) -> None:
        est = SlipEstimate(
            step=msg.step,
            time=_stamp_seconds(msg.header.stamp),
            wheel=msg.wheel,
            optimal_slip=msg.optimal_slip,
            sigma=msg.sigma,
            normalized_sigma=msg.normalized_sigma,
            status=msg.status,
        )
        self._estimates.append(est)
        if msg.wheel in (0, 1):
            self._newest_tick[msg.wheel] = max(self._newest_tick[msg.wheel], msg.step)

    def _on_truth(self, msg: GroundTruth) -> None:
        self._truth[msg.step] = (float(msg.optimal_slip[0]), float(msg.optimal_slip[1]))

    # -- the step --------------------------------------------------------------------------------------------

    def _ready(self, pending: _Pending) -> bool:
        if not (pending.have_speed and pending.have_wheels):
            return False
        policy = self.core.config.setpoint.policy
        if policy in ESTIMATED_POLICIES:
            tick = pending.step - pending.step % self._decimation
            return min(self._newest_tick) >= tick
        if policy == "oracle":
            return pending.step in self._truth
        return True

    def _answer(self) -> None:
        pending, self._pending = self._pending, None
        if pending is None:
            return
        measurement = Measurement(pending.step, pending.time, pending.speed, pending.rates, pending.torques)
        truth = self._truth.pop(pending.step, None)
        for old in [k for k in self._truth if k < pending.step]:
            del self._truth[old]
        out = self.core.command(measurement, self._estimates, truth)
        self._estimates.clear()
        msg = self._msg
        msg.header.stamp.sec = int(pending.time)
        msg.header.stamp.nanosec = int(round((pending.time - int(pending.time)) * 1e9)) % 1_000_000_000
        msg.step = pending.step
        msg.torque[0], msg.torque[1] = out.torque
        msg.pilot_demand = float(out.pilot_demand)
        msg.slip_setpoint[0], msg.slip_setpoint[1] = out.slip_setpoint
        msg.mode = list(out.mode)
        msg.status = out.status
        self._pub.publish(msg)

    def wait_for_inputs(self, executor: SingleThreadedExecutor) -> None:
        """Create /brake_command only once every input this policy needs has a matched publisher.

        The simulator starts the roll when it sees a publisher on /brake_command, so this
        makes "the controller is there" mean "the controller hears its inputs": no message of
        step 0 is lost to discovery. Bounded by ``input_wait`` x 20 wall seconds; after that
        the node starts anyway and what is missing ages into fallback or release.
        """
        policy = self.core.config.setpoint.policy
        needed = self._subs[:2] + ([self._subs[2]] if policy in ESTIMATED_POLICIES else [])
        needed += [self._subs[3]] if policy == "oracle" else []
        deadline = time.monotonic() + 20 * max(self._input_wait, 0.1)
        while rclpy.ok() and any(sub.get_publisher_count() == 0 for sub in needed):
            if time.monotonic() > deadline:
                missing = [sub.topic_name for sub in needed if sub.get_publisher_count() == 0]
                self.get_logger().warning(f"starting without publishers on {missing}")
                break
            executor.spin_once(timeout_sec=0.02)
        self._pub = self.create_publisher(BrakeCommand, "/brake_command", QOS)

    def spin_roll(self) -> None:
        """The node's loop: wait on the inputs, answer each step once complete or waited out."""
        executor = SingleThreadedExecutor()
        executor.add_node(self)
        self.wait_for_inputs(executor)
        turns = 0
        while rclpy.ok():
            pending = self._pending
            timeout = (
                IDLE_WAIT_S if pending is None else max(0.0, min(IDLE_WAIT_S, pending.deadline - time.monotonic()))
            )
            self.waiter.spin_once(timeout)
            pending = self._pending
            if pending is not None and (self._ready(pending) or time.monotonic() >= pending.deadline):
                self._answer()
            turns += 1
            if turns % SERVICE_EVERY == 0 or pending is None:
                executor.spin_once(timeout_sec=0.0)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run ebrake_controller controller_node``."""
    rclpy.init(args=args)
    node = None
    try:
        node = ControllerNode()
        node.spin_roll()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, FileNotFoundError) as exc:
        print(f"[controller] fatal: {exc}", file=sys.stderr)
        sys.exit(2)
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
