"""ROS 2 node around the plant: publishes the sensors, the ground truth and /clock; takes brake commands.

Lockstep mode (deterministic): at step k the node publishes /clock (t_k; see below for how often),
/ground_speed, /wheel_states and /ground_truth for step k (and /sim_status every STATUS_EVERY steps), then waits
for a /brake_command with ``step == k``, however late it is, applies it and integrates to k + 1, so
the roll never depends on the machine's load. If none comes within ``stall_timeout`` wall seconds
the graph has stalled: the node logs which node publishes the commands (:mod:`ebrake_common.stall`)
and exits with ``STALL_EXIT``. Only for fault injection, ``lockstep_timeout`` > 0 bounds the wait
instead and a command that does not come in time is replaced by the last valid one (counted in
``SimStatus.missed_steps``; the run then depends on load). A command with a torque that is NaN, inf, negative or
above the actuator's ``max_torque`` is rejected, with a log line naming the topic, the field and
the value, and the last valid command answers the step (``rejected_commands``); a command
for another step is stale and ignored (counted on ``/diagnostics``), except one at most ``EARLY_STEPS``
ahead, kept until the plant reaches its step (``early_commands``: the controller answered measurements
forged for a future step). Only a command carrying the ``session`` agreed at start-up is considered;
any other is ignored and counted (``foreign_commands``). Every parameter is read at
startup only and declared read-only: a runtime update is refused, logged and counted
(:mod:`ebrake_common.ros.input_guard`).
Before step 0 the node waits up to ``start_timeout`` for a publisher on /brake_command,
``min_subscribers`` subscribers on /wheel_states and /ground_speed and the counts of
``min_topic_subscribers`` on its other topics (:mod:`ebrake_sim.topic_counts`), so nothing of the
first steps is lost to discovery.

Wall-clock mode (real time): each step gets one period dt of wall time; the newest command
received for a step <= k by the end of step k's period is applied. A step whose publishing ends
after its period is a deadline miss (``deadline_misses``) and the schedule skips ahead
(:class:`SkipAheadSchedule`): the late step is applied at once and the next period starts then,
so one late step costs one miss (not a run of them while a fixed schedule catches up) and sim
time falls behind wall time by the overrun, summed in ``schedule_slip`` (wall s, on
``/diagnostics`` and in the final log line).
/clock goes out every ``WALL_CLOCK_PERIOD_S`` of sim time only, as in strict lockstep: the consumers'
ROS time needs no step resolution (every message carries its step and stamp), and each /clock message
wakes every ``use_sim_time`` node. Bounded-wait lockstep (``lockstep_timeout`` > 0) sends it every step,
so that a controller can answer a step whose measurements were lost.

The node stamps every message with plant time t_k = k dt and publishes /clock; it is the
clock, so it refuses to start with ``use_sim_time`` true (its node clock would follow its own
/clock). At the end of the roll the final state and a FINISHED (or ABORTED) SimStatus are
published, the latter with the number of messages published on each topic (``topics``,
``published``, ``every``: what a complete recording holds); the node then lingers, at most
``end_ack_timeout`` wall s, until every reliable subscriber has acknowledged every topic (naming
in the log the topics that were not), and exits with status 0; bad parameters exit with
``STARTUP_EXIT`` (2) after one ``fatal`` line, a missing controller in lockstep or a diverged
integration with status 1, a stalled lockstep graph with ``STALL_EXIT``.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from ebrake_common.aircraft import load_aircraft
from ebrake_common.log_throttle import LogThrottle
from ebrake_common.ros.clock_guard import MAX_TIME_S
from ebrake_common.ros.input_guard import DIAGNOSTICS_TOPIC, InputGuard, StepClock, guard_parameters
from ebrake_common.ros.shutdown import run_node
from ebrake_common.ros.startup_parameters import declare_checked
from ebrake_common.ros.wait_set import SubscriptionWaiter
from ebrake_common.stall import STALL_EXIT, stall_message
from ebrake_msgs.msg import BrakeCommand, GroundSpeed, GroundTruth, SimStatus, WheelStates
from ebrake_sim.actuator_presets import ACTUATOR_PRESETS, check_preset_name, resolve_actuator
from ebrake_sim.landing import REASON_STOPPED, LandingConfig, Plant
from ebrake_sim.plant import MAX_RATE_HZ, MIN_RATE_HZ, MIN_STOP_SPEED
from ebrake_sim.runway import load_scenario
from ebrake_sim.sensors import load_sensors
from ebrake_sim.topic_counts import parse_topic_counts

MODES = ("lockstep", "wall_clock")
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
EARLY_STEPS = 10
"""Lockstep: a command this many steps ahead of the plant at most is kept until the plant gets there."""
WALL_CLOCK_PERIOD_S = 0.01
"""Sim time between two /clock messages, s (bounded-wait lockstep sends one every step)."""


def _float_range(low: float, high: float) -> list[FloatingPointRange]:
    return [FloatingPointRange(from_value=low, to_value=high, step=0.0)]


PARAMETERS: dict[str, tuple[object, ParameterDescriptor]] = {
    "scenario": ("Dry", ParameterDescriptor(
        description="runway scenario: a shipped name (Table I: Dry, Wet, Snow, DSW, ...) or a scenario YAML path")),
    "aircraft_file": ("", ParameterDescriptor(
        description="aircraft, actuator and sensor parameter YAML; empty: ebrake_common's config/p180.yaml")),
    "actuator": ("", ParameterDescriptor(
        description="brake actuator preset: " + ", ".join(ACTUATOR_PRESETS)
        + "; empty: the scenario file's actuator field, else the aircraft file's actuator section",
        additional_constraints="empty or one of: " + ", ".join(ACTUATOR_PRESETS))),
    "seed": (0, ParameterDescriptor(
        description="seed of the sensor noise, 1",
        integer_range=[IntegerRange(from_value=0, to_value=2**31 - 1, step=1)])),
    "mode": ("lockstep", ParameterDescriptor(
        description="lockstep (deterministic, waits for each command) or wall_clock (real time)",
        additional_constraints="one of: " + ", ".join(MODES))),
    "rate_hz": (1000.0, ParameterDescriptor(
        description="plant step rate (one measurement and one command per step), Hz",
        floating_point_range=_float_range(MIN_RATE_HZ, MAX_RATE_HZ))),
    "lockstep_timeout": (0.0, ParameterDescriptor(
        description="lockstep: 0 waits for each step's command until stall_timeout (deterministic); > 0, for fault"
                    " injection only, holds the last valid command after this many wall s (the run depends on load), s",
        floating_point_range=_float_range(0.0, 60.0))),
    "stall_timeout": (20.0, ParameterDescriptor(
        description="lockstep: wall time without the step's command after which the run fails as stalled, s",
        floating_point_range=_float_range(0.1, 3600.0))),
    "end_ack_timeout": (10.0, ParameterDescriptor(
        description="wall-time bound of the wait, at the end of the roll, until every reliable subscriber of every"
                    " topic has acknowledged the whole roll (a reader briefly behind still gets it; what is not"
                    " acknowledged by then is named in the log), s; a reader's losses are resent only after the"
                    " writer's next heartbeat (every 3 s), so keep it above 3 s plus the longest pause of a reader",
        floating_point_range=_float_range(0.0, 60.0))),
    "start_timeout": (30.0, ParameterDescriptor(
        description="wall-time bound of the wait for the controller and the listeners before step 0, s",
        floating_point_range=_float_range(0.0, 3600.0))),
    "min_subscribers": (1, ParameterDescriptor(
        description="subscribers on /wheel_states and on /ground_speed to wait for before step 0 (and, if > 0, a"
                    " publisher on /brake_command), 1",
        integer_range=[IntegerRange(from_value=0, to_value=100, step=1)])),
    "min_topic_subscribers": ("", ParameterDescriptor(
        description="readers to wait for before step 0 on further topics, as topic=count pairs separated by commas"
        " (run_graph: /ground_truth=1,/sim_status=2 with its recorder), so that none misses the first steps"
        " to a late discovery; empty: none")),
    "session": (0, ParameterDescriptor(
        description="sender id of the paired controller: only a /brake_command carrying it is applied, 1 (0: the"
        " default a hand-started controller sends; run_graph draws a random one per run)",
        integer_range=[IntegerRange(from_value=0, to_value=2**63 - 1, step=1)])),
    "sensor_noise": (True, ParameterDescriptor(
        description="sensor noise and encoder quantization on (false: ideal sensors, truth runs)")),
    "max_time": (120.0, ParameterDescriptor(
        description="sim time after which a roll that has not stopped is aborted, s",
        floating_point_range=_float_range(0.001, MAX_TIME_S))),
    "stop_speed": (5.0, ParameterDescriptor(
        description="ground speed that ends the roll, m/s", floating_point_range=_float_range(MIN_STOP_SPEED, 100.0))),
    "touchdown_speed": (0.0, ParameterDescriptor(
        description="initial ground speed, m/s; 0: the aircraft file's",
        floating_point_range=_float_range(0.0, 150.0))),
}  # fmt: skip
"""Every parameter of the node: name -> (default, descriptor). All are read at startup only (declared read-only)."""


def _stamp(stamp: Time, nanoseconds: int) -> None:
    stamp.sec, stamp.nanosec = divmod(nanoseconds, 1_000_000_000)


class SkipAheadSchedule:
    """Wall-clock schedule of the steps: one period each; a late step restarts the schedule instead of catching up.

    A schedule anchored at the start (step k due at t0 + (k + 1) dt) gives the steps after a late
    one shortened periods until it has caught up; at a per-step cost near the period each of them
    is late too, so one stall shows as a run of misses and the measurements of that run go out in
    a burst. Here the late step counts once: the next period starts when the late step is checked,
    and the overrun is added to ``slip``, by which sim time then trails wall time (the policy of
    real-time loops that drop a missed cycle rather than run it late).

    Parameters
    ----------
    period : float
        Step period dt, wall s (> 0).
    start : float
        Wall time at which step 0's period begins, s (``time.monotonic``).
    """

    def __init__(self, period: float, start: float) -> None:
        if not period > 0.0:
            raise ValueError(f"period must be > 0 s, got {period!r}")
        self.period = period
        self.deadline = start + period
        """End of the current step's period, wall s."""
        self.misses = 0
        """Steps whose work was not done by the end of their period."""
        self.slip = 0.0
        """Sum of the overruns, wall s: how far sim time trails wall time."""
        self.last_overrun = 0.0
        """Overrun of the latest late step, wall s."""

    def wait(self, now: float) -> float:
        """Wall seconds left in the current period at ``now`` (0 and one miss counted if it is over)."""
        left = self.deadline - now
        if left >= 0.0:
            return left
        self.misses += 1
        self.last_overrun = -left
        self.slip -= left
        self.deadline = now
        return 0.0

    def advance(self) -> None:
        """Start the next step's period where the current one ends."""
        self.deadline += self.period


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
        # clock on sim time would follow its own /clock (and each publish cost about 5x more subscribed to it).
        if self.get_parameter("use_sim_time").value:
            raise ValueError(
                "parameter use_sim_time must be false for the simulator: it is the clock source (it publishes"
                " /clock); set use_sim_time true on the other nodes only"
            )
        for name, (default, descriptor) in PARAMETERS.items():
            descriptor.read_only = True
            declare_checked(self, name, default, descriptor)
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        if p["mode"] not in MODES:
            raise ValueError(f"parameter mode must be one of {MODES}, got {p['mode']!r}")
        self._mode = p["mode"]
        self._lockstep_timeout = p["lockstep_timeout"]
        self._stall_timeout = p["stall_timeout"]
        self._start_timeout = p["start_timeout"]
        self._end_ack_timeout = p["end_ack_timeout"]
        self._min_subscribers = p["min_subscribers"]
        self._topic_subscribers = parse_topic_counts(p["min_topic_subscribers"], SIM_TOPICS)
        self._session = p["session"]
        aircraft_file = Path(p["aircraft_file"]) if p["aircraft_file"] else None
        if p["actuator"]:
            check_preset_name(p["actuator"])
        scenario = load_scenario(p["scenario"])
        config = LandingConfig(
            actuator=resolve_actuator(p["actuator"], scenario.actuator, aircraft_file),
            sensors=load_sensors(aircraft_file),
            rate_hz=p["rate_hz"],
            stop_speed=p["stop_speed"],
            max_time=p["max_time"],
            sensor_noise=p["sensor_noise"],
            touchdown_speed=p["touchdown_speed"] or None,
        )
        self.plant = Plant(scenario, load_aircraft(aircraft_file), config)
        self._max_torque = config.actuator.max_torque
        self.guard = InputGuard(self.get_logger(), "sim: inputs")
        guard_parameters(self, self.guard, lambda name: True, on_reject=self._diagnostics_now)
        self.plant.reset(p["seed"])
        self._step_clock = StepClock(config.rate_hz)
        # Per step only where a consumer may learn a step from /clock alone: the controller in bounded-wait
        # lockstep answers steps whose measurements were lost. Otherwise each tick only wakes every use_sim_time node.
        clock_per_step = self._mode == "lockstep" and self._lockstep_timeout > 0.0
        self._clock_every = 1 if clock_per_step else max(1, round(WALL_CLOCK_PERIOD_S * config.rate_hz))

        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=QOS_DEPTH,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE,
        )
        self._pub_clock = self.create_publisher(Clock, CLOCK_TOPIC, qos)
        self._pub_speed = self.create_publisher(GroundSpeed, SPEED_TOPIC, qos)
        self._pub_wheels = self.create_publisher(WheelStates, WHEELS_TOPIC, qos)
        self._pub_truth = self.create_publisher(GroundTruth, TRUTH_TOPIC, qos)
        self._pub_status = self.create_publisher(SimStatus, STATUS_TOPIC, qos)
        self._topic_publishers = {
            CLOCK_TOPIC: self._pub_clock,
            SPEED_TOPIC: self._pub_speed,
            WHEELS_TOPIC: self._pub_wheels,
            TRUTH_TOPIC: self._pub_truth,
            STATUS_TOPIC: self._pub_status,
        }
        self._published = dict.fromkeys(SIM_TOPICS, 0)
        """Messages published so far per topic: the final status tells a recorder what it must hold."""
        self._every = {
            CLOCK_TOPIC: self._clock_every,
            SPEED_TOPIC: 1,
            WHEELS_TOPIC: 1,
            TRUTH_TOPIC: 1,
            STATUS_TOPIC: STATUS_EVERY,
        }
        """Steps between two messages per topic (the last step always has one)."""
        self._sub_command = self.create_subscription(BrakeCommand, COMMAND_TOPIC, self._on_command, qos)
        self._pub_diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)

        # Messages are built once and refilled every step: no message is allocated on the hot path.
        self._msg_clock = Clock()
        self._msg_speed = GroundSpeed()
        self._msg_wheels = WheelStates()
        self._msg_truth = GroundTruth()
        self._msg_status = SimStatus()
        self._shown_segment = -1

        self._valid_command = self.plant.command
        self._answered = False
        self._newest_step = -1
        self.missed_steps = 0
        self.rejected_commands = 0
        self.stale_commands = 0
        self.foreign_commands = 0
        """Commands from another sender than the paired controller (``session`` differs), ignored."""
        self.early_commands = 0
        """Lockstep: commands that came before the plant reached their step, applied when it did."""
        self._early: dict[int, tuple[float, float]] = {}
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
        k = self.plant.step_index
        step = msg.step
        if msg.session != self._session:
            # Checked first: a foreign command must not take the step from the paired controller's.
            self.foreign_commands += 1
            self.guard.reject(COMMAND_TOPIC, "session", msg.session, "not the paired controller's: ignored", k)
            return
        if self._mode == "lockstep" and k < step <= k + EARLY_STEPS:
            # Answered before the plant got there (the controller took measurements forged for a future
            # step): applied when the plant reaches that step instead of costing it a lockstep_timeout.
            if len(self._early) < EARLY_STEPS:
                self._early.setdefault(step, (float(msg.torque[0]), float(msg.torque[1])))
            return
        fresh = step == k if self._mode == "lockstep" else self._newest_step < step <= k
        if not fresh:
            self.stale_commands += 1
            why = "in the future" if step > k else "stale"
            self.guard.reject(COMMAND_TOPIC, "step", step, f"{why}: the plant is at step {k}, command ignored", k)
            return
        self._apply(step, (float(msg.torque[0]), float(msg.torque[1])))

    def _apply(self, step: int, torque: tuple[float, float]) -> None:
        """Take the command answering ``step``: the valid command from now on, or rejected (the last one held)."""
        self._newest_step = step
        self._answered = True
        for i in (0, 1):
            value = torque[i]
            if not 0.0 <= value <= self._max_torque:  # also False for NaN
                self.rejected_commands += 1
                why = "not a finite number" if not math.isfinite(value) else f"outside [0, {self._max_torque:g}] N m"
                self.guard.reject(
                    COMMAND_TOPIC,
                    f"torque[{i}]",
                    value,
                    f"{why}; holding the last valid command {self._valid_command}",
                    step,
                )
                return
        self._valid_command = torque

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
        plant = self.plant
        k = plant.step_index
        ns = self._step_clock.stamp_ns(k)
        m = plant.measure()
        t = plant.truth()
        published = self._published

        if k % self._clock_every == 0 or state != SimStatus.STATE_RUNNING:
            clock = self._msg_clock
            _stamp(clock.clock, ns)
            self._pub_clock.publish(clock)
            published[CLOCK_TOPIC] += 1

        speed = self._msg_speed
        _stamp(speed.header.stamp, ns)
        speed.step = k
        speed.speed = m.speed
        self._pub_speed.publish(speed)
        published[SPEED_TOPIC] += 1

        wheels = self._msg_wheels
        _stamp(wheels.header.stamp, ns)
        wheels.step = k
        wheels.angular_rate[0], wheels.angular_rate[1] = m.wheel_rates
        wheels.brake_torque[0], wheels.brake_torque[1] = m.torques
        self._pub_wheels.publish(wheels)
        published[WHEELS_TOPIC] += 1

        truth = self._msg_truth
        _stamp(truth.header.stamp, ns)
        truth.step = k
        truth.position = t.position
        truth.speed = t.speed
        truth.angular_rate[0], truth.angular_rate[1] = t.wheel_rates
        segment = plant.segment
        if segment != self._shown_segment:
            self._shown_segment = segment
            truth.surface = list(t.surfaces)
            truth.optimal_slip[0], truth.optimal_slip[1] = t.optimal_slip
            truth.peak_friction[0], truth.peak_friction[1] = t.peak_friction
        truth.slip[0], truth.slip[1] = t.slip
        truth.friction[0], truth.friction[1] = t.friction
        truth.normal_load[0], truth.normal_load[1] = t.normal_load
        truth.brake_torque[0], truth.brake_torque[1] = t.torques
        self._pub_truth.publish(truth)
        published[TRUTH_TOPIC] += 1

        if state != SimStatus.STATE_RUNNING or k % STATUS_EVERY == 0:
            self._publish_status(state, ns)

    def _publish_status(self, state: int, ns: int) -> None:
        status = self._msg_status
        _stamp(status.header.stamp, ns)
        status.step = self.plant.step_index
        status.state = state
        status.position = self.plant.position
        status.elapsed = self.plant.time
        status.stopping_distance = float(self.plant.stopping_distance)
        status.stopping_time = float(self.plant.stopping_time)
        status.missed_steps = self.missed_steps
        status.rejected_commands = self.rejected_commands
        status.deadline_misses = self.deadline_misses
        status.reason = self.plant.reason
        self._published[STATUS_TOPIC] += 1
        if state != SimStatus.STATE_RUNNING:
            # What a recording of the roll must hold, this message included.
            status.topics = [self._topic_publishers[t].topic_name for t in SIM_TOPICS]  # as remapped
            status.published = [self._published[t] for t in SIM_TOPICS]
            status.every = [self._every[t] for t in SIM_TOPICS]
        self._pub_status.publish(status)
        self._publish_diagnostics(ns)

    def _publish_diagnostics(self, ns: int) -> None:
        extra = {"missed_steps": self.missed_steps, "stale_commands": self.stale_commands}
        extra["foreign_commands"] = self.foreign_commands
        extra["early_commands"] = self.early_commands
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
        """Linger (bounded) until every reliable subscriber of every topic has acknowledged the whole roll.

        A subscriber briefly behind would otherwise lose the end of the roll when the process exits: what
        its reader has not acknowledged is resent from this process's writer histories, and only while it
        lives. A reader whose shared-memory port overflowed (paused, in a long commit) learns what it
        lost only from the writer's next periodic heartbeat (Fast DDS: every 3 s), hence a default above
        3 s plus such a pause. What is still unacknowledged after ``end_ack_timeout`` (wall s) is named in
        the log.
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
        steps = plant.step_index
        self.get_logger().info(
            f"roll ended ({plant.reason}) at step {steps}, t = {plant.time:.3f} s, x = {plant.position:.2f} m;"
            f" stopping distance {plant.stopping_distance:.2f} m, time {plant.stopping_time:.3f} s;"
            f" {steps / wall if wall > 0 else math.inf:.0f} steps/s wall,"
            f" {busy / max(steps, 1) * 1e6:.0f} us/step busy in the sim; missed {self.missed_steps},"
            f" rejected {self.rejected_commands}, stale {self.stale_commands},"
            f" foreign {self.foreign_commands}, early {self.early_commands}, deadline misses {self.deadline_misses},"
            f" schedule slip {self.schedule_slip:.6f} s; published "
            + ", ".join(f"{self._topic_publishers[t].topic_name} {n}" for t, n in self._published.items())
        )
        return 1 if plant.reason not in (REASON_STOPPED, "max_time") else 0

    def _run_lockstep(self) -> bool:
        """Run the roll in lockstep; False if the graph stalled (logged, naming the node)."""
        plant = self.plant
        hold = self._lockstep_timeout > 0.0
        timeout = self._lockstep_timeout if hold else self._stall_timeout
        running = SimStatus.STATE_RUNNING
        early = self._early
        while not plant.finished:
            self._answered = False
            self._publish_step(running)
            if early:
                k = plant.step_index
                for old in [step for step in early if step < k]:
                    del early[old]
                if k in early:
                    self.early_commands += 1
                    self._apply(k, early.pop(k))
            deadline = time.monotonic() + timeout
            while not self._answered:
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
                            f" {self._valid_command} ({self.missed_steps} missed so far)"
                        )
                    break
                self._wait_commands(remaining)
            plant.step(self._valid_command)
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
            plant.step(self._valid_command)
            schedule.advance()
            if plant.step_index % SERVICE_EVERY == 0:
                self._executor.spin_once(timeout_sec=0.0)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run ebrake_sim sim_node``; SIGINT, SIGTERM or SIGHUP stop it with status 0."""
    sys.exit(run_node(SimNode, SimNode.run, "sim", args))


if __name__ == "__main__":
    main()
