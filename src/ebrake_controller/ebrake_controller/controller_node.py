"""ROS 2 node ``controller``: sliding mode anti-skid, one /brake_command per plant step.

Thin shell around :class:`ebrake_controller.controller.Controller` (the object the
in-process closed loop runs). For plant step k it waits until it has

- both measurements of step k (``/ground_speed`` and ``/wheel_states``),
- for the ``mlp`` and ``uncertainty_aware`` policies, the estimates of the estimator's
  latest tick <= k (ticks every ``decimation`` steps, as the estimator node is set),
- for the ``oracle`` policy, ``/ground_truth`` of step k,

then publishes the command answering step k. In lockstep this makes the graph compute what
the in-process loop computes, whatever the load: with ``input_wait`` 0 (the default) the node
waits for each of them however late it is, and if one has not come within ``stall_timeout``
wall seconds it logs the node that publishes it (:mod:`ebrake_common.stall`) and exits with
``STALL_EXIT`` instead of answering without it. The rest of this paragraph is the bounded wait
of wall-clock runs and of fault injection in lockstep (``input_wait`` > 0, which makes the run
depend on load). What did not arrive within ``input_wait`` is treated as missing: a missing
measurement part enters the core as NaN (anti-skid holds, then releases to the pilot's
demand after ``measurement_timeout``), a missing estimate ages into the fallback set point.
An input that once did not come in time (sensor loss, estimator process gone) is then waited
for only ``lost_input_wait``, until it comes in time again: the roll goes on at speed on
what is there, and the status says which input is not waited for. With ``lockstep: false``
(wall-clock runs) the node waits for the estimates never and for the second measurement of a
step at most half a period, and after falling behind it answers the newest step whose two
measurements have come and skips the older ones (counted on ``/diagnostics``): the simulator
applies the newest command for a step <= its own, so stale answers would only add to the delay.

A step is normally announced by its measurements. When both measurement topics are lost, the
step is known from the simulator's ``/clock`` tick (published every step before the
measurements): the node answers it without measurements, so the core holds for
``measurement_timeout`` of sim time and then releases both wheels to the pilot's demand, the
status naming the topics not waited for. The /clock subscription (best effort, keep last 1:
free for the simulator's publish) is waited on only while both measurement topics are lost,
and otherwise read only on a loop turn that ends with nothing pending (when the node also
gives the executor a turn), so the normal path does no work for it.
The wall-time bound of a clock-driven answer, counted from when the node learns of the tick:
``input_wait`` (0.25 s) the first time, after at most ``IDLE_WAIT_S`` (0.05 s) idle, so 0.3 s,
below the simulator's 0.5 s ``lockstep_timeout`` (once more, 0.25 s, at the first estimator tick
of the outage if it is a later step); then ``lost_input_wait`` (2 ms) per step until the data
comes in time again, when regulation resumes by itself.

Every input is checked before it reaches the core (:mod:`ebrake_common.ros.input_guard`): a message
whose stamp does not match its step (``rate_hz``: stale, in the future, jumping back), a
duplicate, out-of-order or late step, a measured value outside ``limits.*`` (NaN, inf,
negative, absurd) or an estimate that is not a finite slip in (0, 1) with sigma >= 0 is
rejected with a log line naming topic, field and value and a counter published on
``/diagnostics``. A rejected measurement value enters the core as missing; a rejected
estimate as an INVALID one, so that wheel runs at the fallback set point from that step on.

Parameter updates at runtime are validated as a whole; an out-of-range or wrong-typed value
is rejected with the reason (logged and counted) and the running configuration stays.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from ebrake_common.actuator import load_actuator
from ebrake_common.aircraft import load_aircraft
from ebrake_common.log_throttle import LogThrottle
from ebrake_common.measurement import Measurement
from ebrake_common.ros.clock_guard import clock_problem, guard_time_source
from ebrake_common.ros.input_guard import (
    DIAGNOSTICS_TOPIC,
    InputGuard,
    StepClock,
    checked_speed,
    checked_wheels,
    declare_limits,
    frame_id_problem,
    guard_parameters,
    rate_descriptor,
    stamp_seconds,
    step_problem,
)
from ebrake_common.ros.shutdown import run_node
from ebrake_common.ros.startup_parameters import declare_checked
from ebrake_common.ros.wait_set import SubscriptionWaiter
from ebrake_common.stall import STALL_EXIT, stall_message
from ebrake_common.step_reach import StepReach
from ebrake_controller.controller import Controller
from ebrake_controller.parameters import PARAMETERS, config_from_parameters, read_parameters
from ebrake_controller.setpoint import ESTIMATE_POLICIES
from ebrake_estimator.estimate import STATUS_INVALID, USABLE_STATUSES, SlipEstimate
from ebrake_msgs.msg import BrakeCommand, FrictionEstimate, GroundSpeed, GroundTruth, WheelStates

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
ESTIMATE_QOS = QoSProfile(
    depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
"""Estimates are latched: a subscription matched a moment after a tick still gets it."""
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
"""Only the newest /clock tick matters. Best effort, as rclpy's own /clock reader in this process: a second
best-effort reader costs the simulator's publish nothing measurable, a reliable one about 10 us per step (5 to
15 %). In lockstep a tick is in flight alone; one lost on the host would cost that step a lockstep_timeout."""
SERVICE_EVERY = 200
"""Loop turns between two executor turns (parameter services, graph events)."""
IDLE_WAIT_S = 0.05
"""Longest wait per loop turn when nothing is pending, wall s (bounds the reaction to SIGINT)."""
DIAGNOSTICS_EVERY = 100
"""Answered steps between two /diagnostics messages; one also follows a new rejection (>= 10 steps apart)."""
DIAGNOSTICS_MIN_GAP = 10
SPEED, WHEELS, ESTIMATES, CLOCK, TRUTH = (
    "/ground_speed",
    "/wheel_states",
    "/friction_estimate",
    "/clock",
    "/ground_truth",
)
STARTUP_ONLY = (
    "decimation",
    "lockstep",
    "input_wait",
    "lost_input_wait",
    "stall_timeout",
    "rate_hz",
    "session",
    "aircraft_file",
    "use_sim_time",
)
STATUS_MAX = STATUS_INVALID
"""Highest FrictionEstimate.STATUS_* value."""
STAMP_SLACK_S = 1e-6
MIN_LOCKSTEP_TIMEOUT_S = 0.001
"""Lowest ``lockstep_timeout`` of the simulator, wall s: in lockstep it passes at most one unanswered step per this."""
TICK_SLACK_STEPS = 20
"""Wall clock: steps an input may lead the last answer at once (/clock ticks come every 10 ms of sim time there)."""
TRUTH_AHEAD_STEPS = 100
"""Oracle: most steps of ground truth held before they are answered (bounds its memory against a forged stream)."""
IN_TIME_AGAIN = 3
"""Consecutive in-time arrivals after which a lost or late input is waited for in full again."""


@dataclass
class _Pending:
    """The plant step being assembled."""

    step: int
    time: float
    created: float
    speed: float = math.nan
    rates: tuple[float, float] = (math.nan, math.nan)
    torques: tuple[float, float] = (math.nan, math.nan)
    have_speed: bool = False
    have_wheels: bool = False
    ticked: bool = False
    """Announced by /clock, no measurement yet: the wait restarts at the first measurement."""


def _step_of(msg: GroundSpeed | WheelStates) -> int:
    return msg.step


def _wait_param(description: str, default: float) -> tuple[float, ParameterDescriptor]:
    return default, ParameterDescriptor(
        description=description, floating_point_range=[FloatingPointRange(from_value=0.0, to_value=10.0)]
    )


class ControllerNode(Node):
    """Subscribes to measurements, estimates (and ground truth for ``oracle``); publishes ``/brake_command``."""

    def __init__(self, parameter_overrides: list[Parameter] | None = None) -> None:
        super().__init__(
            "controller", parameter_overrides=parameter_overrides, automatically_declare_parameters_from_overrides=False
        )
        defaults = read_parameters()
        for name, spec in PARAMETERS.items():
            descriptor = ParameterDescriptor(description=f"{spec.description} ({spec.unit or '-'})")
            if spec.low is not None:
                descriptor.floating_point_range = [FloatingPointRange(from_value=spec.low, to_value=spec.high)]
            if spec.choices:
                descriptor.additional_constraints = "one of: " + ", ".join(spec.choices)
            declare_checked(self, name, defaults[name], descriptor)

        def p(name: str, default: object, descriptor: ParameterDescriptor) -> Parameter:
            # What the loop reads once is declared read-only: a runtime update is refused, not ignored.
            descriptor.read_only = name in STARTUP_ONLY
            return declare_checked(self, name, default, descriptor)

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
            *_wait_param(
                "lockstep: 0 waits for every input of a step until stall_timeout (deterministic); > 0, for fault"
                " injection only, the longest wait before answering without it (keep below the simulator's"
                " lockstep_timeout), wall s",
                0.0,
            ),
        ).value
        self._stall_timeout = p(
            "stall_timeout",
            10.0,
            ParameterDescriptor(
                description="lockstep with input_wait 0: wall time a step may wait for an input before the run"
                " fails as stalled (keep below the simulator's stall_timeout), s",
                floating_point_range=[FloatingPointRange(from_value=0.1, to_value=3600.0)],
            ),
        ).value
        self._lost_wait = p(
            "lost_input_wait",
            *_wait_param("wait for an input that last did not come in time (lost or late), wall s", 0.002),
        ).value
        self._step_clock = StepClock(p("rate_hz", 1000.0, rate_descriptor()).value)
        session = p(
            "session",
            0,
            ParameterDescriptor(
                description="sender id put in every /brake_command, agreed with the simulator's session, 1",
                integer_range=[IntegerRange(from_value=0, to_value=2**63 - 1)],
            ),
        ).value
        self._limits = declare_limits(self, read_only=True)
        aircraft_file = p("aircraft_file", "", ParameterDescriptor(description="aircraft YAML; empty: P180")).value
        values = {name: self.get_parameter(name).value for name in PARAMETERS}
        self.core = Controller(
            config_from_parameters(values), load_aircraft(aircraft_file or None), load_actuator(aircraft_file or None)
        )
        self._strict = self._lockstep and self._input_wait == 0.0
        """Lockstep that waits for every input (until stall_timeout) and never answers without one."""
        if not self._lockstep:
            # Wall-clock: never wait for an estimate, and for a step's second measurement at most half a period.
            self._input_wait = self._lost_wait = 0.5 / self._step_clock.rate_hz
        self.guard = InputGuard(self.get_logger(), "controller: inputs")
        guard_parameters(
            self,
            self.guard,
            lambda name: name in STARTUP_ONLY or name.startswith("limits."),
            on_reject=self._diagnostics_now,
        )
        self.add_on_set_parameters_callback(self._on_set_parameters)
        guard_time_source(self, self.guard, on_reject=self._diagnostics_now)

        self._pending: _Pending | None = None
        self._answered = -1
        # The plant passes an unanswered step only after its lockstep_timeout (>= 1 ms), or one a period in wall
        # clock; a measurement, tick or truth beyond that since the last answer is forged (ebrake_common.step_reach).
        self._reach = (
            StepReach(1.0 / MIN_LOCKSTEP_TIMEOUT_S, 1)
            if self._lockstep
            else StepReach(self._step_clock.rate_hz, TICK_SLACK_STEPS)
        )
        self._tick: tuple[int, float] | None = None  # newest /clock step not answered, its sim time, s
        self.unmeasured_answers = 0
        self._last_step = {SPEED: -1, WHEELS: -1}
        self._estimates: list[SlipEstimate] = []
        self._newest_tick = [-1, -1]
        self._newest_stamp = [-math.inf, -math.inf]
        self._timely = {SPEED: True, WHEELS: True, ESTIMATES: True}
        self._in_time = {SPEED: 0, WHEELS: 0, ESTIMATES: 0}
        self.timeouts = {SPEED: 0, WHEELS: 0, ESTIMATES: 0}
        self._truth: dict[int, tuple[float, float]] = {}
        self._msg = BrakeCommand(session=session)
        self._log_throttle = LogThrottle()
        self._diag_step, self._diag_total = -DIAGNOSTICS_EVERY, -1
        self._pub = None  # created once the inputs are matched (see wait_for_inputs)
        self._pub_diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self._queued: list[GroundSpeed | WheelStates | FrictionEstimate] = []
        self.skipped_steps = 0
        # Wall-clock: the step inputs are queued as taken and handed on per batch (see _take_queued).
        on_speed, on_wheels, on_estimate = (
            (self._on_speed, self._on_wheels, self._on_estimate)
            if self._lockstep
            else (self._queued.append, self._queued.append, self._queued.append)
        )
        subs = [
            self.create_subscription(GroundSpeed, SPEED, on_speed, QOS),
            self.create_subscription(WheelStates, WHEELS, on_wheels, QOS),
            self.create_subscription(FrictionEstimate, ESTIMATES, on_estimate, ESTIMATE_QOS),
        ]
        if self.core.config.setpoint.policy == "oracle":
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

    # -- parameters ------------------------------------------------------------------------------------------

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        values = {name: self.get_parameter(name).value for name in PARAMETERS}
        names = [p.name for p in params]
        for param in params:
            if param.name in PARAMETERS:
                values[param.name] = param.value
        if (values["policy"] == "oracle") != (self.core.config.setpoint.policy == "oracle"):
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

    # -- inputs ----------------------------------------------------------------------------------------------

    def _accept(self, topic: str, msg) -> tuple[_Pending | None, bool]:
        """The pending step a measurement message belongs to and whether its values may be used.

        A stamp that does not match the step rejects the message; if it is the step being
        assembled (or the next one), that part counts as arrived but unusable, so nothing
        waits for it. An out-of-sequence step (duplicate, out of order, late) is dropped.
        """
        if frame_id_problem(self.guard, topic, msg):
            return None, False
        k = msg.step
        stamp = msg.header.stamp
        why = self._step_clock.stamp_problem(k, stamp.sec, stamp.nanosec)
        if why is not None:
            self.guard.reject(topic, "header.stamp", stamp_seconds(stamp), why, k)
            pending = self._pending
            if pending is not None and pending.step == k:
                return pending, False
            if pending is None and k == self._answered + 1 and k > self._last_step[topic]:
                self._last_step[topic] = k
                return self._step_for(k, self._step_clock.time(k)), False
            return None, False
        why = self._reach.problem(k) or step_problem(k, self._last_step[topic], self._answered)
        if why is None and self._pending is not None and k < self._pending.step:
            why = f"late: step {self._pending.step} already under way"
        if why is not None:
            self.guard.reject(topic, "step", k, why, k)
            return None, False
        self._last_step[topic] = k
        return self._step_for(k, self._step_clock.time(k)), True

    def _step_for(self, step: int, stamp_time: float) -> _Pending:
        pending = self._pending
        if pending is not None and pending.step != step:
            self._answer()  # a newer step started: answer the old one with what it has
            pending = None
        if pending is None:
            pending = self._pending = _Pending(step, stamp_time, time.monotonic())
        elif pending.ticked:
            # The clock only said the step exists; what is still missing is waited for from its first measurement.
            pending.ticked = False
            pending.created = time.monotonic()
        return pending

    def _on_clock(self, msg: Clock) -> None:
        stamp = msg.clock
        if (why := clock_problem(msg)) is not None:
            self.guard.reject(CLOCK, "clock", stamp_seconds(stamp), why)
            return
        k = round(self._step_clock.rate_hz * stamp_seconds(stamp))
        why = self._step_clock.stamp_problem(k, stamp.sec, stamp.nanosec)
        if why is None:
            why = self._reach.problem(k)
        if why is not None:
            self.guard.reject(CLOCK, "clock", stamp_seconds(stamp), f"not the time of a plant step: {why}", k)
            return
        if k > self._answered and (self._tick is None or k > self._tick[0]):
            self._tick = (k, stamp_seconds(stamp))

    def _pending_from_tick(self) -> _Pending | None:
        """A step for the newest /clock tick not yet answered (nor being assembled), None if there is none."""
        tick, self._tick = self._tick, None
        if tick is None or tick[0] <= self._answered:
            return None
        self._pending = _Pending(tick[0], tick[1], time.monotonic(), ticked=True)
        return self._pending

    def _measurements_lost(self) -> bool:
        """Whether both measurement topics are lost or late: steps come to be known from /clock alone."""
        timely = self._timely
        return not (timely[SPEED] or timely[WHEELS])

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
        wheel, k, status = msg.wheel, msg.step, msg.status
        guard = self.guard
        if wheel not in (0, 1):
            guard.reject(ESTIMATES, "wheel", wheel, "not 0 (left) or 1 (right)", k)
            return
        newest_measured = max(self._last_step.values())
        if k > newest_measured + self._decimation:
            guard.reject(ESTIMATES, "step", k, f"ahead of the newest measurement (step {newest_measured})", k)
            return
        if (why := step_problem(k, self._newest_tick[wheel])) is not None:
            guard.reject(ESTIMATES, "step", k, f"wheel {wheel}: {why}", k)
            return
        stamp = self._step_clock.snap(msg.header.stamp.sec, msg.header.stamp.nanosec)
        tick_time = self._step_clock.time(k)
        problem = None
        if status > STATUS_MAX:
            problem = ("status", status, "not a FrictionEstimate STATUS_* value")
        elif stamp > tick_time + STAMP_SLACK_S:
            problem = ("header.stamp", stamp, f"{stamp - tick_time:.6g} s after its tick {k}: in the future")
        elif status in USABLE_STATUSES:
            max_age = self.core.config.setpoint.max_estimate_age
            if stamp < tick_time - max_age:
                problem = ("header.stamp", stamp, f"{tick_time - stamp:.6g} s before its tick {k}: stale")
            elif stamp < self._newest_stamp[wheel] - STAMP_SLACK_S:
                problem = ("header.stamp", stamp, f"jumps back from {self._newest_stamp[wheel]:.6g} s")
            elif not 0.0 < msg.optimal_slip < 1.0:
                problem = ("optimal_slip", msg.optimal_slip, "not a finite slip in (0, 1)")
            elif not 0.0 <= msg.sigma <= 1.0:
                problem = ("sigma", msg.sigma, "not a finite slip deviation in [0, 1]")
            elif not 0.0 <= msg.normalized_sigma < math.inf:
                problem = ("normalized_sigma", msg.normalized_sigma, "not a finite number >= 0")
            elif not 0.0 <= msg.ood_score < math.inf:
                problem = ("ood_score", msg.ood_score, "not a finite number >= 0")
            elif not 0.0 <= msg.peak_low < msg.peak_high <= 1.0:
                bound = f"not a bound with 0 <= peak_low < peak_high = {msg.peak_high} <= 1"
                problem = ("peak_low", msg.peak_low, bound)
        if problem is not None:
            guard.reject(ESTIMATES, problem[0], problem[1], f"wheel {wheel}: {problem[2]}", k)
            est = SlipEstimate(k, tick_time, wheel, math.nan, math.nan, math.nan, STATUS_INVALID)
        else:
            est = SlipEstimate(
                k,
                stamp,
                wheel,
                msg.optimal_slip,
                msg.sigma,
                msg.normalized_sigma,
                status,
                ood_score=msg.ood_score,
                out_of_distribution=msg.out_of_distribution,
                peak_low=msg.peak_low,
                peak_high=msg.peak_high,
                contradicted=msg.contradicted,
            )
            self._newest_stamp[wheel] = max(self._newest_stamp[wheel], stamp)
        self._estimates.append(est)
        self._newest_tick[wheel] = k

    def _on_truth(self, msg: GroundTruth) -> None:
        """Oracle: keep the true optimal slip of a step not yet answered; anything a plant cannot send is rejected."""
        k, stamp = msg.step, msg.header.stamp
        field, value = "header.stamp", stamp_seconds(stamp)
        why = self._step_clock.stamp_problem(k, stamp.sec, stamp.nanosec)
        if why is None:
            field, value = "step", k
            if k <= self._answered:
                why = f"late: step {self._answered} already answered"
            elif (beyond := self._reach.problem(k)) is not None:
                why = beyond
            elif len(self._truth) >= TRUTH_AHEAD_STEPS and k not in self._truth:
                # Full: the furthest step goes (the next steps answered are the nearest), or this one if it is further.
                furthest = max(self._truth)
                if k > furthest:
                    why = f"{len(self._truth)} steps of truth already waiting: history full"
                else:
                    del self._truth[furthest]
        slip = (float(msg.optimal_slip[0]), float(msg.optimal_slip[1]))
        for i in (0, 1):
            if why is None and not 0.0 < slip[i] < 1.0:  # also False for NaN
                field, value, why = f"optimal_slip[{i}]", slip[i], "not a finite slip in (0, 1)"
        if why is not None:
            self.guard.reject(TRUTH, field, value, why, k)
            return
        self._truth[k] = slip

    def _take_queued(self) -> None:
        """Wall-clock mode: hand the inputs taken since the last call to the step logic, skipping a backlog.

        When the node fell behind, one batch holds the measurements of several steps. The simulator
        applies the newest command answering a step <= its own, so answering the older steps would only
        spend the time that made the node late (and, as each topic's queue is taken in turn, answer them
        with one measurement missing and reject the other as late). So the newest step of the batch with
        both measurements stamped as its own is the next one answered: the steps before it (queued or
        being assembled) are skipped unanswered, their messages dropped unchecked and the steps counted
        in ``skipped_steps`` (on /diagnostics). The core bridges the gap as after any late step. The
        measurements handed on go in step order, the estimates after them.
        """
        queued = self._queued.copy()
        self._queued.clear()  # in place: the subscriptions' callbacks append to this list
        measured = [m for m in queued if not isinstance(m, FrictionEstimate)]
        clock = self._step_clock
        stamped = {
            (type(m), m.step)
            for m in measured
            if clock.stamp_problem(m.step, m.header.stamp.sec, m.header.stamp.nanosec) is None
        }
        newest = max((k for kind, k in stamped if kind is WheelStates and (GroundSpeed, k) in stamped), default=-1)
        pending = self._pending
        if newest > self._answered and (pending is None or newest > pending.step):
            skipped = {m.step for m in measured if self._answered < m.step < newest}
            if pending is not None:
                skipped.add(pending.step)
                self._pending = None
            self.skipped_steps += len(skipped)
            measured = [m for m in measured if m.step >= newest]
        # In step order (stable: a topic's duplicates keep theirs): the waiter takes one topic's queue before the
        # next's, and a newer step's first message would answer the step before it with its second still queued.
        measured.sort(key=_step_of)
        for msg in measured:
            (self._on_wheels if isinstance(msg, WheelStates) else self._on_speed)(msg)
        for msg in queued:
            if isinstance(msg, FrictionEstimate):
                self._on_estimate(msg)

    # -- the step --------------------------------------------------------------------------------------------

    def _have_estimates(self, pending: _Pending) -> bool:
        tick = pending.step - pending.step % self._decimation
        return min(self._newest_tick) >= tick

    def _missing(self, pending: _Pending) -> list[str]:
        """The inputs of the pending step that have not arrived."""
        missing = []
        if not pending.have_speed:
            missing.append(SPEED)
        if not pending.have_wheels:
            missing.append(WHEELS)
        policy = self.core.config.setpoint.policy
        if self._lockstep and policy in ESTIMATE_POLICIES and not self._have_estimates(pending):
            missing.append(ESTIMATES)
        if policy == "oracle" and pending.step not in self._truth:
            missing.append("/ground_truth")
        return missing

    def _deadline(self, pending: _Pending, missing: list[str]) -> float:
        """Full wait while a missing input is expected in time, the short one when all of them are lost or late.

        In strict lockstep the wait is ``stall_timeout``, at whose end the run fails (:meth:`_stall`).
        """
        if self._strict:
            return pending.created + self._stall_timeout
        expected = any(self._timely.get(topic, True) for topic in missing)
        return pending.created + (self._input_wait if expected else self._lost_wait)

    def _update_timeliness(self, step: int, missing: list[str]) -> None:
        """An input missing at an answer is lost or late; it is in time again after ``IN_TIME_AGAIN`` in-time answers.

        Estimates count at tick steps only (a late estimate is there by the next step anyway).
        """
        tick = step % self._decimation == 0
        for topic, timely in self._timely.items():
            if topic == ESTIMATES and not (tick and self._lockstep):
                continue
            if topic in missing:
                self._in_time[topic] = 0
                if timely:
                    self._timely[topic] = False
                    self.timeouts[topic] += 1
                    if self._log_throttle.allow("late " + topic):
                        self.get_logger().warning(
                            f"step {step}: no {topic} in time; answering without it and waiting at most"
                            f" {self._lost_wait:g} s for it until it comes in time again"
                            f" ({self.timeouts[topic]} times so far)"
                        )
            elif not timely:
                self._in_time[topic] += 1
                if self._in_time[topic] >= IN_TIME_AGAIN:
                    self._timely[topic] = True
                    if self._log_throttle.allow("in time " + topic):
                        self.get_logger().info(f"step {step}: {topic} in time again")

    def _answer(self) -> None:
        pending, self._pending = self._pending, None
        if pending is None:
            return
        k = pending.step
        self._answered = k
        self._reach.accepted(k)
        missing = self._missing(pending)
        all_timely = all(self._timely.values())
        if missing or not all_timely:
            self._update_timeliness(k, missing)
            all_timely = all(self._timely.values())
            if not (pending.have_speed or pending.have_wheels):
                self.unmeasured_answers += 1
                if self._log_throttle.allow("unmeasured"):
                    self.get_logger().warning(
                        f"step {k}: announced on {CLOCK}, no {SPEED} or {WHEELS} came: answered without measurements"
                        f" (anti-skid holds for measurement_timeout, then releases to the pilot's demand);"
                        f" {self.unmeasured_answers} such steps so far"
                    )
        measurement = Measurement(k, pending.time, pending.speed, pending.rates, pending.torques)
        truth = None
        if self._truth:
            truth = self._truth.pop(k, None)
            for old in [s for s in self._truth if s < k]:
                del self._truth[old]
        out = self.core.command(measurement, self._estimates, truth)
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
        msg.status = self._status(k, out.status, all_timely)
        self._pub.publish(msg)
        guard = self.guard
        if k % DIAGNOSTICS_EVERY == 0 or (
            guard.total != self._diag_total and k - self._diag_step >= DIAGNOSTICS_MIN_GAP
        ):
            self._publish_diagnostics(k)

    def _status(self, step: int, core_status: str, all_timely: bool) -> str:
        """The core's reasons, plus a recent input rejection and the inputs not waited for (``all_timely`` False)."""
        guard = self.guard
        recent = guard.last_step >= 0 and step - guard.last_step <= (
            self.core.config.setpoint.max_estimate_age * self._step_clock.rate_hz
        )
        if all_timely and not recent:
            return core_status
        notes = [f"input rejected at step {guard.last_step}: {guard.last}"] if recent else []
        if not all_timely:
            late = [topic for topic, timely in self._timely.items() if not timely]
            notes.append(f"not waiting for {', '.join(late)} (missing or late)")
        return core_status + "; " + "; ".join(notes)

    def _diagnostics_now(self) -> None:
        """/diagnostics now, stamped with the last answered step (a parameter was rejected between steps)."""
        self._publish_diagnostics(max(self._answered, 0))

    def _publish_diagnostics(self, step: int) -> None:
        self._diag_step, self._diag_total = step, self.guard.total
        extra = {
            "answered_step": step,
            "answered without measurements": self.unmeasured_answers,
            "skipped steps (backlog)": self.skipped_steps,
        }
        extra.update({f"timeouts {topic}": n for topic, n in self.timeouts.items()})
        extra.update({f"in_time {topic}": timely for topic, timely in self._timely.items()})
        self._pub_diag.publish(self.guard.diagnostics(self._step_clock.stamp_ns(step), extra))

    def wait_for_inputs(self, executor: SingleThreadedExecutor) -> None:
        """Create /brake_command only once every input this policy needs, and /clock, has a matched publisher.

        The simulator starts the roll when it sees a publisher on /brake_command, so this
        makes "the controller is there" mean "the controller hears its inputs": no message of
        step 0 is lost to discovery. Bounded by 20 x max(``input_wait``, 0.5) wall seconds;
        after that the node starts anyway and what is missing ages into fallback or release.
        """
        policy = self.core.config.setpoint.policy
        needed = self._subs[:2] + ([self._subs[2]] if policy in ESTIMATE_POLICIES else [])
        needed += [self._subs[3]] if policy == "oracle" else []
        needed.append(self._clock_sub)
        deadline = time.monotonic() + 20 * max(self._input_wait, 0.5)
        while rclpy.ok() and any(sub.get_publisher_count() == 0 for sub in needed):
            if time.monotonic() > deadline:
                missing = [sub.topic_name for sub in needed if sub.get_publisher_count() == 0]
                self.get_logger().warning(f"starting without publishers on {missing}")
                break
            executor.spin_once(timeout_sec=0.02)
        self._pub = self.create_publisher(BrakeCommand, "/brake_command", QOS)

    def destroy_node(self) -> None:
        """Release the executor and the lockstep wait sets first, then the node (see ``SubscriptionWaiter.destroy``)."""
        if self._executor is not None:
            self._executor.shutdown()
        self.waiter.destroy()
        self.clock_waiter.destroy()
        super().destroy_node()

    def _stall(self, pending: _Pending, missing: list[str]) -> None:
        """Strict lockstep: an input did not come within stall_timeout; log who publishes it and exit STALL_EXIT.

        Raises
        ------
        SystemExit
            Always, with ``STALL_EXIT`` (the node's ``finally`` still releases it).
        """
        publishers = [info.node_name for topic in missing for info in self.get_publishers_info_by_topic(topic)]
        self.get_logger().error(stall_message(pending.step, missing, publishers, self._stall_timeout))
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
        turns = 0
        while rclpy.ok():
            if self._queued:
                self._take_queued()  # what the executor dispatched: before this turn's wait
            pending = self._pending
            if pending is None:
                timeout = IDLE_WAIT_S
            else:
                deadline = self._deadline(pending, self._missing(pending))
                timeout = max(0.0, min(IDLE_WAIT_S, deadline - time.monotonic()))
            if self._measurements_lost():
                self.clock_waiter.spin_once(timeout)
            else:
                self.waiter.spin_once(timeout)
                if self._queued:
                    self._take_queued()
                if self._pending is None:
                    self.clock_waiter.take_all()
            if self._queued:
                self._take_queued()
            pending = self._pending or self._pending_from_tick()
            if pending is not None:
                missing = self._missing(pending)
                if not missing:
                    self._answer()
                elif time.monotonic() >= self._deadline(pending, missing):
                    if self._strict:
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
