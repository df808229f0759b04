"""ROS 2 node ``controller``: sliding mode anti-skid, one /brake_command per plant step.

Wires parameters and topics to :class:`~ebrake_controller.controller.Controller` (the object the
in-process loop runs) and to the pure step logic: :mod:`~ebrake_controller.step_assembly` (which
step is answered when), :mod:`~ebrake_controller.timeliness` (how long a missing input is waited
for), :mod:`~ebrake_controller.estimate_check` and :mod:`~ebrake_controller.truth_buffer` (what
an estimate or a ground truth must be). The protocol: docs/nodes.md, "controller_node".
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from ebrake_common.actuator import load_actuator
from ebrake_common.aircraft import load_aircraft
from ebrake_common.log_throttle import LogThrottle
from ebrake_common.measurement import Measurement
from ebrake_common.plant_step import StepClock
from ebrake_common.ros.clock_guard import clock_problem, guard_time_source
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
from ebrake_common.ros.shutdown import run_node
from ebrake_common.ros.startup_parameters import declare_table
from ebrake_common.ros.wait_set import SubscriptionWaiter
from ebrake_common.stall import STALL_EXIT, stall_message
from ebrake_controller.controller import Controller
from ebrake_controller.estimate_check import EstimateCheck
from ebrake_controller.node_parameters import (
    NODE_PARAMETERS,
    NodeParameters,
    core_parameter_table,
    node_parameter_table,
)
from ebrake_controller.parameters import PARAMETERS, config_from_parameters, read_parameters
from ebrake_controller.setpoint import ESTIMATE_POLICIES
from ebrake_controller.step_assembly import PendingStep, StepAssembly
from ebrake_controller.timeliness import InputTimeliness
from ebrake_controller.topics import CLOCK, ESTIMATES, SPEED, TRUTH, WHEELS
from ebrake_controller.truth_buffer import TruthBuffer
from ebrake_estimator.estimate import SlipEstimate
from ebrake_msgs.msg import BrakeCommand, FrictionEstimate, GroundSpeed, GroundTruth, WheelStates

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
ESTIMATE_QOS = QoSProfile(
    depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
"""Estimates are latched: a subscription matched a moment after a tick still gets it."""
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
"""Only the newest /clock tick matters. Best effort, as rclpy's own /clock reader in this process: a reliable
reader would add to the simulator's publish. In lockstep a tick is in flight alone; one lost on the host would
cost that step a lockstep_timeout."""
SERVICE_EVERY = 200
"""Loop turns between two executor turns (parameter services, graph events)."""
IDLE_WAIT_S = 0.05
"""Longest wait per loop turn when nothing is pending, wall s (bounds the reaction to SIGINT)."""
DIAGNOSTICS_EVERY = 100
"""Answered steps between two /diagnostics messages; one also follows a new rejection (>= 10 steps apart)."""
DIAGNOSTICS_MIN_GAP = 10
STARTUP_ONLY = frozenset(NODE_PARAMETERS) | {"use_sim_time"}


def _step_of(msg: GroundSpeed | WheelStates) -> int:
    return msg.step


class ControllerNode(Node):
    """Subscribes to measurements, estimates (and ground truth for ``oracle``); publishes ``/brake_command``."""

    def __init__(self, parameter_overrides: list[Parameter] | None = None) -> None:
        super().__init__(
            "controller", parameter_overrides=parameter_overrides, automatically_declare_parameters_from_overrides=False
        )
        # The core's parameters may change at runtime (reconfigure); the node's own are read once.
        declare_table(self, core_parameter_table(read_parameters()), read_only=False)
        own = declare_table(self, node_parameter_table())
        self._limits = declare_limits(self, read_only=True)
        params = NodeParameters(**own)
        self._decimation, self._lockstep, self._waits = params.decimation, params.lockstep, params.waits()
        self._command_readers = params.command_readers
        self._step_clock = StepClock(params.rate_hz)
        aircraft_file = params.aircraft_file or None
        values = {name: self.get_parameter(name).value for name in PARAMETERS}
        self.core = Controller(
            config_from_parameters(values), load_aircraft(aircraft_file), load_actuator(aircraft_file)
        )
        self._oracle = self.core.config.setpoint.policy == "oracle"  # fixed at startup (_on_set_parameters)
        self.guard = InputGuard(self.get_logger(), "controller: inputs")
        guard_parameters(
            self, self.guard, lambda name: name in STARTUP_ONLY or name.startswith("limits."), self._diagnostics_now
        )
        self.add_on_set_parameters_callback(self._on_set_parameters)
        guard_time_source(self, self.guard, on_reject=self._diagnostics_now)
        reach = params.reach()
        self._estimate_check = EstimateCheck(self._step_clock, self._decimation)
        self._truth = TruthBuffer(reach)
        self._steps = StepAssembly(
            reach, self._step_clock.time, self._decimation, self._lockstep, self._estimate_check, self._truth,
            self._answer,
        )  # fmt: skip
        self._timeliness = InputTimeliness(self._waits, self._decimation)
        self.unmeasured_answers = 0
        self._estimates: list[SlipEstimate] = []
        self._msg = BrakeCommand(session=params.session)
        self._log_throttle = LogThrottle()
        self._diag_step, self._diag_total = -DIAGNOSTICS_EVERY, -1
        self._pub = None  # created once the inputs are matched (see wait_for_inputs)
        self._pub_diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self._queued: list[GroundSpeed | WheelStates | FrictionEstimate] = []
        # Wall-clock: the step inputs are queued as taken and handed on per batch (see _take_queued).
        queue = self._queued.append
        on_speed, on_wheels, on_estimate = (
            (self._on_speed, self._on_wheels, self._on_estimate) if self._lockstep else (queue, queue, queue)
        )
        subs = [
            self.create_subscription(GroundSpeed, SPEED, on_speed, QOS),
            self.create_subscription(WheelStates, WHEELS, on_wheels, QOS),
            self.create_subscription(FrictionEstimate, ESTIMATES, on_estimate, ESTIMATE_QOS),
        ]
        if self._oracle:
            # Only the oracle reads the truth; the other policies skip 1 kHz of messages they would drop.
            subs.append(self.create_subscription(GroundTruth, TRUTH, self._on_truth, QOS))
        self._subs = subs
        self._clock_sub = self.create_subscription(Clock, CLOCK, self._on_clock, CLOCK_QOS)
        self.waiter = SubscriptionWaiter(self, subs)
        # Last in the list: a batch's measurements are handled before the tick they answer.
        self.clock_waiter = SubscriptionWaiter(self, [*subs, self._clock_sub])
        self._executor: SingleThreadedExecutor | None = None
        self.get_logger().info(
            f"controller: policy {self.core.config.setpoint.policy}, "
            f"{'lockstep' if self._lockstep else 'no waiting'}, estimator tick every {self._decimation} steps,"
            f" {self._step_clock.rate_hz:g} Hz"
        )

    @property
    def _pending(self) -> PendingStep | None:
        """The step being assembled (None: none)."""
        return self._steps.pending

    @property
    def skipped_steps(self) -> int:
        """Wall-clock mode: steps skipped unanswered behind a backlog."""
        return self._steps.skipped

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        values = {name: self.get_parameter(name).value for name in PARAMETERS}
        names = [p.name for p in params]
        for param in params:
            if param.name in PARAMETERS:
                values[param.name] = param.value
        if (values["policy"] == "oracle") != self._oracle:
            self.guard.reject("parameter", "policy", values["policy"], "oracle can only be chosen at startup")
            self._diagnostics_now()
            return SetParametersResult(successful=False, reason="policy oracle can only be chosen at startup")
        try:
            config = config_from_parameters(values)
        except (ValueError, TypeError) as exc:
            changed = {p.name: p.value for p in params if p.name in PARAMETERS}
            value = next(iter(changed.values())) if len(changed) == 1 else changed
            self.guard.reject("parameter", ",".join(names), value, str(exc))
            self._diagnostics_now()
            return SetParametersResult(successful=False, reason=str(exc))
        self.core.reconfigure(config)
        return SetParametersResult(successful=True)

    def _accept(self, topic: str, msg: GroundSpeed | WheelStates) -> tuple[PendingStep | None, bool]:
        """The pending step a measurement belongs to (None: rejected) and whether its values may be used."""
        if frame_id_problem(self.guard, topic, msg):
            return None, False
        k, stamp = msg.step, msg.header.stamp
        why = self._step_clock.stamp_problem(k, stamp.sec, stamp.nanosec)
        if why is not None:
            self.guard.reject(topic, "header.stamp", stamp_seconds(stamp), why, k)
            return self._steps.admit_misstamped(topic, k), False
        if (why := self._steps.admit(topic, k)) is not None:
            self.guard.reject(topic, "step", k, why, k)
            return None, False
        return self._steps.pending, True

    def _on_speed(self, msg: GroundSpeed) -> None:
        pending, usable = self._accept(SPEED, msg)
        if pending is None:
            return
        speed = checked_speed(self.guard, self._limits, SPEED, msg) if usable else math.nan
        pending.speed, pending.have_speed = speed, True

    def _on_wheels(self, msg: WheelStates) -> None:
        pending, usable = self._accept(WHEELS, msg)
        if pending is None:
            return
        nan_pair = (math.nan, math.nan)
        pending.rates, pending.torques = (
            checked_wheels(self.guard, self._limits, WHEELS, msg) if usable else (nan_pair, nan_pair)
        )
        pending.have_wheels = True

    def _on_estimate(self, msg: FrictionEstimate) -> None:
        max_age = self.core.config.setpoint.max_estimate_age
        estimate, rejection = self._estimate_check.check(msg, self._steps.newest_measured, max_age)
        if rejection is not None:
            self.guard.reject(ESTIMATES, *rejection, msg.step)
        if estimate is not None:
            self._estimates.append(estimate)

    def _on_truth(self, msg: GroundTruth) -> None:
        k, stamp = msg.step, msg.header.stamp
        if (why := self._step_clock.stamp_problem(k, stamp.sec, stamp.nanosec)) is not None:
            self.guard.reject(TRUTH, "header.stamp", stamp_seconds(stamp), why, k)
            return
        slip = (float(msg.optimal_slip[0]), float(msg.optimal_slip[1]))
        if (rejection := self._truth.offer(k, slip, self._steps.answered)) is not None:
            self.guard.reject(TRUTH, *rejection, k)

    def _on_clock(self, msg: Clock) -> None:
        stamp = msg.clock
        t = stamp_seconds(stamp)
        if (why := clock_problem(msg)) is not None:
            self.guard.reject(CLOCK, "clock", t, why)
            return
        k = round(self._step_clock.rate_hz * t)
        why = self._step_clock.stamp_problem(k, stamp.sec, stamp.nanosec) or self._steps.announce(k, t)
        if why is not None:
            self.guard.reject(CLOCK, "clock", t, f"not the time of a plant step: {why}", k)

    def _take_queued(self) -> None:
        """Wall-clock mode: hand the inputs taken since the last call on, skipping a backlog (``skip_backlog``)."""
        queued = self._queued.copy()
        self._queued.clear()  # in place: the subscriptions' callbacks append to this list
        measured = [m for m in queued if not isinstance(m, FrictionEstimate)]
        problem = self._step_clock.stamp_problem
        stamped = [m for m in measured if problem(m.step, m.header.stamp.sec, m.header.stamp.nanosec) is None]
        first = self._steps.skip_backlog(
            {m.step for m in stamped if type(m) is GroundSpeed},
            {m.step for m in stamped if type(m) is WheelStates},
            (m.step for m in measured),
        )
        if first >= 0:
            measured = [m for m in measured if m.step >= first]
        # In step order (stable: a topic's duplicates keep theirs): the waiter takes one topic's queue before the
        # next's, and a newer step's first message would answer the step before it with its second still queued.
        measured.sort(key=_step_of)
        for msg in measured:
            (self._on_wheels if isinstance(msg, WheelStates) else self._on_speed)(msg)
        for msg in queued:
            if isinstance(msg, FrictionEstimate):
                self._on_estimate(msg)

    def _missing(self, pending: PendingStep) -> list[str]:
        """The inputs of ``pending`` that have not arrived (topic names)."""
        return self._steps.missing(pending, self.core.config.setpoint.policy)

    def _answer(self) -> None:
        pending = self._steps.take()
        if pending is None:
            return
        k = pending.step
        missing = self._missing(pending)
        timeliness = self._timeliness
        if missing or not timeliness.all_timely:
            for topic, timely in timeliness.update(k, missing):
                if timely and self._log_throttle.allow("in time " + topic):
                    self.get_logger().info(f"step {k}: {topic} in time again")
                elif not timely and self._log_throttle.allow("late " + topic):
                    self.get_logger().warning(
                        f"step {k}: no {topic} in time; answering without it and waiting at most"
                        f" {self._waits.lost_input_wait:g} s for it until it comes in time again"
                        f" ({timeliness.timeouts[topic]} times so far)"
                    )
            if not (pending.have_speed or pending.have_wheels):
                self.unmeasured_answers += 1
                if self._log_throttle.allow("unmeasured"):
                    self.get_logger().warning(
                        f"step {k}: announced on {CLOCK}, no {SPEED} or {WHEELS} came: answered without measurements"
                        f" (anti-skid holds for measurement_timeout, then releases to the pilot's demand);"
                        f" {self.unmeasured_answers} such steps so far"
                    )
        measurement = Measurement(k, pending.time, pending.speed, pending.rates, pending.torques)
        out = self.core.command(measurement, self._estimates, self._truth.take(k) if self._oracle else None)
        self._estimates.clear()
        # One message object, its fixed-size arrays written in place (assigning a list builds a new numpy array).
        msg, stamp = self._msg, self._msg.header.stamp
        stamp.sec = int(pending.time)
        stamp.nanosec = int(round((pending.time - int(pending.time)) * 1e9)) % 1_000_000_000
        msg.step = k
        msg.torque[0], msg.torque[1] = out.torque
        msg.pilot_demand = float(out.pilot_demand)
        msg.slip_setpoint[0], msg.slip_setpoint[1] = out.slip_setpoint
        msg.mode[0], msg.mode[1] = out.mode
        msg.status = self._status(k, out.status)
        self._pub.publish(msg)
        guard = self.guard
        if k % DIAGNOSTICS_EVERY == 0 or (
            guard.total != self._diag_total and k - self._diag_step >= DIAGNOSTICS_MIN_GAP
        ):
            self._publish_diagnostics(k)

    def _status(self, step: int, core_status: str) -> str:
        """The core's reasons, plus a recent input rejection and the inputs not waited for in full."""
        guard, all_timely = self.guard, self._timeliness.all_timely
        recent = guard.last_step >= 0 and step - guard.last_step <= (
            self.core.config.setpoint.max_estimate_age * self._step_clock.rate_hz
        )
        if all_timely and not recent:
            return core_status
        notes = [f"input rejected at step {guard.last_step}: {guard.last}"] if recent else []
        if not all_timely:
            notes.append(self._timeliness.note())
        return core_status + "; " + "; ".join(notes)

    def _diagnostics_now(self) -> None:
        """/diagnostics now, stamped with the last answered step (a parameter was rejected between steps)."""
        self._publish_diagnostics(max(self._steps.answered, 0))

    def _publish_diagnostics(self, step: int) -> None:
        self._diag_step, self._diag_total = step, self.guard.total
        extra = {
            "answered_step": step,
            "answered without measurements": self.unmeasured_answers,
            "skipped steps (backlog)": self.skipped_steps,
        }
        extra.update({f"timeouts {topic}": n for topic, n in self._timeliness.timeouts.items()})
        extra.update({f"in_time {topic}": timely for topic, timely in self._timeliness.timely.items()})
        self._pub_diag.publish(self.guard.diagnostics(self._step_clock.stamp_ns(step), extra))

    def wait_for_inputs(self, executor: SingleThreadedExecutor) -> None:
        """Create /brake_command only once every input this policy needs, and /clock, has a matched publisher.

        The simulator starts the roll when it sees a publisher on /brake_command, so this
        makes "the controller is there" mean "the controller hears its inputs": no message of
        step 0 is lost to discovery. Then, in strict lockstep, wait until ``command_readers`` readers
        have matched /brake_command. Both bounded by 20 x max(``input_wait``, 0.5) wall seconds;
        after that the node starts anyway and what is missing ages into fallback or release.
        """
        policy = self.core.config.setpoint.policy
        needed = self._subs[:2] + ([self._subs[2]] if policy in ESTIMATE_POLICIES else [])
        needed += [self._subs[3]] if self._oracle else []
        needed.append(self._clock_sub)
        self._spin_until(
            executor,
            lambda: all(sub.get_publisher_count() > 0 for sub in needed),
            lambda: f"starting without publishers on {[s.topic_name for s in needed if s.get_publisher_count() == 0]}",
        )
        self._pub = pub = self.create_publisher(BrakeCommand, "/brake_command", QOS)
        # A volatile reader matched after a command was sent never gets it, and in strict lockstep the simulator
        # waits for the first answer anyway: hold it until the readers (the simulator, a recorder) have matched.
        readers = self._command_readers if self._waits.strict else 0
        self._spin_until(
            executor,
            lambda: pub.get_subscription_count() >= readers,
            lambda: f"answering with {pub.get_subscription_count()} of {readers} /brake_command readers",
        )

    def _spin_until(self, executor: SingleThreadedExecutor, done: Callable[[], bool], late: Callable[[], str]) -> None:
        """Turn ``executor`` until ``done()``, at most 20 x max(``input_wait``, 0.5) wall s; then log ``late()``."""
        deadline = time.monotonic() + 20 * max(self._waits.input_wait, 0.5)
        while rclpy.ok() and not done():
            if time.monotonic() > deadline:
                self.get_logger().warning(late())
                break
            executor.spin_once(timeout_sec=0.02)

    def destroy_node(self) -> None:
        """Release the executor and the lockstep wait sets first, then the node (see ``SubscriptionWaiter.destroy``)."""
        if self._executor is not None:
            self._executor.shutdown()
        self.waiter.destroy()
        self.clock_waiter.destroy()
        super().destroy_node()

    def _stall(self, pending: PendingStep, missing: list[str]) -> None:
        """Strict lockstep: an input did not come within stall_timeout; log who publishes it and exit STALL_EXIT.

        Raises
        ------
        SystemExit
            Always, with ``STALL_EXIT`` (the node's ``finally`` still releases it).
        """
        publishers = [info.node_name for topic in missing for info in self.get_publishers_info_by_topic(topic)]
        self.get_logger().error(stall_message(pending.step, missing, publishers, self._waits.stall_timeout))
        raise SystemExit(STALL_EXIT)

    def spin_roll(self) -> None:
        """The node's loop: wait on the inputs, answer each step once complete or waited out.

        A turn that ends with nothing pending (idle, or a stray message) also reads the newest
        /clock tick: a step the plant announced but whose measurements did not come is then
        assembled without them and answered once waited out.
        """
        executor = self._executor = SingleThreadedExecutor()
        executor.add_node(self)
        self.wait_for_inputs(executor)
        steps, timeliness = self._steps, self._timeliness
        turns = 0
        while rclpy.ok():
            if self._queued:
                self._take_queued()  # what the executor dispatched: before this turn's wait
            pending = steps.pending
            if pending is None:
                timeout = IDLE_WAIT_S
            else:
                deadline = timeliness.deadline(pending.created, self._missing(pending))
                timeout = max(0.0, min(IDLE_WAIT_S, deadline - time.monotonic()))
            if timeliness.measurements_lost:
                self.clock_waiter.spin_once(timeout)
            else:
                self.waiter.spin_once(timeout)
                if self._queued:
                    self._take_queued()
                if steps.pending is None:
                    self.clock_waiter.take_all()
            if self._queued:
                self._take_queued()
            pending = steps.pending or steps.from_tick()
            if pending is not None:
                missing = self._missing(pending)
                if not missing:
                    self._answer()
                elif time.monotonic() >= timeliness.deadline(pending.created, missing):
                    if self._waits.strict:
                        self._stall(pending, missing)
                    self._answer()
            turns += 1
            if turns % SERVICE_EVERY == 0 or pending is None:
                executor.spin_once(timeout_sec=0.0)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run ebrake_controller controller_node``; SIGINT, SIGTERM or SIGHUP: status 0."""
    sys.exit(run_node(ControllerNode, ControllerNode.spin_roll, "controller", args))


if __name__ == "__main__":
    main()
