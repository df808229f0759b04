"""ROS 2 node ``sim`` around the plant: publishes the sensors, the ground truth and /clock; takes brake commands.

Lockstep (deterministic: step k waits for the command answering k, however late) or wall clock (one period
of wall time per step, :class:`~ebrake_sim.skip_ahead.SkipAheadSchedule`). Which command is applied is
:class:`~ebrake_sim.command_gate.CommandGate`'s; the parameters are :mod:`ebrake_sim.sim_parameters`. The
protocol, the start-up and end-of-roll waits and the exit statuses: docs/sim.md, "The node".
"""

from __future__ import annotations

import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from ebrake_common.log_throttle import LogThrottle
from ebrake_common.plant_step import StepClock
from ebrake_common.ros.input_guard import DIAGNOSTICS_TOPIC, InputGuard, guard_parameters
from ebrake_common.ros.shutdown import run_node
from ebrake_common.ros.startup_parameters import declare_table
from ebrake_common.ros.wait_set import SubscriptionWaiter
from ebrake_common.stall import STALL_EXIT, stall_message
from ebrake_msgs.msg import BrakeCommand, GroundSpeed, GroundTruth, SimStatus, WheelStates
from ebrake_sim.command_gate import CommandGate
from ebrake_sim.landing import REASON_STOPPED
from ebrake_sim.sim_parameters import PARAMETERS, plant_from_parameters
from ebrake_sim.skip_ahead import SkipAheadSchedule
from ebrake_sim.step_messages import StepMessages, roll_summary
from ebrake_sim.topic_counts import parse_topic_counts

COMMAND_TOPIC = "/brake_command"
QOS_DEPTH = 1000
"""History of every topic: lockstep needs one message per step in flight, the margin covers bursts."""
CLOCK_TOPIC, SPEED_TOPIC, WHEELS_TOPIC, TRUTH_TOPIC, STATUS_TOPIC = SIM_TOPICS = (
    "/clock",
    "/ground_speed",
    "/wheel_states",
    "/ground_truth",
    "/sim_status",
)
"""What the simulator publishes, in the order of the final status's ``topics`` (``/diagnostics`` is shared)."""
SERVICE_EVERY = 256
"""Steps between two turns of the executor (parameter services, graph events) during the roll."""
STATUS_EVERY = 100
"""Steps between two RUNNING /sim_status messages (progress only; the final status is always sent)."""
WALL_CLOCK_PERIOD_S = 0.01
"""Sim time between two /clock messages, s (bounded-wait lockstep sends one every step)."""


