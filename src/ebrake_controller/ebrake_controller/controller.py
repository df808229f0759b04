"""The anti-skid controller core: measurement and estimates in, a bounded brake command out, all state inside.

Per wheel and per step, :meth:`Controller.command`

1. checks the measurement: a wheel whose speed, wheel rate or torque is missing (NaN, inf,
   or older than ``measurement_timeout``) holds its last command for at most
   ``measurement_timeout`` and is then released to the pilot's demand (MODE_RELEASED), as
   an aircraft anti-skid does when a wheel-speed channel fails; it takes over again by
   itself on the first valid sample;
2. below ``min_speed`` (slip ill-defined) passes the pilot's demand through (MODE_PILOT);
3. otherwise takes the set point from the policy (MODE_REGULATING; the ``probe`` policy adds
   its dither and offset, :mod:`ebrake_controller.slope_probe`) or, if the policy's is
   unusable, the fallback set point (MODE_FALLBACK), and runs the sliding mode law;
4. limits the torque to [0, min(pilot demand, actuator max_torque)]: anti-skid only ever
   reduces the pilot's demand. A non-finite law output (cannot happen for valid inputs)
   would release the wheel rather than reach the actuator.

A ROS node is a thin wrapper: convert the messages to :mod:`ebrake_controller.interfaces`
objects, call :meth:`Controller.command`, publish the :class:`CommandOut`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

from ebrake_common.actuator import ActuatorParams
from ebrake_common.aircraft import AircraftParams
from ebrake_controller.friction_observer import TireTorqueObserver
from ebrake_controller.interfaces import (
    MODE_NAMES,
    MODE_PILOT,
    MODE_REGULATING,
    MODE_RELEASED,
    WHEELS,
    CommandOut,
    Measurement,
    SlipEstimate,
)
from ebrake_controller.pilot import PilotDemand
from ebrake_controller.setpoint import SetpointParams, SetpointPolicy
from ebrake_controller.sliding_mode import SlidingModeGains, SlidingModeLaw
from ebrake_controller.slope_probe import ProbeParams, SlopeProbe

WHEEL_NAMES = ("left", "right")


def _finite_in(value: object, low: float, high: float) -> bool:
    return (
        isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value) and low < value <= high
    )


@dataclass(frozen=True)
class ControllerConfig:
    """Everything that parameterizes the controller besides the aircraft and actuator models.

    Parameters
    ----------
    gains : SlidingModeGains
        Sliding mode law gains.
    setpoint : SetpointParams
        Policy and set-point limits.
    pilot : PilotDemand
        Pilot demand profile.
    observer_time_constant : float
        tau of the wheel-acceleration filter of the tire-torque observer, s, in (0, 0.1].
    min_speed : float
        Anti-skid cut-out speed: below it the pilot's demand passes through, m/s, in (0, 100].
    measurement_timeout : float
        Longest a wheel holds its last command on missing data before it is released, and
        the oldest measurement still used, s, in (0, 1].
    lock_slip : float
        Measured slip from which a wheel counts as locked, 1, in (0.5, 1]. A stopped wheel
        is held by the brake, whose reaction torque is then only a bound on r F_x, so
        r F_x = T_b + J w' no longer holds; the tire torque estimate is taken as 0 (its
        lower bound), which commands a full release until the wheel spins up.
    probe : ProbeParams
        Dither and decision settings of the ``probe`` policy (unused by the others).
    """

    gains: SlidingModeGains
    setpoint: SetpointParams
    pilot: PilotDemand
    observer_time_constant: float
    min_speed: float
    measurement_timeout: float
    lock_slip: float
    probe: ProbeParams = field(default_factory=ProbeParams)

    def __post_init__(self) -> None:
        classes = (
            ("gains", SlidingModeGains),
            ("setpoint", SetpointParams),
            ("pilot", PilotDemand),
            ("probe", ProbeParams),
        )
        for name, cls in classes:
            if not isinstance(getattr(self, name), cls):
                raise ValueError(
                    f"ControllerConfig.{name} must be a {cls.__name__}, got {type(getattr(self, name)).__name__}"
                )
        limits = (
            ("observer_time_constant", 0.0, 0.1, "in (0, 0.1] s"),
            ("min_speed", 0.0, 100.0, "in (0, 100] m/s"),
            ("measurement_timeout", 0.0, 1.0, "in (0, 1] s"),
            ("lock_slip", 0.5, 1.0, "in (0.5, 1]"),
        )
        for name, low, high, allowed in limits:
            value = getattr(self, name)
            if not _finite_in(value, low, high):
                raise ValueError(f"ControllerConfig.{name} must be a finite number {allowed}, got {value!r}")


class _Wheel:
    """Per-wheel state: law, observer, latest estimate, last valid data and command."""

    __slots__ = ("law", "observer", "estimate", "last_valid", "last_law_time", "torque", "mode", "reason")

    def __init__(self, law: SlidingModeLaw, observer: TireTorqueObserver) -> None:
        self.law = law
        self.observer = observer
        self.estimate: SlipEstimate | None = None
        self.last_valid = -math.inf
        self.last_law_time = math.nan
        self.torque = 0.0
        self.mode = MODE_RELEASED
        self.reason = "no measurement yet"


class Controller:
    """Anti-skid controller for the two main wheels.

    Parameters
    ----------
    config : ControllerConfig
        Gains, policy, pilot profile, supervision limits.
    aircraft : AircraftParams
        The controller's model of the aircraft (r, J, M, K_D).
    actuator : ActuatorParams
        Brake actuator; its ``max_torque`` bounds every command.
    """

    def __init__(self, config: ControllerConfig, aircraft: AircraftParams, actuator: ActuatorParams) -> None:
        if not isinstance(config, ControllerConfig):
            raise ValueError(f"config must be a ControllerConfig, got {type(config).__name__}")
        self.config = config
        self.aircraft = aircraft
        self.actuator = actuator
        self.policy = SetpointPolicy(config.setpoint)
        self.probe = SlopeProbe(config.probe) if config.setpoint.policy == "probe" else None
        self._r = aircraft.wheel_radius
        self._inv_mass = 1.0 / aircraft.mass
        self._wheels = [
            _Wheel(
                SlidingModeLaw(config.gains, aircraft.wheel_radius, aircraft.wheel_inertia),
                TireTorqueObserver(aircraft.wheel_inertia, config.observer_time_constant, config.measurement_timeout),
            )
            for _ in range(WHEELS)
        ]

    def reconfigure(self, config: ControllerConfig) -> None:
        """Switch to ``config`` between two commands (a parameter update), keeping the state that still applies.

        The laws take the new gains (their integrators are cleared when the integral gain
        changes, as sigma means k_i-weighted error); the observers restart if their time
        constant or gap limit changes; the ``probe`` policy's dither restarts with no offset;
        latest estimates and last commands are kept.
        """
        if not isinstance(config, ControllerConfig):
            raise ValueError(f"config must be a ControllerConfig, got {type(config).__name__}")
        old, self.config = self.config, config
        self.policy = SetpointPolicy(config.setpoint)
        self.probe = SlopeProbe(config.probe) if config.setpoint.policy == "probe" else None
        new_observer = (config.observer_time_constant, config.measurement_timeout) != (
            old.observer_time_constant,
            old.measurement_timeout,
        )
        for wheel in self._wheels:
            if config.gains.integral_gain != old.gains.integral_gain:
                wheel.law.reset()
            wheel.law.gains = config.gains
            if new_observer:
                wheel.observer = TireTorqueObserver(
                    self.aircraft.wheel_inertia, config.observer_time_constant, config.measurement_timeout
                )

    def receive(self, estimates: Iterable[SlipEstimate]) -> None:
        """Store new estimates (``command`` does it too); per wheel the highest step is kept, other wheels ignored."""
        for est in estimates:
            if est.wheel in (0, 1):
                wheel = self._wheels[est.wheel]
                if wheel.estimate is None or est.step >= wheel.estimate.step:
                    wheel.estimate = est

    def command(
        self,
        measurement: Measurement,
        estimates: Iterable[SlipEstimate] = (),
        true_optimal_slip: tuple[float, float] | None = None,
        now: float | None = None,
    ) -> CommandOut:
        """Brake command answering ``measurement``.

        Parameters
        ----------
        measurement : Measurement
            Sensor data of the step being answered.
        estimates : iterable of SlipEstimate
            Estimates received since the last call (any order; the newest per wheel is kept).
        true_optimal_slip : tuple of float, optional
            Ground-truth lambda* under each wheel, 1; used by the ``oracle`` policy only.
        now : float, optional
            Sim time of the command, s; default the measurement's time. A node answering
            late (wall-clock mode) passes its clock, so an old measurement counts as lost.

        Returns
        -------
        CommandOut
            Torques within [0, min(pilot demand, max_torque)], set points, modes, reasons.
        """
        self.receive(estimates)
        cfg = self.config
        m_time = measurement.time
        if now is None:
            now = m_time
        pilot = cfg.pilot.demand(now)
        cap = min(pilot, self.actuator.max_torque)
        speed = measurement.speed
        fresh = math.isfinite(m_time) and math.isfinite(now) and 0.0 <= now - m_time <= cfg.measurement_timeout
        speed_ok = fresh and math.isfinite(speed)
        valid = [False, False]
        tire = [math.nan, math.nan]
        slips = [math.nan, math.nan]
        for i, wheel in enumerate(self._wheels):
            w, tq = measurement.wheel_rates[i], measurement.torques[i]
            # Sensor noise takes a locked wheel's rate and a released brake's torque below zero: not a fault.
            if speed_ok and math.isfinite(w) and math.isfinite(tq):
                valid[i] = True
                wheel.last_valid = m_time
                tire[i] = wheel.observer.update(m_time, w, tq)
                if speed >= cfg.min_speed:
                    slips[i] = (speed - self._r * w) / speed
                    if slips[i] >= cfg.lock_slip:
                        tire[i] = 0.0
        # Eq. (1) at the estimated tire forces; a wheel without data is taken to pull like the other one.
        known = [t for t in tire if math.isfinite(t)]
        accel = 0.0
        if known and speed_ok:
            force = sum(known) * (WHEELS / len(known)) / self._r
            accel = -(force + self.aircraft.drag_coefficient * speed * speed) * self._inv_mass

        torques = [0.0, 0.0]
        setpoints = [math.nan, math.nan]
        modes = [MODE_RELEASED, MODE_RELEASED]
        sliding = [math.nan, math.nan]
        limiting = [False, False]
        for i, wheel in enumerate(self._wheels):
            probing = False
            if not valid[i]:
                self._lost(wheel, measurement, i, speed_ok, now, cap)
            elif speed < cfg.min_speed:
                wheel.law.reset()
                wheel.last_law_time = math.nan
                wheel.torque, wheel.mode = cap, MODE_PILOT
                wheel.reason = f"below anti-skid speed {cfg.min_speed:g} m/s"
            else:
                slip = slips[i]
                truth = None if true_optimal_slip is None else true_optimal_slip[i]
                decision = self.policy.choose(wheel.estimate, truth, m_time, i)
                setpoint, reason = decision.setpoint, decision.reason
                probing = self.probe is not None and decision.mode == MODE_REGULATING and slip < cfg.lock_slip
                if probing:
                    setpoint = self.policy.clip(self.probe.setpoint(i, m_time, setpoint, slip, tire[i]))
                    reason = f"{reason}, probe offset {self.probe.offset(i):+.4f}"
                out = wheel.law.evaluate(slip, speed, setpoint, tire[i], accel)
                if not math.isfinite(out.torque):
                    wheel.law.reset()
                    wheel.torque, wheel.mode, wheel.reason = cap, MODE_RELEASED, "law output not finite"
                else:
                    torque = out.torque
                    if 0.0 < torque < cap and math.isfinite(wheel.last_law_time):
                        wheel.law.advance(out, m_time - wheel.last_law_time)
                    wheel.last_law_time = m_time
                    limiting[i] = torque < cap
                    wheel.torque = cap if torque > cap else (torque if torque > 0.0 else 0.0)
                    wheel.mode, wheel.reason = decision.mode, reason
                    setpoints[i] = setpoint
                    sliding[i] = out.sliding
            if self.probe is not None and not probing:
                self.probe.stop(i)  # fallback, lock, lost data or pilot: the next regulation probes afresh
            # The hold of a lost wheel is re-limited: the pilot may have eased off since.
            torques[i] = min(max(wheel.torque, 0.0), cap)
            modes[i] = wheel.mode
        status = "; ".join(
            f"{WHEEL_NAMES[i]}: {MODE_NAMES[modes[i]]} ({self._wheels[i].reason})" for i in range(WHEELS)
        )
        return CommandOut(
            step=measurement.step,
            time=m_time,
            torque=(torques[0], torques[1]),
            pilot_demand=pilot,
            slip_setpoint=(setpoints[0], setpoints[1]),
            mode=(modes[0], modes[1]),
            status=status,
            slip=(slips[0], slips[1]),
            sliding=(sliding[0], sliding[1]),
            limiting=(limiting[0], limiting[1]),
        )

    def _lost(self, wheel: _Wheel, measurement: Measurement, i: int, speed_ok: bool, now: float, cap: float) -> None:
        """Missing data on wheel ``i``: hold the last command within the timeout, else release to the pilot."""
        if not speed_ok:
            what = "speed or measurement time missing or stale"
        else:
            what = f"wheel rate {measurement.wheel_rates[i]!r} / torque {measurement.torques[i]!r} unusable"
        lost_for = now - wheel.last_valid
        if wheel.mode != MODE_RELEASED and lost_for <= self.config.measurement_timeout:
            wheel.reason = f"{what}: holding last command ({lost_for * 1e3:.0f} ms)"
            return
        wheel.law.reset()
        wheel.last_law_time = math.nan
        wheel.torque, wheel.mode = cap, MODE_RELEASED
        wheel.reason = f"{what}: released to pilot demand"
