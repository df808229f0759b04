"""The landing-roll plant of eqs. (1)-(4), advanced one fixed step at a time.

State: distance rolled x, ground speed v, wheel rates w_L, w_R, wheel angles
(for the encoder) and the two actuator torques T_L, T_R. Per step of dt = 1 /
rate_hz the brake command is held (zero-order hold, as a digital controller
outputs it) and

    M dv/dt   = -F_x,L - F_x,R - K_D v^2
    J dw_i/dt = r F_x,i - T_b,i,       F_x,i = mu_i(lambda_i) F_z(v),   lambda_i = (v - r w_i) / v

is integrated with classical RK4; the actuator torque enters at the stage times
through its exact solution (actuator.py). The surface under each wheel is the
one at the position of the start of the step, so a transition takes effect on
the first step that starts past it (at most v dt, 5 cm at 50 m/s and 1 kHz,
late).

Why sub-steps: the wheel-slip dynamics are stiff at low slip and low speed.
Linearised, a wheel relaxes at rate rho = r^2 F_z |dmu/dlambda| / (J v): on dry
asphalt at free roll, about 1,300 1/s at 50 m/s and 18,000 1/s at 5 m/s with
the P180 values, beyond RK4's stability limit (rho h < 2.79) at 1 kHz. Each step
is therefore split into n equal RK4 sub-steps with rho dt / n <= stiffness_step
(rho from the state at the start of the step); near the friction peak
dmu/dlambda -> 0 and n = 1. The step, and so the measurement and command rate,
stays dt.

A step whose two wheels are in the same state, on the same surface and under the same command
integrates one wheel for both: the arithmetic, and so the result, is the same bit for bit.

The friction law: a segment with Burckhardt curves under both wheels runs the inline Burckhardt
arithmetic of :meth:`Plant.step` (the fast path); every other segment, whatever its laws, runs
``plant_rhs.integrate``, the right-hand side written once. Both do the same operations in the same
order (``Plant(fast_path=False)`` and ``tests/test_sim_plant_laws.py`` hold them equal).

A brake cannot drive a wheel backwards: w >= 0, and a stopped wheel stays
stopped while the brake torque holds it (r F_x <= T_b). For negative slip (the
wheel faster than the ground, e.g. free roll under drag) the friction is the
odd extension mu(-lambda) = -mu(lambda), which bounds it by the peak.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from ebrake_common.actuator import ActuatorParams, lag_response, load_actuator
from ebrake_common.aircraft import AircraftParams, load_aircraft
from ebrake_common.checks import check_int, check_number
from ebrake_common.friction import Burckhardt
from ebrake_common.measurement import Measurement, new_measurement
from ebrake_sim.plant_rhs import forces, integrate
from ebrake_sim.runway import Scenario, load_scenario
from ebrake_sim.sensors import SensorParams, Sensors, load_sensors

REASON_STOPPED = "stopped"
"""The ground speed reached ``LandingConfig.stop_speed``: the normal end of a roll."""
REASON_MAX_TIME = "max_time"
"""The roll lasted ``LandingConfig.max_time`` without reaching the stop speed."""
REASON_DIVERGED = "diverged"
"""The integration produced a non-finite state; the last finite state was kept."""

_INF = math.inf

TRUTH_COLUMNS = ("time", "position", "speed", "wheel_rate_l", "wheel_rate_r", "slip_l", "slip_r",
                 "friction_l", "friction_r", "normal_load", "torque_l", "torque_r", "segment")  # fmt: skip
"""Order of :meth:`Plant.record`'s row."""
MEASURED_COLUMNS = ("speed", "wheel_rate_l", "wheel_rate_r", "torque_l", "torque_r")
"""Order of a recorded measurement row."""
LOG_COLUMNS = ("command_l", "command_r", *TRUTH_COLUMNS, *(f"measured_{name}" for name in MEASURED_COLUMNS))
"""Order of :meth:`Plant.log_row`: the command that led to the step, its truth and its measurement."""
_TRUTH_START = 2
_MEASURED_START = _TRUTH_START + len(TRUTH_COLUMNS)
_NO_MEASUREMENT = (math.nan,) * len(MEASURED_COLUMNS)

MIN_RATE_HZ, MAX_RATE_HZ = 10.0, 100000.0
"""Range of ``LandingConfig.rate_hz``, Hz."""
MIN_STOP_SPEED = 0.5
"""Lowest ``LandingConfig.stop_speed``, m/s: below it slip is noise and the sub-step count explodes."""