class SimNode(Node):
    """The ``ebrake_sim`` node; :meth:`run` simulates the whole roll and returns the exit status.

    Raises
    ------
    ValueError, FileNotFoundError
        Bad parameter values, scenario or aircraft file (the message names the field).
    """

    def __init__(self) -> None:
        super().__init__("sim")
        # The simulator is the clock: it stamps everything with plant time and publishes /clock. A node
        # clock on sim time would follow its own /clock (and each publish cost more subscribed to it, docs/sim.md).
        if self.get_parameter("use_sim_time").value:
            raise ValueError(
                "parameter use_sim_time must be false for the simulator: it is the clock source (it publishes"
                " /clock); set use_sim_time true on the other nodes only"
            )
        p = declare_table(self, PARAMETERS)
        self.plant = plant_from_parameters(p)
        config = self.plant.config
        self._mode = p["mode"]
        self._lockstep_timeout = p["lockstep_timeout"]
        self._stall_timeout = p["stall_timeout"]
        self._start_timeout = p["start_timeout"]
        self._end_ack_timeout = p["end_ack_timeout"]
        self._min_subscribers = p["min_subscribers"]
        self._topic_subscribers = parse_topic_counts(p["min_topic_subscribers"], SIM_TOPICS)
        self._session = p["session"]
        self._max_torque = config.actuator.max_torque
        self.guard = InputGuard(self.get_logger(), "sim: inputs")
        guard_parameters(self, self.guard, lambda name: True, on_reject=self._diagnostics_now)
        self._step_clock = StepClock(config.rate_hz)
        # Per step only where a consumer may learn a step from /clock alone: the controller in bounded-wait
        # lockstep answers steps whose measurements were lost. Otherwise each tick only wakes every use_sim_time node.
        clock_per_step = self._mode == "lockstep" and self._lockstep_timeout > 0.0
        self._clock_every = 1 if clock_per_step else max(1, round(WALL_CLOCK_PERIOD_S * config.rate_hz))

        qos = QoSProfile(depth=QOS_DEPTH, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
        types = (Clock, GroundSpeed, WheelStates, GroundTruth, SimStatus)
        self._topic_publishers = {
            t: self.create_publisher(kind, t, qos) for t, kind in zip(SIM_TOPICS, types, strict=True)
        }
        self._pub_clock, self._pub_speed, self._pub_wheels, self._pub_truth, self._pub_status = (
            self._topic_publishers.values()
        )
        self._published = dict.fromkeys(SIM_TOPICS, 0)
        """Messages published so far per topic: the final status tells a recorder what it must hold."""
        self._every = dict(zip(SIM_TOPICS, (self._clock_every, 1, 1, 1, STATUS_EVERY), strict=True))
        """Steps between two messages per topic (the last step always has one)."""
        self._sub_command = self.create_subscription(BrakeCommand, COMMAND_TOPIC, self._on_command, qos)
        self._pub_diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)

        self._msgs = StepMessages()

        self.gate = CommandGate(self._session, self._mode == "lockstep", self._max_torque, self.plant.command)
        self.missed_steps = 0
        self.schedule: SkipAheadSchedule | None = None
        """Wall-clock mode: the step schedule (deadline misses and slip), set when the roll starts."""
        # One throttle for all per-step warnings (missed, overrun): at most one a second.
        self._warn_throttle = LogThrottle()
        self._executor = SingleThreadedExecutor()
        self._executor.add_node(self)
        # The roll waits on the command subscription alone (see ebrake_common.ros.wait_set for why).
        self._waiter = SubscriptionWaiter(self, [self._sub_command])
        self._waited = 0.0
        self.get_logger().info(
            f"scenario {self.plant.scenario.name!r}, aircraft {self.plant.aircraft.name!r}, mode {self._mode},"
            f" {config.rate_hz:g} Hz, seed {self.plant.seed}, sensor noise {'on' if config.sensor_noise else 'off'}"
        )

    @property
    def deadline_misses(self) -> int:
        """Wall-clock mode: steps that overran their period (0 in lockstep)."""
        return self.schedule.misses if self.schedule is not None else 0

    @property
    def schedule_slip(self) -> float:
        """Wall-clock mode: wall s by which sim time trails wall time after the overruns (0 in lockstep)."""
        return self.schedule.slip if self.schedule is not None else 0.0

    def _on_command(self, msg: BrakeCommand) -> None:
        torque = (float(msg.torque[0]), float(msg.torque[1]))
        rejection = self.gate.offer(self.plant.step_index, msg.step, msg.session, torque)
        if rejection is not None:
            self.guard.reject(COMMAND_TOPIC, *rejection)

    def _wait_commands(self, timeout: float) -> None:
        """Block up to ``timeout`` wall seconds for /brake_command messages, then handle them.

        Raises
        ------
        ExternalShutdownException
            If the context was shut down (SIGINT) while waiting.
        """
        start = time.monotonic()
        self._waiter.spin_once(timeout)
        self._waited += time.monotonic() - start

    def _publish_step(self, state: int) -> None:
        plant, msgs, published = self.plant, self._msgs, self._published
        k = plant.step_index
        ns = self._step_clock.stamp_ns(k)
        m = plant.measure()
        if k % self._clock_every == 0 or state != SimStatus.STATE_RUNNING:
            self._pub_clock.publish(msgs.clock(ns))
            published[CLOCK_TOPIC] += 1
        self._pub_speed.publish(msgs.speed(k, ns, m))
        published[SPEED_TOPIC] += 1
        self._pub_wheels.publish(msgs.wheels(k, ns, m))
        published[WHEELS_TOPIC] += 1
        self._pub_truth.publish(msgs.truth(k, ns, plant.truth(), plant.segment))
        published[TRUTH_TOPIC] += 1
        if state != SimStatus.STATE_RUNNING or k % STATUS_EVERY == 0:
            self._publish_status(state, ns)

    def _publish_status(self, state: int, ns: int) -> None:
        status = self._msgs.status(ns, state, self.plant, self.missed_steps, self.gate.rejected, self.deadline_misses)
        self._published[STATUS_TOPIC] += 1
        if state != SimStatus.STATE_RUNNING:
            # What a recording of the roll must hold, this message included.
            status.topics = [self._topic_publishers[t].topic_name for t in SIM_TOPICS]  # as remapped
            status.published = [self._published[t] for t in SIM_TOPICS]
            status.every = [self._every[t] for t in SIM_TOPICS]
        self._pub_status.publish(status)
        self._publish_diagnostics(ns)

    def _publish_diagnostics(self, ns: int) -> None:
        gate = self.gate
        extra = {"missed_steps": self.missed_steps, "stale_commands": gate.stale}
        extra["foreign_commands"] = gate.foreign
        extra["early_commands"] = gate.early_applied
        extra["deadline_misses"] = self.deadline_misses
        extra["schedule_slip_s"] = round(self.schedule_slip, 6)
        self._pub_diag.publish(self.guard.diagnostics(ns, extra))

    def _diagnostics_now(self) -> None:
        """/diagnostics now, stamped with the plant's step (a parameter was rejected between steps)."""
        self._publish_diagnostics(self._step_clock.stamp_ns(self.plant.step_index))

    def _wait_for_graph(self) -> bool:
        """Wait (bounded) for the controller and the listeners; True once they are there."""
        deadline = time.monotonic() + self._start_timeout
        need = self._min_subscribers
        pubs = self._topic_publishers

        def ready() -> bool:
            return (
                self._pub_wheels.get_subscription_count() >= need
                and self._pub_speed.get_subscription_count() >= need
                and (need == 0 or self._sub_command.get_publisher_count() >= 1)
                and all(pubs[t].get_subscription_count() >= n for t, n in self._topic_subscribers.items())
            )

        while not ready():
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                return False
            self._executor.spin_once(timeout_sec=min(remaining, 0.05))
        return True

    def destroy_node(self) -> None:
        """Release the executor and the lockstep wait set first, then the node (see ``SubscriptionWaiter.destroy``)."""
        self._executor.shutdown()
        self._waiter.destroy()
        super().destroy_node()

    def _await_acknowledged(self) -> None:
        """Linger, at most ``end_ack_timeout`` wall s, until every reliable subscriber has acknowledged the roll.

        What a reader has not acknowledged is resent from this process's writer histories, only while it lives
        (docs/sim.md, "End"); the topics still unacknowledged at the bound are named in the log.
        """
        deadline = time.monotonic() + self._end_ack_timeout
        late = []
        for pub in self._topic_publishers.values():
            left = max(deadline - time.monotonic(), 0.0)
            if not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                late.append(pub.topic_name)
        if late:
            self.get_logger().warning(
                f"end of the roll not acknowledged by every subscriber within {self._end_ack_timeout} s on"
                f" {', '.join(late)} (a reader gone or far behind: it may miss the last steps)"
            )

    def run(self) -> int:
        """Simulate the roll to its end; returns the process exit status."""
        if not self._wait_for_graph():
            detail = (
                f"{self._pub_wheels.get_subscription_count()} subscriber(s) on /wheel_states (need"
                f" {self._min_subscribers}), {self._pub_speed.get_subscription_count()} on /ground_speed (need"
                f" {self._min_subscribers}), {self._sub_command.get_publisher_count()} publisher(s) on"
                " /brake_command (need 1)"
            )
            for topic, n in self._topic_subscribers.items():
                matched = self._topic_publishers[topic].get_subscription_count()
                detail += f", {matched} subscriber(s) on {topic} (need {n})"
            if self._mode == "lockstep":
                self.get_logger().error(f"graph incomplete after start_timeout = {self._start_timeout} s: {detail}")
                return 1
            self.get_logger().warning(f"starting without the full graph after {self._start_timeout} s: {detail}")
        start = time.monotonic()
        if self._mode == "lockstep":
            if not self._run_lockstep():
                return STALL_EXIT
        else:
            self._run_wall_clock(start)
        wall = time.monotonic() - start
        busy = wall - self._waited
        plant = self.plant
        state = SimStatus.STATE_FINISHED if plant.reason == REASON_STOPPED else SimStatus.STATE_ABORTED
        self._publish_step(state)
        self._await_acknowledged()
        gate = self.gate
        counts = {"missed": self.missed_steps, "rejected": gate.rejected, "stale": gate.stale, "foreign": gate.foreign}
        counts.update(early=gate.early_applied, deadline_misses=self.deadline_misses)
        published = {self._topic_publishers[t].topic_name: n for t, n in self._published.items()}
        self.get_logger().info(roll_summary(plant, wall, busy, counts, self.schedule_slip, published))
        return 1 if plant.reason not in (REASON_STOPPED, "max_time") else 0

    def _run_lockstep(self) -> bool:
        """Run the roll in lockstep; False if the graph stalled (logged, naming the node)."""
        plant = self.plant
        hold = self._lockstep_timeout > 0.0
        timeout = self._lockstep_timeout if hold else self._stall_timeout
        running = SimStatus.STATE_RUNNING
        gate = self.gate
        while not plant.finished:
            self._publish_step(running)
            if (rejection := gate.start_step(plant.step_index)) is not None:
                self.guard.reject(COMMAND_TOPIC, *rejection)
            deadline = time.monotonic() + timeout
            while not gate.answered:
                remaining = deadline - time.monotonic()
                if remaining <= 0.0:
                    if not hold:
                        publishers = [i.node_name for i in self.get_publishers_info_by_topic(COMMAND_TOPIC)]
                        self.get_logger().error(
                            stall_message(plant.step_index, [COMMAND_TOPIC], publishers, self._stall_timeout)
                        )
                        return False
                    self.missed_steps += 1
                    if self._warn_throttle.allow():
                        self.get_logger().warning(
                            f"step {plant.step_index}: no brake command within {timeout} s, holding"
                            f" {gate.valid} ({self.missed_steps} missed so far)"
                        )
                    break
                self._wait_commands(remaining)
            plant.step(gate.valid)
            if plant.step_index % SERVICE_EVERY == 0:
                self._executor.spin_once(timeout_sec=0.0)
        return True

    def _run_wall_clock(self, start: float) -> None:
        plant, dt = self.plant, self.plant.dt
        running = SimStatus.STATE_RUNNING
        schedule = self.schedule = SkipAheadSchedule(dt, start)
        while not plant.finished:
            self._publish_step(running)
            now, misses = time.monotonic(), schedule.misses
            wait = schedule.wait(now)
            if wait > 0.0:
                # Commands arriving until the end of this period answer it. Sleeping to the end and
                # then taking them costs one wake-up a step, not one per command plus a wait-set turn.
                time.sleep(wait)
                self._waited += time.monotonic() - now
            elif schedule.misses > misses and self._warn_throttle.allow():
                self.get_logger().warning(
                    f"step {plant.step_index} overran its {dt * 1e3:g} ms period by {schedule.last_overrun * 1e3:.3f}"
                    f" ms ({schedule.misses} misses, schedule slip {schedule.slip:.3f} s so far)"
                )
            self._waiter.poll()
            plant.step(self.gate.valid)
            schedule.advance()
            if plant.step_index % SERVICE_EVERY == 0:
                self._executor.spin_once(timeout_sec=0.0)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run ebrake_sim sim_node``; SIGINT, SIGTERM or SIGHUP stop it with status 0."""
    sys.exit(run_node(SimNode, SimNode.run, "sim", args))


if __name__ == "__main__":
    main()
