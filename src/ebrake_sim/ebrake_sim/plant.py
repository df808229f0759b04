"""The landing-roll plant of eqs. (1)-(4), advanced one fixed step at a time.

State: distance rolled x, ground speed v, wheel rates w_L, w_R, wheel angles (for the encoder)
and the two actuator torques T_L, T_R. Per step of dt = 1 / rate_hz the brake command is held
(zero-order hold, as a digital controller outputs it) and the dynamics are integrated by the
right-hand side of ``plant_rhs`` (classical RK4 in as many sub-steps as the stiffness needs), one
integrator compiled per runway segment for the friction laws under its two wheels. The surface
under each wheel is the one at the position of the start of the step, so a transition takes effect
on the first step that starts past it (at most v dt, 5 cm at 50 m/s and 1 kHz, late).

A step whose two wheels are in the same state, on the same law and under the same command
integrates one wheel for both: the arithmetic, and so the result, is the same bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from ebrake_common.actuator import ActuatorParams, load_actuator
from ebrake_common.aircraft import AircraftParams, load_aircraft
from ebrake_common.checks import check_int, check_number
from ebrake_common.measurement import Measurement, new_measurement
from ebrake_sim.plant_rhs import RhsConstants, compile_rhs, substep_constants
from ebrake_sim.plant_truth import MEASURED_COLUMNS, TRUTH_COLUMNS, Truth
from ebrake_sim.runway import Scenario, load_scenario
from ebrake_sim.sensors import SensorParams, Sensors, load_sensors

REASON_STOPPED = "stopped"
"""The ground speed reached ``LandingConfig.stop_speed``: the normal end of a roll."""
REASON_MAX_TIME = "max_time"
"""The roll lasted ``LandingConfig.max_time`` without reaching the stop speed."""
REASON_DIVERGED = "diverged"
"""The integration produced a non-finite state; the last finite state was kept."""

_INF = math.inf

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
        Largest rho h per RK4 sub-step (see ``plant_rhs``), in (0, 2.5] (RK4 is unstable beyond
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
        True: a law that offers its scalar form as statements (Burckhardt) is written inline in the
        integrator, every other law is called. False: every law is called (``scalar_functions``);
        the result is the same bit for bit (``tests/test_sim_plant_laws.py`` runs both).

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
        "_max_steps", "_stop_speed", "_max_torque",
        "_segments", "_starts", "_optimum", "_segment_rhs",
        "_substep_cache", "_one_substep", "_sensors", "_sensor_measure", "_track_angles",
        # state of the current step
        "substeps_taken", "_k", "_t", "_state", "_angle", "_command", "_reason",
        "_stop_distance", "_stop_time", "_segment", "_next_start", "_rhs", "_integrate", "_integrate_symmetric",
        "_symmetric", "_row", "_n_sub", "_measurement", "_next_noise",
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
        self._segments = self.scenario.segments
        self._starts = self.scenario.starts
        curves = [tuple(self.scenario.curves[name] for name in seg.surfaces) for seg in self._segments]
        self._optimum = [(tuple(c.optimal_slip for c in pair), tuple(c.peak_friction for c in pair)) for pair in curves]
        a, act = self.aircraft, self.config.actuator
        self._max_torque = act.max_torque
        # The wheel angles only feed the encoder: without one they are not integrated (they stay 0).
        self._track_angles = self.config.sensor_noise and self.config.sensors.encoder_counts > 0
        constants = RhsConstants(
            wheel_radius=a.wheel_radius,
            static_load=a.load_share * a.mass * a.gravity,
            lift_load=a.load_share * a.lift_coefficient,
            drag_coefficient=a.drag_coefficient,
            time_constant=act.time_constant,
            rate_limit=act.rate_limit,
            stiffness_gain=a.wheel_radius**2 * self.dt / (a.wheel_inertia * self.config.stiffness_step),
            max_substeps=self.config.max_substeps,
        )
        self._segment_rhs = [compile_rhs(pair, constants, fast_path, self._track_angles) for pair in curves]
        self._substep_cache: dict[int, tuple[float, ...]] = {}
        self._one_substep = self._substeps(1)
        self._sensors = Sensors(self.config.sensors, self.dt, self.config.sensor_noise)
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
        """Make segment ``index`` current: its integrator for the step and the position where the next begins."""
        self._segment = index
        self._next_start = self._starts[index + 1] if index + 1 < len(self._starts) else math.inf
        self._rhs = rhs = self._segment_rhs[index]
        self._integrate, self._integrate_symmetric = rhs.step, rhs.step_symmetric
        self._symmetric = rhs.step_symmetric is not None  # the same law under both wheels

    def _evaluate(self, command: tuple[float, float]) -> None:
        """Tire forces, slip, friction and load at the current state, the row, and the next sub-step count.

        The evaluation that ends each sub-step of :meth:`step`; needed at touchdown and when a step
        enters a new segment, whose laws the step did not use. ``command`` is the one that led to
        this step (see :meth:`record`).
        """
        x, v, wl, wr, tl, tr, _, _, _ = self._state
        m = self._measurement
        measured = _NO_MEASUREMENT if m is None else (m.speed, *m.wheel_rates, *m.torques)
        fl, fr, vv, fz, sl, sr, ml, mr, self._n_sub = self._rhs.evaluate(v, wl, wr)
        self._state = (x, v, wl, wr, tl, tr, fl, fr, vv)
        self._row = (*command, self._t, x, v, wl, wr, sl, sr, ml, mr, fz, tl, tr, self._segment, *measured)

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
        """``plant_rhs.substep_constants`` of ``n`` sub-steps of h = dt / n (cached)."""
        sub = self._substep_cache.get(n)
        if sub is None:
            tau = self.config.actuator.time_constant
            sub = self._substep_cache[n] = substep_constants(self.dt, n, tau, self.aircraft.wheel_inertia,
                                                              self.aircraft.mass)  # fmt: skip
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
        tmax = self._max_torque
        cl = left if left < tmax else tmax
        cr = right if right < tmax else tmax
        n = self._n_sub
        if n == 1:
            sub = self._one_substep
        else:  # _substeps(n), its cache read inline (a stiff roll takes this branch every step)
            sub = self._substep_cache.get(n) or self._substeps(n)
        state, angles = self._state, self._angle
        x_old, v_old, wl, wr, tl, tr, _, _, _ = state
        # A symmetric step: both wheels in the same state, on the same law, under the same command go
        # through the same arithmetic, so one wheel is integrated for both (a third less work per
        # sub-step). A roll on a uniform runway under a law that commands both wheels alike (truth
        # runs of a symmetric law, open loop) stays symmetric throughout.
        if wl == wr and tl == tr and cl == cr and angles[0] == angles[1] and self._symmetric:
            out = self._integrate_symmetric(state, angles, cl, n, sub)
        else:
            out = self._integrate(state, angles, cl, cr, n, sub)
        self.substeps_taken += n
        if out is None:  # the last finite state is kept
            self._reason = REASON_DIVERGED
            return
        x, v, wl, wr, tl, tr, fl, fr, vv, fz, sl, sr, ml, mr, al_, ar_, n = out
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
            self._n_sub = n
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