@dataclass(frozen=True)
class LandingConfig:
    """How a landing is simulated.

    Parameters
    ----------
    actuator : ActuatorParams
        Brake actuators; default from ``config/p180.yaml``.
    sensors : SensorParams
        Sensor noise and encoder; default from ``config/p180.yaml``.
    rate_hz : float
        Plant step rate, Hz, in [MIN_RATE_HZ, MAX_RATE_HZ] = [10, 100000]: one measurement and one
        command per step.
    stop_speed : float
        Ground speed that ends the roll, m/s, >= MIN_STOP_SPEED = 0.5 (slip, (v - r w) / v, loses meaning
        as v -> 0; anti-skid systems drop out near 10 kt, 5 m/s).
    max_time : float
        Sim time after which a roll that has not stopped is ended, s, > 0.
    sensor_noise : bool
        False: ideal sensors (truth runs), no noise and no encoder quantization.
    touchdown_speed : float or None
        Initial ground speed v0, m/s, > stop_speed; None takes the aircraft's.
    initial_slip : float
        Slip of both wheels at touchdown, in [0, 1]; 0 is free rolling (w = v0 / r), 1 a locked wheel.
    initial_torque : float
        Actuator output torque at touchdown, N m, in [0, actuator.max_torque].
    stiffness_step : float
        Largest rho h per RK4 sub-step (see module docstring), in (0, 2.5] (RK4 is unstable beyond
        2.785 on the negative real axis).
    max_substeps : int
        Cap on the sub-steps of one step, in [1, 100000]; it binds only for step rates far
        below 1 kHz with a stop speed near its minimum (about 190 are needed at 0.5 m/s, 1 kHz).
    """

    actuator: ActuatorParams = field(default_factory=load_actuator)
    sensors: SensorParams = field(default_factory=load_sensors)
    rate_hz: float = 1000.0
    stop_speed: float = 5.0
    max_time: float = 120.0
    sensor_noise: bool = True
    touchdown_speed: float | None = None
    initial_slip: float = 0.0
    initial_torque: float = 0.0
    stiffness_step: float = 1.0
    max_substeps: int = 10000

    def __post_init__(self) -> None:
        owner = type(self).__name__
        if not isinstance(self.actuator, ActuatorParams):
            raise ValueError(f"{owner}.actuator must be an ActuatorParams, got {type(self.actuator).__name__}")
        if not isinstance(self.sensors, SensorParams):
            raise ValueError(f"{owner}.sensors must be a SensorParams, got {type(self.sensors).__name__}")
        check_number(owner, "rate_hz", self.rate_hz, low=MIN_RATE_HZ, high=MAX_RATE_HZ, unit="Hz")
        check_number(owner, "stop_speed", self.stop_speed, low=MIN_STOP_SPEED, unit="m/s")
        check_number(owner, "max_time", self.max_time, low=0.0, low_open=True, unit="s")
        if not isinstance(self.sensor_noise, bool):
            raise ValueError(f"{owner}.sensor_noise must be a bool, got {self.sensor_noise!r}")
        if self.touchdown_speed is not None:
            check_number(owner, "touchdown_speed", self.touchdown_speed, low=self.stop_speed, low_open=True, unit="m/s")
        check_number(owner, "initial_slip", self.initial_slip, low=0.0, high=1.0)
        check_number(owner, "initial_torque", self.initial_torque, low=0.0, high=self.actuator.max_torque, unit="N m")
        check_number(owner, "stiffness_step", self.stiffness_step, low=0.0, high=2.5, low_open=True)
        check_int(owner, "max_substeps", self.max_substeps, low=1, high=100000)

    @property
    def dt(self) -> float:
        """Plant step, s."""
        return 1.0 / self.rate_hz


@dataclass(slots=True)
class Truth:
    """Ground truth of one plant step (what no sensor gives; for evaluation).

    Attributes
    ----------
    step : int
        Plant step index k.
    time : float
        Sim time t_k since touchdown, s.
    position : float
        Distance rolled since touchdown, m.
    speed : float
        True ground speed, m/s.
    wheel_rates : tuple of float
        True wheel angular rates (left, right), rad/s.
    surfaces : tuple of str
        Surface under each wheel (left, right).
    optimal_slip, peak_friction : tuple of float
        lambda* and mu* of the surface under each wheel, 1.
    slip, friction : tuple of float
        True slip lambda and friction coefficient mu of each wheel, 1.
    normal_load : tuple of float
        Vertical load F_z on each main wheel, N.
    torques : tuple of float
        Applied (actuator output) brake torque of each wheel, N m.
    """

    step: int
    time: float
    position: float
    speed: float
    wheel_rates: tuple[float, float]
    surfaces: tuple[str, str]
    optimal_slip: tuple[float, float]
    peak_friction: tuple[float, float]
    slip: tuple[float, float]
    friction: tuple[float, float]
    normal_load: tuple[float, float]
    torques: tuple[float, float]


