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

A brake cannot drive a wheel backwards: w >= 0, and a stopped wheel stays
stopped while the brake torque holds it (r F_x <= T_b). For negative slip (the
wheel faster than the ground, e.g. free roll under drag) the friction is the
odd extension mu(-lambda) = -mu(lambda), which bounds it by the peak.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from ebrake_sim.actuator import ActuatorParams, lag_response, load_actuator
from ebrake_sim.aircraft import AircraftParams, load_aircraft
from ebrake_sim.checks import check_int, check_number
from ebrake_sim.friction import Burckhardt
from ebrake_sim.runway import Scenario, load_scenario
from ebrake_sim.sensors import Measurement, SensorParams, Sensors, load_sensors

REASON_STOPPED = "stopped"
"""The ground speed reached ``LandingConfig.stop_speed``: the normal end of a roll."""
REASON_MAX_TIME = "max_time"
"""The roll lasted ``LandingConfig.max_time`` without reaching the stop speed."""
REASON_DIVERGED = "diverged"
"""The integration produced a non-finite state; the last finite state was kept."""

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


def _wheel_rhs(
    aircraft: AircraftParams, left: Burckhardt, right: Burckhardt
) -> Callable[..., tuple[float, float, float]]:
    """Right-hand side (dv/dt, dw_L/dt, dw_R/dt) for fixed surfaces, constants bound as locals for speed."""
    r = aircraft.wheel_radius
    inv_mass = 1.0 / aircraft.mass
    r_over_j = r / aircraft.wheel_inertia
    inv_j = 1.0 / aircraft.wheel_inertia
    load_static = aircraft.load_share * aircraft.mass * aircraft.gravity
    load_lift = aircraft.load_share * aircraft.lift_coefficient
    k_drag = aircraft.drag_coefficient
    l1, l2, l3 = left.b1, left.b2, left.b3
    q1, q2, q3 = right.b1, right.b2, right.b3
    exp = math.exp

    def rhs(v: float, wl: float, wr: float, tl: float, tr: float) -> tuple[float, float, float]:
        v2 = v * v
        fz = load_static - load_lift * v2
        if fz < 0.0:
            fz = 0.0
        ratio = r / v
        lam = 1.0 - wl * ratio
        if lam >= 0.0:
            fl = (l1 * (1.0 - exp(-l2 * lam)) - l3 * lam) * fz
        else:
            fl = (l1 * (exp(l2 * lam) - 1.0) - l3 * lam) * fz
        lam = 1.0 - wr * ratio
        if lam >= 0.0:
            fr = (q1 * (1.0 - exp(-q2 * lam)) - q3 * lam) * fz
        else:
            fr = (q1 * (exp(q2 * lam) - 1.0) - q3 * lam) * fz
        al = r_over_j * fl - tl * inv_j
        if wl <= 0.0 and al < 0.0:
            al = 0.0
        ar = r_over_j * fr - tr * inv_j
        if wr <= 0.0 and ar < 0.0:
            ar = 0.0
        return -(fl + fr + k_drag * v2) * inv_mass, al, ar

    return rhs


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

    Raises
    ------
    ValueError
        Unknown scenario, or a touchdown speed not above the stop speed.
    """

    def __init__(
        self, scenario: Scenario | str, aircraft: AircraftParams | None = None, config: LandingConfig | None = None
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
        act = self.config.actuator
        self._tau, self._rate, self._tmax = act.time_constant, act.rate_limit, act.max_torque
        self._segments = self.scenario.segments
        self._starts = self.scenario.starts
        self._curves = [tuple(self.scenario.curves[name] for name in seg.surfaces) for seg in self._segments]
        self._optimum = [
            (tuple(c.optimal_slip for c in pair), tuple(c.peak_friction for c in pair)) for pair in self._curves
        ]
        # rho dt / stiffness_step = gain * F_z |dmu/dlambda| / v (module docstring)
        self._stiffness_gain = (
            self.aircraft.wheel_radius**2 * self.dt / (self.aircraft.wheel_inertia * self.config.stiffness_step)
        )
        self._measurement: Measurement | None = None
        self._rhs_cache: dict[int, Callable[..., tuple[float, float, float]]] = {}
        self._substep_cache: dict[int, tuple[float, float, float, float, float]] = {}
        self._sensors = Sensors(self.config.sensors, self.dt, self.config.sensor_noise)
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
        self._x = 0.0
        self._v = v0
        self._w = (w0, w0)
        self._angle = (0.0, 0.0)
        self._torque = (t0, t0)
        self._command = (t0, t0)
        self._segment = 0
        self._reason = ""
        self._stop_distance = math.nan
        self._stop_time = math.nan
        self.substeps_taken = 0
        self._sensors.reset(self.seed, (0.0, 0.0), (w0, w0))
        self._enter_segment(self._segment)
        self._refresh()

    @property
    def step_index(self) -> int:
        """Index k of the current step."""
        return self._k

    @property
    def time(self) -> float:
        """Sim time t_k = k dt of the current step, s."""
        return self._k * self.dt

    @property
    def position(self) -> float:
        """Distance rolled at the current step, m."""
        return self._x

    @property
    def segment(self) -> int:
        """Index of the runway segment under the wheels at the current step."""
        return self._segment

    @property
    def finished(self) -> bool:
        """True once the roll has ended (see :attr:`reason`)."""
        return bool(self._reason)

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
        self._segment = index
        self._next_start = self._starts[index + 1] if index + 1 < len(self._starts) else math.inf
        rhs = self._rhs_cache.get(index)
        if rhs is None:
            left, right = self._curves[index]
            rhs = self._rhs_cache[index] = _wheel_rhs(self.aircraft, left, right)
        self._rhs = rhs

    def _refresh(self) -> None:
        """Derived outputs of the current state (slip, friction, load) and the sub-step count of the next step."""
        v = self._v
        fz = self.aircraft.normal_load(v)
        left, right = self._curves[self._segment]
        r = self.aircraft.wheel_radius
        sl = (v - r * self._w[0]) / v
        sr = (v - r * self._w[1]) / v
        el = math.exp(-left.b2 * abs(sl))
        er = math.exp(-right.b2 * abs(sr))
        ml = left.b1 * (1.0 - el) - left.b3 * abs(sl)
        mr = right.b1 * (1.0 - er) - right.b3 * abs(sr)
        self._slip = (sl, sr)
        self._mu = (ml if sl >= 0.0 else -ml, mr if sr >= 0.0 else -mr)
        self._fz = fz
        slope = max(abs(left.b1 * left.b2 * el - left.b3), abs(right.b1 * right.b2 * er - right.b3))
        n = math.ceil(self._stiffness_gain * fz * slope / v)
        self._n_sub = 1 if n <= 1 else min(n, self.config.max_substeps)
        self._measurement = None

    def measure(self) -> Measurement:
        """What the sensors report at the current step (drawn once per step, then cached)."""
        if self._measurement is None:
            self._measurement = self._sensors.measure(
                self._k, self._k * self.dt, self._v, self._angle, self._w, self._torque
            )
        return self._measurement

    def truth(self) -> Truth:
        """Ground truth at the current step."""
        seg = self._segment
        lam_opt, mu_opt = self._optimum[seg]
        return Truth(
            step=self._k,
            time=self._k * self.dt,
            position=self._x,
            speed=self._v,
            wheel_rates=self._w,
            surfaces=self._segments[seg].surfaces,
            optimal_slip=lam_opt,
            peak_friction=mu_opt,
            slip=self._slip,
            friction=self._mu,
            normal_load=(self._fz, self._fz),
            torques=self._torque,
        )

    def record(self) -> tuple:
        """Flat row of the current truth for fast logging (see ``landing.TRUTH_COLUMNS``)."""
        w, slip, mu, torque = self._w, self._slip, self._mu, self._torque
        return (self._k * self.dt, self._x, self._v, w[0], w[1], slip[0], slip[1], mu[0], mu[1], self._fz,
                torque[0], torque[1], self._segment)  # fmt: skip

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
        left, right = self.check_command(command)
        if self._measurement is None:
            self.measure()  # the noise stream and the encoder advance once per step, measured or not
        self._command = (left, right)
        tmax = self._tmax
        cl = left if left < tmax else tmax
        cr = right if right < tmax else tmax
        n = self._n_sub
        sub = self._substep_cache.get(n)
        if sub is None:
            h = self.dt / n
            sub = self._substep_cache[n] = (
                h,
                h / 2.0,
                h / 6.0,
                math.exp(-h / (2.0 * self._tau)),
                math.exp(-h / self._tau),
            )
        h, h2, h6, decay_half, decay_full = sub
        tau, rate, rhs = self._tau, self._rate, self._rhs
        band = rate * tau
        x, v = self._x, self._v
        wl, wr = self._w
        al_, ar_ = self._angle
        tl, tr = self._torque
        try:
            for _ in range(n):
                # Inside the band the actuator is a plain lag (the usual case); lag_response handles the ramp.
                e = cl - tl
                if -band <= e <= band:
                    tlh, tl1 = cl - e * decay_half, cl - e * decay_full
                else:
                    tlh, tl1 = (
                        lag_response(tl, cl, h2, decay_half, tau, rate),
                        lag_response(tl, cl, h, decay_full, tau, rate),
                    )
                e = cr - tr
                if -band <= e <= band:
                    trh, tr1 = cr - e * decay_half, cr - e * decay_full
                else:
                    trh, tr1 = (
                        lag_response(tr, cr, h2, decay_half, tau, rate),
                        lag_response(tr, cr, h, decay_full, tau, rate),
                    )
                k1v, k1l, k1r = rhs(v, wl, wr, tl, tr)
                v2, wl2, wr2 = v + h2 * k1v, wl + h2 * k1l, wr + h2 * k1r
                k2v, k2l, k2r = rhs(v2, wl2, wr2, tlh, trh)
                v3, wl3, wr3 = v + h2 * k2v, wl + h2 * k2l, wr + h2 * k2r
                k3v, k3l, k3r = rhs(v3, wl3, wr3, tlh, trh)
                v4, wl4, wr4 = v + h * k3v, wl + h * k3l, wr + h * k3r
                k4v, k4l, k4r = rhs(v4, wl4, wr4, tl1, tr1)
                x += h6 * (v + 2.0 * (v2 + v3) + v4)
                al_ += h6 * (wl + 2.0 * (wl2 + wl3) + wl4)
                ar_ += h6 * (wr + 2.0 * (wr2 + wr3) + wr4)
                v += h6 * (k1v + 2.0 * (k2v + k3v) + k4v)
                wl += h6 * (k1l + 2.0 * (k2l + k3l) + k4l)
                wr += h6 * (k1r + 2.0 * (k2r + k3r) + k4r)
                # A stage may overshoot a stopping wheel slightly below zero; the brake holds it at 0.
                if wl < 0.0:
                    wl = 0.0
                if wr < 0.0:
                    wr = 0.0
                tl, tr = tl1, tr1
            finite = math.isfinite(x + v + wl + wr + al_ + ar_) and v > 0.0
        except (ZeroDivisionError, OverflowError):
            finite = False
        self.substeps_taken += n
        if not finite:
            self._reason = REASON_DIVERGED
            return
        v_old, x_old = self._v, self._x
        self._k += 1
        self._x, self._v = x, v
        self._w = (wl, wr)
        self._angle = (al_, ar_)
        self._torque = (tl, tr)
        if x >= self._next_start:
            seg = self._segment
            while seg + 1 < len(self._starts) and x >= self._starts[seg + 1]:
                seg += 1
            self._enter_segment(seg)
        self._refresh()
        if v <= self._stop_speed:
            self._finish_at_stop(v_old, x_old)
        elif self._k >= self._max_steps:
            self._reason = REASON_MAX_TIME

    def _finish_at_stop(self, v_old: float, x_old: float) -> None:
        """End the roll, locating the stop-speed crossing inside the last step.

        Linear in v and cubic Hermite in x (slopes v_old, v): both exact at constant deceleration.
        """
        dt, v, x, stop = self.dt, self._v, self._x, self.config.stop_speed
        s = (v_old - stop) / (v_old - v) if v_old > v else 1.0
        s2, s3 = s * s, s * s * s
        self._stop_distance = (
            (2 * s3 - 3 * s2 + 1) * x_old + (s3 - 2 * s2 + s) * dt * v_old + (-2 * s3 + 3 * s2) * x + (s3 - s2) * dt * v
        )
        self._stop_time = (self._k - 1 + s) * dt
        self._reason = REASON_STOPPED


LandingSim = Plant
"""The name the issue's contract also uses for :class:`Plant`."""