class Plant:
    """One landing roll, advanced step by step; shared by the in-process loop and the ROS node.

    Protocol per step k: :meth:`measure` (and :meth:`truth`) describe step k,
    :meth:`step` applies the command answering step k and advances to k + 1,
    until :attr:`finished`.

    Parameters
    ----------
    scenario : Scenario or str
        Runway, or a scenario name / path for :func:`~ebrake_sim.runway.load_scenario`.
    aircraft : AircraftParams, optional
        Default: ``config/p180.yaml``.
    config : LandingConfig, optional
        Default: ``LandingConfig()``.
    fast_path : bool
        True: a segment with Burckhardt curves under both wheels is integrated by the inline
        Burckhardt arithmetic of :meth:`step`, every other segment by ``plant_rhs.integrate``
        (the right-hand side written once, for any ``FrictionLaw``). False: every segment by
        ``plant_rhs.integrate``; the result is the same bit for bit (the test that guards the fast
        path runs both).

    Raises
    ------
    ValueError
        Unknown scenario, or a touchdown speed not above the stop speed.
    """

    # Slots: CPython 3.11 specializes attribute access on them; an instance dict with this many
    # keys (more than the 30 of a shared-key dict) would fall back to dictionary lookups.
    __slots__ = (
        # configuration
        "scenario", "aircraft", "config", "touchdown_speed", "dt", "seed",
        "_max_steps", "_stop_speed", "_max_substeps", "_stiffness_gain", "_step_constants",
        "_segments", "_starts", "_optimum", "_segment_curves", "_segment_slopes", "_segment_laws",
        "_substep_cache", "_one_substep", "_sensors", "_sensor_measure", "_track_angles",
        # state of the current step
        "substeps_taken", "_k", "_t", "_state", "_angle", "_command", "_reason",
        "_stop_distance", "_stop_time", "_segment", "_next_start", "_curves", "_slopes", "_laws",
        "_row", "_n_sub", "_measurement", "_symmetric", "_next_noise",
    )  # fmt: skip

    def __init__(
        self,
        scenario: Scenario | str,
        aircraft: AircraftParams | None = None,
        config: LandingConfig | None = None,
        *,
        fast_path: bool = True,
    ) -> None:
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        self.aircraft = aircraft if aircraft is not None else load_aircraft()
        self.config = config if config is not None else LandingConfig()
        if not isinstance(self.aircraft, AircraftParams):
            raise ValueError(f"aircraft must be an AircraftParams, got {type(self.aircraft).__name__}")
        if not isinstance(self.config, LandingConfig):
            raise ValueError(f"config must be a LandingConfig, got {type(self.config).__name__}")
        self.touchdown_speed = self.config.touchdown_speed or self.aircraft.touchdown_speed
        if not self.touchdown_speed > self.config.stop_speed:
            raise ValueError(
                f"AircraftParams.touchdown_speed must be > LandingConfig.stop_speed ({self.config.stop_speed} m/s),"
                f" got {self.touchdown_speed} m/s"
            )
        self.dt = self.config.dt
        self._max_steps = math.ceil(self.config.max_time * self.config.rate_hz - 1e-9)
        self._stop_speed = self.config.stop_speed
        self._max_substeps = self.config.max_substeps
        self._segments = self.scenario.segments
        self._starts = self.scenario.starts
        curves = [tuple(self.scenario.curves[name] for name in seg.surfaces) for seg in self._segments]
        self._optimum = [(tuple(c.optimal_slip for c in pair), tuple(c.peak_friction for c in pair)) for pair in curves]
        # Per Burckhardt segment (fast path): (b1, -b2, b3) of the left and the right curve, one tuple to
        # unpack per step instead of 6 attributes, and (b1 b2, b3) of each for the slope
        # dmu/dlambda = b1 b2 exp(-b2 lambda) - b3. Per other segment: the laws' scalar (mu, |slope|).
        fast = [fast_path and isinstance(l, Burckhardt) and isinstance(r, Burckhardt) for l, r in curves]  # noqa: E741
        self._segment_curves = [
            (l.b1, -l.b2, l.b3, r.b1, -r.b2, r.b3) if f else None
            for (l, r), f in zip(curves, fast, strict=True)  # noqa: E741
        ]
        self._segment_slopes = [
            (l.b1 * l.b2, l.b3, r.b1 * r.b2, r.b3) if f else None
            for (l, r), f in zip(curves, fast, strict=True)  # noqa: E741
        ]
        self._segment_laws = [
            None if f else (*l.scalar_functions(), *r.scalar_functions())
            for (l, r), f in zip(curves, fast, strict=True)  # noqa: E741
        ]
        a, act = self.aircraft, self.config.actuator
        # The constants of a step, one tuple to unpack. The actuator: T_max, tau, R and the band
        # -R tau <= c - T <= R tau in which it is a plain lag. Eqs. (1)-(3): r, Q_g M g and Q_g K_P
        # (F_z = Q_g M g - Q_g K_P v^2), K_D.
        self._step_constants = (
            act.max_torque,
            act.time_constant,
            act.rate_limit,
            act.rate_limit * act.time_constant,
            -(act.rate_limit * act.time_constant),
            a.wheel_radius,
            a.load_share * a.mass * a.gravity,
            a.load_share * a.lift_coefficient,
            a.drag_coefficient,
        )
        # rho dt / stiffness_step = gain * F_z |dmu/dlambda| / v (module docstring)
        self._stiffness_gain = a.wheel_radius**2 * self.dt / (a.wheel_inertia * self.config.stiffness_step)
        self._substep_cache: dict[int, tuple[float, ...]] = {}
        self._one_substep = self._substeps(1)
        self._sensors = Sensors(self.config.sensors, self.dt, self.config.sensor_noise)
        # The wheel angles only feed the encoder: without one they are not integrated (they stay 0).
        self._track_angles = self.config.sensor_noise and self.config.sensors.encoder_counts > 0
        # Without an encoder the plant builds the measurement itself, the truth plus a row of the
        # sensors' noise stream when noisy (Sensors.measure would return the same), one call less per
        # step; with one, Sensors.measure does the counting.
        self._sensor_measure = self._sensors.measure if self._track_angles else None
        self.reset(0)

    def reset(self, seed: int = 0) -> None:
        """Back to touchdown: x = 0, v = v0, wheels at (1 - initial_slip) v0 / r; the noise reseeded.

        Raises
        ------
        ValueError
            If ``seed`` is not an integer >= 0.
        """
        check_int("Plant.reset", "seed", seed, low=0)
        self.seed = int(seed)
        v0 = self.touchdown_speed
        w0 = (1.0 - self.config.initial_slip) * v0 / self.aircraft.wheel_radius
        t0 = self.config.initial_torque
        self._k = 0
        self._t = 0 * self.dt
        # (x, v, w_L, w_R, T_L, T_R) and the tire forces F_x,L, F_x,R and v^2 there (set by _evaluate):
        # one tuple, as the step reads and writes it at once.
        self._state = (0.0, v0, w0, w0, t0, t0, math.nan, math.nan, math.nan)
        self._angle = (0.0, 0.0)
        self._command = (t0, t0)
        self._reason = ""
        self._stop_distance = math.nan
        self._stop_time = math.nan
        self.substeps_taken = 0
        self._sensors.reset(self.seed, (0.0, 0.0), (w0, w0))
        self._next_noise = self._sensors.noise.__next__ if self.config.sensor_noise and not self._track_angles else None
        # Drawn by the first measure() or step(), not here: a plant is often reset twice before it
        # rolls (at construction, then with the run's seed), and a draw may fetch a block of noise.
        self._measurement = None
        self._enter_segment(0)
        self._evaluate((math.nan, math.nan))  # no command led to touchdown

    @property
    def step_index(self) -> int:
        """Index k of the current step."""
        return self._k

    @property
    def time(self) -> float:
        """Sim time t_k = k dt of the current step, s."""
        return self._t

    @property
    def position(self) -> float:
        """Distance rolled at the current step, m."""
        return self._row[3]

    @property
    def segment(self) -> int:
        """Index of the runway segment under the wheels at the current step."""
        return self._segment

    @property
    def finished(self) -> bool:
        """True once the roll has ended (see :attr:`reason`)."""
        return self._reason != ""

    @property
    def reason(self) -> str:
        """Why the roll ended: ``REASON_STOPPED``, ``REASON_MAX_TIME``, ``REASON_DIVERGED``; empty while running."""
        return self._reason

    @property
    def command(self) -> tuple[float, float]:
        """Last command applied (left, right), N m, before saturation."""
        return self._command

    @property
    def stopping_distance(self) -> float:
        """Distance rolled when the speed crossed ``stop_speed`` (interpolated within the step), m; NaN before."""
        return self._stop_distance

    @property
    def stopping_time(self) -> float:
        """Sim time when the speed crossed ``stop_speed`` (interpolated within the step), s; NaN before."""
        return self._stop_time

    def _enter_segment(self, index: int) -> None:
        """Make segment ``index`` current: its curves for the step and the position where the next begins."""
        self._segment = index
        self._next_start = self._starts[index + 1] if index + 1 < len(self._starts) else math.inf
        self._curves = curves = self._segment_curves[index]
        self._symmetric = curves is not None and curves[:3] == curves[3:]  # the same curve under both wheels
        self._slopes = self._segment_slopes[index]
        self._laws = self._segment_laws[index]

    def _evaluate(self, command: tuple[float, float]) -> None:
        """Tire forces, slip, friction and load at the current state, the row, and the next sub-step count.

        The same arithmetic as the end of each sub-step in :meth:`step` (which does it inline); needed
        at touchdown and when a step enters a new segment, whose curves the step did not use.
        ``command`` is the one that led to this step (see :meth:`record`).
        """
        _, _, _, _, _, r, load_static, load_lift, _ = self._step_constants
        x, v, wl, wr, tl, tr, _, _, _ = self._state
        m = self._measurement
        measured = _NO_MEASUREMENT if m is None else (m.speed, *m.wheel_rates, *m.torques)
        laws = self._laws
        if laws is not None:
            fl, fr, vv, fz, sl, sr, ml, mr = forces(v, wl, wr, r, load_static, load_lift, laws[0], laws[2])
            self._state = (x, v, wl, wr, tl, tr, fl, fr, vv)
            self._row = (*command, self._t, x, v, wl, wr, sl, sr, ml, mr, fz, tl, tr, self._segment, *measured)
            self._n_sub = self._stiff_count(laws[1](sl), laws[3](sr), fz, v)
            return
        l1, nl2, l3, q1, nq2, q3 = self._curves
        vv = v * v
        fz = load_static - load_lift * vv
        if fz < 0.0:
            fz = 0.0
        ratio = r / v
        sl = 1.0 - wl * ratio
        if sl >= 0.0:
            el = math.exp(nl2 * sl)
            ml = l1 * (1.0 - el) - l3 * sl
        else:
            el = math.exp(-(nl2 * sl))
            ml = l1 * (el - 1.0) - l3 * sl
        sr = 1.0 - wr * ratio
        if sr >= 0.0:
            er = math.exp(nq2 * sr)
            mr = q1 * (1.0 - er) - q3 * sr
        else:
            er = math.exp(-(nq2 * sr))
            mr = q1 * (er - 1.0) - q3 * sr
        self._state = (x, v, wl, wr, tl, tr, ml * fz, mr * fz, vv)
        self._row = (*command, self._t, x, v, wl, wr, sl, sr, ml, mr, fz, tl, tr, self._segment, *measured)
        b12l, b3l, b12r, b3r = self._slopes
        slope_l = b12l * el - b3l
        slope_r = b12r * er - b3r
        self._n_sub = self._stiff_count(
            -slope_l if slope_l < 0.0 else slope_l, -slope_r if slope_r < 0.0 else slope_r, fz, v
        )

    def _stiff_count(self, slope_l: float, slope_r: float, fz: float, v: float) -> int:
        """Sub-steps of the next step from |d mu / d lambda| of each wheel, the load and the speed."""
        stiff = self._stiffness_gain * fz * (slope_l if slope_l >= slope_r else slope_r) / v
        # ceil(stiff) <= 1 exactly when stiff <= 1: the usual case skips the ceil.
        if stiff <= 1.0:
            return 1
        n = math.ceil(stiff)
        return n if n < self._max_substeps else self._max_substeps

    def measure(self) -> Measurement:
        """What the sensors report at the current step (drawn once per step, then cached)."""
        m = self._measurement
        if m is None:
            m = self._measure()
        return m

    def _measure(self) -> Measurement:
        """Draw the measurement of the current step, exactly once per step: the noise stream and the
        encoder advance with it. Steps after the first draw the next one at their end, inline."""
        _, v, wl, wr, tl, tr, _, _, _ = self._state
        m = self._measurement = self._sensors.measure(self._k, self._t, v, self._angle, (wl, wr), (tl, tr))
        self._row = (*self._row[:_MEASURED_START], m.speed, *m.wheel_rates, *m.torques)
        return m

    def truth(self) -> Truth:
        """Ground truth at the current step."""
        x, v, wl, wr, sl, sr, ml, mr, fz, tl, tr, seg = self._row[3:_MEASURED_START]
        lam_opt, mu_opt = self._optimum[seg]
        return Truth(
            step=self._k,
            time=self._t,
            position=x,
            speed=v,
            wheel_rates=(wl, wr),
            surfaces=self._segments[seg].surfaces,
            optimal_slip=lam_opt,
            peak_friction=mu_opt,
            slip=(sl, sr),
            friction=(ml, mr),
            normal_load=(fz, fz),
            torques=(tl, tr),
        )

    def record(self) -> tuple:
        """Flat row of the current truth for fast logging (see ``landing.TRUTH_COLUMNS``)."""
        return self._row[_TRUTH_START:_MEASURED_START]

    def log_row(self) -> tuple:
        """The command that led to this step, the truth and the measurement in one flat row (``LOG_COLUMNS``).

        Built once per step by :meth:`step` (a tuple: safe to share); the command is NaN at touchdown,
        and the measurement NaN until it is drawn (by :meth:`measure` or :meth:`step`).
        """
        return self._row

    def check_command(self, command: Sequence[float]) -> tuple[float, float]:
        """The command as two floats, N m.

        Raises
        ------
        ValueError
            Not two values, or a value that is NaN, infinite or negative (the message names it).
        """
        try:
            left, right = command
            left, right = float(left), float(right)
        except (TypeError, ValueError):
            raise ValueError(f"command must be two brake torques (left, right) in N m, got {command!r}") from None
        if not (0.0 <= left < math.inf and 0.0 <= right < math.inf):
            i, value = (0, left) if not 0.0 <= left < math.inf else (1, right)
            raise ValueError(
                f"command[{i}] ({('left', 'right')[i]} brake torque) must be a finite number >= 0 N m, got {value!r}"
            )
        return left, right

    def _substeps(self, n: int) -> tuple[float, ...]:
        """The constants of ``n`` sub-steps of h = dt / n (cached).

        h, h/2, h/6; the actuator decays exp(-h/(2 tau)), exp(-h/tau); h/J, h/(2J), h/(6J) (for
        J dw/dt) and -h/M, -h/(2M), -h/(6M) (for -M dv/dt).
        """
        sub = self._substep_cache.get(n)
        if sub is None:
            tau = self.config.actuator.time_constant
            inv_j, neg_inv_mass = 1.0 / self.aircraft.wheel_inertia, -1.0 / self.aircraft.mass
            h = self.dt / n
            h2, h6 = h / 2.0, h / 6.0
            sub = self._substep_cache[n] = (
                h,
                h2,
                h6,
                math.exp(-h / (2.0 * tau)),
                math.exp(-h / tau),
                h * inv_j,
                h2 * inv_j,
                h6 * inv_j,
                h * neg_inv_mass,
                h2 * neg_inv_mass,
                h6 * neg_inv_mass,
            )
        return sub

    def step(self, command: Sequence[float]) -> None:
        """Apply ``command`` (brake torques left, right, N m; saturated by the actuator) and advance one step.

        Raises
        ------
        ValueError
            Invalid command (see :meth:`check_command`); the state is unchanged.
        RuntimeError
            If the roll has already finished.
        """
        if self._reason:
            raise RuntimeError(f"the roll has finished ({self._reason}); reset() to start another")
        # check_command's conversion, inline (this runs every step); on bad input check_command raises.
        try:
            left, right = command
            left, right = float(left), float(right)
        except (TypeError, ValueError):
            left = right = math.nan
        # (Comparisons written out, not chained: CPython 3.11 specializes only a comparison followed by a jump.)
        if not (left >= 0.0 and left < _INF and right >= 0.0 and right < _INF):
            self.check_command(command)
        if self._measurement is None:
            self._measure()  # the noise stream and the encoder advance once per step, measured or not
        self._command = (left, right)
        tmax, tau, rate, band, nband, r, load_static, load_lift, k_drag = self._step_constants
        cl = left if left < tmax else tmax
        cr = right if right < tmax else tmax
        n = self._n_sub
        if n == 1:
            sub = self._one_substep
        else:  # _substeps(n), its cache read inline (a stiff roll takes this branch every step)
            sub = self._substep_cache.get(n) or self._substeps(n)
        h, h2, h6, decay_half, decay_full, hj, h2j, h6j, hm, h2m, h6m = sub
        # Everything below is the simulator's cost: every name is a local, and the right-hand side
        # (eqs. 1-4) is written out where it is evaluated instead of called, saving a call and a
        # tuple per evaluation. The four evaluations of a sub-step are the stages 2, 3, 4 and the
        # evaluation at the new state, whose tire forces are stage 1 of the next sub-step (or step)
        # and, after the last sub-step, the step's slip, friction and load for truth() and record().
        # Each evaluation at (v, w_L, w_R) gives:
        #   F_z = max(0, Q_g M g - Q_g K_P v^2);  lambda_i = 1 - w_i r / v;
        #   F_x,i = mu_i(lambda_i) F_z, mu odd in lambda;
        #   the net wheel torques q_i = r F_x,i - T_i = J dw_i/dt, >= 0 at w_i <= 0 (a brake cannot
        #   drive the wheel backwards); the retarding force p = F_x,L + F_x,R + K_D v^2 = -M dv/dt.
        # 1/J and -1/M are folded into the step sizes (hj = h/J, hm = -h/M, ...), which saves ten
        # multiplications per sub-step and changes the result by floating-point reassociation only.
        exp = math.exp
        track_angles = self._track_angles
        # The state, and the tire forces and v^2 there, evaluated at the end of the last step.
        x, v, wl, wr, tl, tr, fl, fr, vv = self._state
        x_old, v_old = x, v
        al_, ar_ = self._angle
        laws = self._laws
        remaining = n  # a countdown: cheaper than creating a range per step for the usual n = 1
        # A symmetric step: both wheels in the same state, on the same surface, under the same
        # command, go through the same arithmetic, so their results are equal bit for bit and one
        # wheel is integrated for both (a third less work per sub-step). Every roll on a uniform
        # runway under a law that commands both wheels alike (truth runs of a symmetric law, open
        # loop) stays symmetric throughout. The loop is the two-wheel loop below with the right
        # wheel's lines left out (test_symmetric_step_equals_the_two_wheel_step holds them equal).
        if laws is not None:
            x, v, wl, wr, tl, tr, fl, fr, vv, fz, sl, sr, ml, mr, al_, ar_ = integrate(
                self._state, self._angle, (cl, cr), n, sub, self._step_constants, (laws[0], laws[2]), track_angles
            )
        elif wl == wr and tl == tr and cl == cr and al_ == ar_ and self._symmetric:
            l1, nl2, l3 = self._curves[:3]
            try:
                while remaining:
                    remaining -= 1
                    e = cl - tl
                    if e >= nband and e <= band:
                        tlh, tl1 = cl - e * decay_half, cl - e * decay_full
                    else:
                        tlh = lag_response(tl, cl, h2, decay_half, tau, rate)
                        tl1 = lag_response(tl, cl, h, decay_full, tau, rate)
                    q1l = r * fl - tl
                    if wl <= 0.0 and q1l < 0.0:
                        q1l = 0.0
                    p1 = fl + fl + k_drag * vv
                    v2, wl2 = v + h2m * p1, wl + h2j * q1l
                    vv = v2 * v2
                    fz = load_static - load_lift * vv
                    if fz < 0.0:
                        fz = 0.0
                    lam = 1.0 - wl2 * (r / v2)
                    if lam >= 0.0:
                        fl = (l1 * (1.0 - exp(nl2 * lam)) - l3 * lam) * fz
                    else:
                        fl = (l1 * (exp(-(nl2 * lam)) - 1.0) - l3 * lam) * fz
                    q2l = r * fl - tlh
                    if wl2 <= 0.0 and q2l < 0.0:
                        q2l = 0.0
                    p2 = fl + fl + k_drag * vv
                    v3, wl3 = v + h2m * p2, wl + h2j * q2l
                    vv = v3 * v3
                    fz = load_static - load_lift * vv
                    if fz < 0.0:
                        fz = 0.0
                    lam = 1.0 - wl3 * (r / v3)
                    if lam >= 0.0:
                        fl = (l1 * (1.0 - exp(nl2 * lam)) - l3 * lam) * fz
                    else:
                        fl = (l1 * (exp(-(nl2 * lam)) - 1.0) - l3 * lam) * fz
                    q3l = r * fl - tlh
                    if wl3 <= 0.0 and q3l < 0.0:
                        q3l = 0.0
                    p3 = fl + fl + k_drag * vv
                    v4, wl4 = v + hm * p3, wl + hj * q3l
                    vv = v4 * v4
                    fz = load_static - load_lift * vv
                    if fz < 0.0:
                        fz = 0.0
                    lam = 1.0 - wl4 * (r / v4)
                    if lam >= 0.0:
                        fl = (l1 * (1.0 - exp(nl2 * lam)) - l3 * lam) * fz
                    else:
                        fl = (l1 * (exp(-(nl2 * lam)) - 1.0) - l3 * lam) * fz
                    q4l = r * fl - tl1
                    if wl4 <= 0.0 and q4l < 0.0:
                        q4l = 0.0
                    p4 = fl + fl + k_drag * vv
                    x += h6 * (v + 2.0 * (v2 + v3) + v4)
                    if track_angles:
                        al_ += h6 * (wl + 2.0 * (wl2 + wl3) + wl4)
                    v += h6m * (p1 + 2.0 * (p2 + p3) + p4)
                    wl += h6j * (q1l + 2.0 * (q2l + q3l) + q4l)
                    if wl < 0.0:
                        wl = 0.0
                    tl = tl1
                    vv = v * v
                    fz = load_static - load_lift * vv
                    if fz < 0.0:
                        fz = 0.0
                    sl = 1.0 - wl * (r / v)
                    if sl >= 0.0:
                        el = exp(nl2 * sl)
                        ml = l1 * (1.0 - el) - l3 * sl
                    else:
                        el = exp(-(nl2 * sl))
                        ml = l1 * (el - 1.0) - l3 * sl
                    fl = ml * fz
                wr, tr, fr, sr, mr, er, ar_ = wl, tl, fl, sl, ml, el, al_
            except (ZeroDivisionError, OverflowError):
                v = math.nan  # diverged: fails the test below
        else:
            l1, nl2, l3, q1, nq2, q3 = self._curves
            try:
                while remaining:
                    remaining -= 1
                    # Actuator output at the stage times (t, t + h/2, t + h). Inside the band it is a plain
                    # lag (the usual case); lag_response handles the ramp at the rate limit.
                    e = cl - tl
                    if e >= nband and e <= band:
                        tlh, tl1 = cl - e * decay_half, cl - e * decay_full
                    else:
                        tlh = lag_response(tl, cl, h2, decay_half, tau, rate)
                        tl1 = lag_response(tl, cl, h, decay_full, tau, rate)
                    e = cr - tr
                    if e >= nband and e <= band:
                        trh, tr1 = cr - e * decay_half, cr - e * decay_full
                    else:
                        trh = lag_response(tr, cr, h2, decay_half, tau, rate)
                        tr1 = lag_response(tr, cr, h, decay_full, tau, rate)

                    # Stage 1 at (v, wl, wr), torques (tl, tr), from the forces already evaluated there.
                    q1l = r * fl - tl
                    if wl <= 0.0 and q1l < 0.0:
                        q1l = 0.0
                    q1r = r * fr - tr
                    if wr <= 0.0 and q1r < 0.0:
                        q1r = 0.0
                    p1 = fl + fr + k_drag * vv

                    # Stage 2 at the half step along stage 1, torques (tlh, trh).
                    v2, wl2, wr2 = v + h2m * p1, wl + h2j * q1l, wr + h2j * q1r
                    vv = v2 * v2
                    fz = load_static - load_lift * vv
                    if fz < 0.0:
                        fz = 0.0
                    ratio = r / v2
                    lam = 1.0 - wl2 * ratio
                    if lam >= 0.0:
                        fl = (l1 * (1.0 - exp(nl2 * lam)) - l3 * lam) * fz
                    else:
                        fl = (l1 * (exp(-(nl2 * lam)) - 1.0) - l3 * lam) * fz
                    lam = 1.0 - wr2 * ratio
                    if lam >= 0.0:
                        fr = (q1 * (1.0 - exp(nq2 * lam)) - q3 * lam) * fz
                    else:
                        fr = (q1 * (exp(-(nq2 * lam)) - 1.0) - q3 * lam) * fz
                    q2l = r * fl - tlh
                    if wl2 <= 0.0 and q2l < 0.0:
                        q2l = 0.0
                    q2r = r * fr - trh
                    if wr2 <= 0.0 and q2r < 0.0:
                        q2r = 0.0
                    p2 = fl + fr + k_drag * vv

                    # Stage 3 at the half step along stage 2, torques (tlh, trh).
                    v3, wl3, wr3 = v + h2m * p2, wl + h2j * q2l, wr + h2j * q2r
                    vv = v3 * v3
                    fz = load_static - load_lift * vv
                    if fz < 0.0:
                        fz = 0.0
                    ratio = r / v3
                    lam = 1.0 - wl3 * ratio
                    if lam >= 0.0:
                        fl = (l1 * (1.0 - exp(nl2 * lam)) - l3 * lam) * fz
                    else:
                        fl = (l1 * (exp(-(nl2 * lam)) - 1.0) - l3 * lam) * fz
                    lam = 1.0 - wr3 * ratio
                    if lam >= 0.0:
                        fr = (q1 * (1.0 - exp(nq2 * lam)) - q3 * lam) * fz
                    else:
                        fr = (q1 * (exp(-(nq2 * lam)) - 1.0) - q3 * lam) * fz
                    q3l = r * fl - tlh
                    if wl3 <= 0.0 and q3l < 0.0:
                        q3l = 0.0
                    q3r = r * fr - trh
                    if wr3 <= 0.0 and q3r < 0.0:
                        q3r = 0.0
                    p3 = fl + fr + k_drag * vv

                    # Stage 4 at the full step along stage 3, torques (tl1, tr1).
                    v4, wl4, wr4 = v + hm * p3, wl + hj * q3l, wr + hj * q3r
                    vv = v4 * v4
                    fz = load_static - load_lift * vv
                    if fz < 0.0:
                        fz = 0.0
                    ratio = r / v4
                    lam = 1.0 - wl4 * ratio
                    if lam >= 0.0:
                        fl = (l1 * (1.0 - exp(nl2 * lam)) - l3 * lam) * fz
                    else:
                        fl = (l1 * (exp(-(nl2 * lam)) - 1.0) - l3 * lam) * fz
                    lam = 1.0 - wr4 * ratio
                    if lam >= 0.0:
                        fr = (q1 * (1.0 - exp(nq2 * lam)) - q3 * lam) * fz
                    else:
                        fr = (q1 * (exp(-(nq2 * lam)) - 1.0) - q3 * lam) * fz
                    q4l = r * fl - tl1
                    if wl4 <= 0.0 and q4l < 0.0:
                        q4l = 0.0
                    q4r = r * fr - tr1
                    if wr4 <= 0.0 and q4r < 0.0:
                        q4r = 0.0
                    p4 = fl + fr + k_drag * vv

                    x += h6 * (v + 2.0 * (v2 + v3) + v4)
                    if track_angles:
                        al_ += h6 * (wl + 2.0 * (wl2 + wl3) + wl4)
                        ar_ += h6 * (wr + 2.0 * (wr2 + wr3) + wr4)
                    v += h6m * (p1 + 2.0 * (p2 + p3) + p4)
                    wl += h6j * (q1l + 2.0 * (q2l + q3l) + q4l)
                    wr += h6j * (q1r + 2.0 * (q2r + q3r) + q4r)
                    # A stage may overshoot a stopping wheel slightly below zero; the brake holds it at 0.
                    if wl < 0.0:
                        wl = 0.0
                    if wr < 0.0:
                        wr = 0.0
                    tl, tr = tl1, tr1

                    # The evaluation at the new state (as _evaluate), keeping slip, friction and
                    # exp(-b2 |lambda|) for the step's outputs and sub-step count.
                    vv = v * v
                    fz = load_static - load_lift * vv
                    if fz < 0.0:
                        fz = 0.0
                    ratio = r / v
                    sl = 1.0 - wl * ratio
                    if sl >= 0.0:
                        el = exp(nl2 * sl)
                        ml = l1 * (1.0 - el) - l3 * sl
                    else:
                        el = exp(-(nl2 * sl))
                        ml = l1 * (el - 1.0) - l3 * sl
                    sr = 1.0 - wr * ratio
                    if sr >= 0.0:
                        er = exp(nq2 * sr)
                        mr = q1 * (1.0 - er) - q3 * sr
                    else:
                        er = exp(-(nq2 * sr))
                        mr = q1 * (er - 1.0) - q3 * sr
                    fl, fr = ml * fz, mr * fz
            except (ZeroDivisionError, OverflowError):
                v = math.nan  # diverged: fails the test below
        self.substeps_taken += n
        # Finite (NaN fails every comparison) and still rolling; else the last finite state is kept.
        total = x + v + wl + wr
        if track_angles:
            total += al_ + ar_
        if not (v > 0.0 and total > -_INF and total < _INF):
            self._reason = REASON_DIVERGED
            return
        k = self._k = self._k + 1
        t = self._t = k * self.dt
        self._state = (x, v, wl, wr, tl, tr, fl, fr, vv)
        # The next step's measurement, drawn now (as _measure): every step draws once, measured or not.
        sensor_measure = self._sensor_measure
        if sensor_measure is None:
            next_noise = self._next_noise
            if next_noise is None:  # ideal sensors: the truth
                m_v, m_wl, m_wr, m_tl, m_tr = v, wl, wr, tl, tr
            else:  # Sensors.measure without an encoder, inline
                noise = next_noise()
                m_v, m_wl, m_wr = v + noise[0], wl + noise[1], wr + noise[2]
                m_tl, m_tr = tl + noise[3], tr + noise[4]
            m = new_measurement(Measurement)  # Measurement(k, t, m_v, ...), see new_measurement
            m.step = k
            m.time = t
            m.speed = m_v
            m.wheel_rates = (m_wl, m_wr)
            m.torques = (m_tl, m_tr)
        else:
            self._angle = (al_, ar_)
            m = sensor_measure(k, t, v, self._angle, (wl, wr), (tl, tr))
            m_v, (m_wl, m_wr), (m_tl, m_tr) = m.speed, m.wheel_rates, m.torques
        self._measurement = m
        if x < self._next_start:
            self._row = (left, right, t, x, v, wl, wr, sl, sr, ml, mr, fz, tl, tr, self._segment,
                         m_v, m_wl, m_wr, m_tl, m_tr)  # fmt: skip
            # _stiff_count, inline.
            if laws is None:
                b12l, b3l, b12r, b3r = self._slopes
                slope_l = b12l * el - b3l
                slope_r = b12r * er - b3r
                if slope_l < 0.0:
                    slope_l = -slope_l
                if slope_r < 0.0:
                    slope_r = -slope_r
            else:
                slope_l, slope_r = laws[1](sl), laws[3](sr)
            stiff = self._stiffness_gain * fz * (slope_l if slope_l >= slope_r else slope_r) / v
            if stiff <= 1.0:
                self._n_sub = 1
            else:
                n = math.ceil(stiff)
                self._n_sub = n if n < self._max_substeps else self._max_substeps
        else:
            # Rare (once per transition): the segment under the start of the next step, and the
            # evaluation again with its curves.
            seg = self._segment
            while seg + 1 < len(self._starts) and x >= self._starts[seg + 1]:
                seg += 1
            self._enter_segment(seg)
            self._evaluate((left, right))
        if v <= self._stop_speed:
            self._finish_at_stop(v_old, x_old)
        elif k >= self._max_steps:
            self._reason = REASON_MAX_TIME

    def _finish_at_stop(self, v_old: float, x_old: float) -> None:
        """End the roll, locating the stop-speed crossing inside the last step.

        Linear in v and cubic Hermite in x (slopes v_old, v): both exact at constant deceleration.
        """
        dt, stop = self.dt, self.config.stop_speed
        x, v = self._state[:2]
        s = (v_old - stop) / (v_old - v) if v_old > v else 1.0
        s2, s3 = s * s, s * s * s
        self._stop_distance = (
            (2 * s3 - 3 * s2 + 1) * x_old + (s3 - 2 * s2 + s) * dt * v_old + (-2 * s3 + 3 * s2) * x + (s3 - s2) * dt * v
        )
        self._stop_time = (self._k - 1 + s) * dt
        self._reason = REASON_STOPPED


LandingSim = Plant
"""The name the issue's contract also uses for :class:`Plant`."""
