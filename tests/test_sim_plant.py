"""The plant against independent truth: energy, a closed-form stop, RK4 order, determinism, bad input."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import simpson

from ebrake_common.aircraft import load_aircraft
from ebrake_common.friction import ROADS
from ebrake_sim.landing import LandingConfig, LandingRecorder, LandingResult, Plant, simulate_landing
from ebrake_sim.laws import ConstantTorque, SlipPI
from ebrake_sim.runway import load_scenario
from ebrake_sim.sensors import SensorParams

AIRCRAFT = load_aircraft()
TRUTH_RUN = LandingConfig(sensor_noise=False)


def _pi() -> SlipPI:
    return SlipPI(target_slip=0.1, wheel_radius=AIRCRAFT.wheel_radius, kp=2.0e4, ki=2.0e5, max_torque=8000.0)


def _energy_residuals(r: LandingResult) -> tuple[float, float]:
    """Relative residuals of the aircraft and of the wheel energy balance, by Simpson's rule on the samples."""
    fx = r.friction * r.normal_load
    drag = AIRCRAFT.drag_coefficient * r.speed**2
    ke_aircraft = 0.5 * AIRCRAFT.mass * (r.speed[0] ** 2 - r.speed[-1] ** 2)
    work_on_aircraft = simpson((fx.sum(axis=1) + drag) * r.speed, x=r.time)
    ke_wheels = 0.5 * AIRCRAFT.wheel_inertia * ((r.wheel_rate[0] ** 2).sum() - (r.wheel_rate[-1] ** 2).sum())
    brake_work = simpson((r.torque * r.wheel_rate).sum(axis=1), x=r.time)
    tire_work_on_wheels = simpson((AIRCRAFT.wheel_radius * fx * r.wheel_rate).sum(axis=1), x=r.time)
    aircraft = (work_on_aircraft - ke_aircraft) / ke_aircraft
    # The wheels' kinetic energy is a small difference of two large flows; scale by the flow.
    wheels = (brake_work - tire_work_on_wheels - ke_wheels) / brake_work
    return aircraft, wheels


@pytest.mark.parametrize("make_law", [lambda: ConstantTorque(2500.0), _pi], ids=["constant", "slip-pi"])
def test_kinetic_energy_lost_equals_work_of_tire_forces_and_drag(make_law):
    fine = dataclasses.replace(TRUTH_RUN, rate_hz=2000.0)
    coarse_residual = _energy_residuals(simulate_landing("Wet", AIRCRAFT, make_law(), TRUTH_RUN))
    fine_residual = _energy_residuals(simulate_landing("Wet", AIRCRAFT, make_law(), fine))
    assert abs(coarse_residual[0]) < 1e-7 and abs(coarse_residual[1]) < 1e-5
    # A modelling error (a missing factor, a wrong sign) would not shrink with the step; discretization does.
    assert abs(fine_residual[0]) < abs(coarse_residual[0]) / 4 and abs(fine_residual[1]) < abs(coarse_residual[1]) / 4


def test_constant_friction_without_aerodynamics_stops_at_the_closed_form():
    """Locked wheels from touchdown: F_x = mu(1) Q_g M g per wheel, a = 2 mu(1) Q_g g."""
    aircraft = dataclasses.replace(AIRCRAFT, drag_coefficient=0.0, lift_coefficient=0.0)
    config = dataclasses.replace(TRUTH_RUN, initial_slip=1.0, initial_torque=8000.0, stop_speed=0.5)
    r = simulate_landing("Dry", aircraft, ConstantTorque(8000.0), config)
    a = 2.0 * ROADS["dry"].mu(1.0) * aircraft.load_share * aircraft.gravity
    v0, vs = aircraft.touchdown_speed, config.stop_speed
    assert r.reason == "stopped"
    assert np.all(r.wheel_rate == 0.0) and np.all(r.slip == 1.0)
    assert r.stopping_time == pytest.approx((v0 - vs) / a, rel=1e-12)
    assert r.stopping_distance == pytest.approx((v0**2 - vs**2) / (2.0 * a), rel=1e-12)
    # ... which is v0^2 / (2a) and v0 / a for a stop at rest:
    assert r.stopping_distance + vs**2 / (2 * a) == pytest.approx(v0**2 / (2 * a), rel=1e-12)
    assert np.allclose(r.speed, v0 - a * r.time, rtol=0, atol=1e-10)


def test_rk4_error_falls_at_fourth_order():
    """Halving the step divides the error by 16, on a smooth case (no rate limit, no transition)."""
    aircraft = dataclasses.replace(AIRCRAFT, wheel_inertia=10 * AIRCRAFT.wheel_inertia)  # keeps rho h < 1: no sub-steps

    def final_state(rate: float) -> np.ndarray:
        config = dataclasses.replace(TRUTH_RUN, rate_hz=rate, max_time=0.5, initial_torque=1000.0)
        plant = Plant("Wet", aircraft, config)
        while not plant.finished:
            plant.step((1500.0, 1500.0))
        assert plant.substeps_taken == plant.step_index
        t = plant.truth()
        return np.array([t.position, t.speed, t.wheel_rates[0]])

    reference = final_state(32000.0)
    errors = [np.abs(final_state(rate) - reference) for rate in (250.0, 500.0, 1000.0)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 3.7) & (orders < 4.3)), orders


def test_stiff_free_roll_is_sub_stepped_and_stable():
    """An unbraked wheel on dry at 8 m/s (rho dt = 11 at 1 kHz) free-rolls only thanks to the sub-steps."""
    config = dataclasses.replace(TRUTH_RUN, touchdown_speed=8.0, max_time=0.5)
    plant = Plant("Dry", AIRCRAFT, config)
    while not plant.finished:
        plant.step((0.0, 0.0))
        assert abs(plant.truth().slip[0]) < 1e-4
    assert plant.reason == "max_time"
    assert plant.substeps_taken > 5 * plant.step_index
    # Plain RK4 at dt settles on a spurious fixed point: 11 % slip and mu = 1.13 with no brake torque.
    plain = Plant("Dry", AIRCRAFT, dataclasses.replace(config, max_substeps=1))
    while not plain.finished:
        plain.step((0.0, 0.0))
    assert plain.truth().slip[0] > 0.1


def test_state_stays_finite_under_bang_bang_braking_with_noise():
    def bang_bang(m):
        on = (m.step // 50) % 2 == 0
        return (8000.0, 8000.0) if on else (0.0, 0.0)

    r = simulate_landing("SDS", AIRCRAFT, bang_bang, LandingConfig(), seed=3)
    assert r.reason == "stopped"
    for name in ("position", "speed", "wheel_rate", "slip", "friction", "torque", "measured_speed"):
        assert np.all(np.isfinite(getattr(r, name))), name
    assert np.all(r.wheel_rate >= 0.0) and np.all(r.slip <= 1.0) and np.all(r.slip > -0.01)
    assert np.all(r.normal_load >= 0.0) and np.all((r.torque >= 0.0) & (r.torque <= 8000.0))
    assert np.all(np.diff(r.position) > 0.0)


def test_locked_wheel_stays_locked_while_the_brake_holds_it():
    r = simulate_landing("Snow", AIRCRAFT, ConstantTorque(8000.0), TRUTH_RUN)
    locked = r.wheel_rate[:, 0] == 0.0
    first = int(np.argmax(locked))
    assert first > 0 and np.all(locked[first:]) and np.all(r.slip[first:] == 1.0)


def test_truth_is_consistent_with_the_model():
    r = simulate_landing("DSW", AIRCRAFT, _pi(), TRUTH_RUN)
    assert r.speed[0] == AIRCRAFT.touchdown_speed and np.all(r.wheel_rate[0] == 50.0 / AIRCRAFT.wheel_radius)
    assert np.allclose(r.slip, (r.speed[:, None] - AIRCRAFT.wheel_radius * r.wheel_rate) / r.speed[:, None])
    mu = np.array(
        [
            [ROADS[s].mu(lam) for s, lam in zip(row, lams, strict=True)]
            for row, lams in zip(r.surface, r.slip, strict=True)
        ]
    )
    assert np.allclose(r.friction, mu, rtol=1e-12, atol=1e-15)
    assert np.allclose(r.normal_load[:, 0], [AIRCRAFT.normal_load(v) for v in r.speed])
    assert np.all(r.optimal_slip == np.vectorize(lambda s: ROADS[s].optimal_slip)(r.surface))
    # Each step uses the surface where the step starts; a transition shows on the first step past it.
    scenario = load_scenario("DSW")
    expected = [scenario.segments[scenario.segment_index(x)].surfaces[0] for x in r.position]
    assert list(r.surface[:, 0]) == expected
    assert r.reason == "stopped" and r.position[-2] < r.stopping_distance <= r.position[-1]
    assert r.time[-2] < r.stopping_time <= r.time[-1] and r.speed[-2] > 5.0 >= r.speed[-1]
    assert np.isnan(r.command[-1]).all() and not np.isnan(r.command[:-1]).any()


def test_seeded_noise_is_reproducible_and_off_for_truth_runs():
    config = LandingConfig(max_time=2.0)
    a = simulate_landing("Wet", AIRCRAFT, ConstantTorque(2000.0), config, seed=11)
    b = simulate_landing("Wet", AIRCRAFT, ConstantTorque(2000.0), config, seed=11)
    c = simulate_landing("Wet", AIRCRAFT, ConstantTorque(2000.0), config, seed=12)
    assert np.array_equal(a.measured_wheel_rate, b.measured_wheel_rate)
    assert not np.array_equal(a.measured_wheel_rate, c.measured_wheel_rate)
    sensors = config.sensors
    assert np.std(a.measured_speed - a.speed) == pytest.approx(sensors.speed_noise, rel=0.1)
    assert np.std(a.measured_wheel_rate - a.wheel_rate) == pytest.approx(sensors.wheel_rate_noise, rel=0.1)
    assert np.std(a.measured_torque - a.torque) == pytest.approx(sensors.torque_noise, rel=0.1)
    truth = simulate_landing("Wet", AIRCRAFT, ConstantTorque(2000.0), dataclasses.replace(config, sensor_noise=False))
    assert np.array_equal(truth.measured_wheel_rate, truth.wheel_rate) and np.array_equal(truth.speed, a.speed)


def test_noise_stream_does_not_depend_on_how_often_measure_is_called():
    config = LandingConfig(max_time=0.2)
    every, sparse = Plant("Wet", AIRCRAFT, config), Plant("Wet", AIRCRAFT, config)
    for plant in (every, sparse):
        plant.reset(5)
    while not every.finished:
        m_every = every.measure()
        if every.step_index % 7 == 0:
            assert sparse.measure() == m_every
        every.step((1000.0, 1000.0))
        sparse.step((1000.0, 1000.0))


def test_encoder_quantizes_the_wheel_rate():
    counts, rate = 4096, 1000.0
    sensors = SensorParams(speed_noise=0.0, wheel_rate_noise=0.0, torque_noise=0.0, encoder_counts=counts)
    r = simulate_landing("Wet", AIRCRAFT, ConstantTorque(2000.0), LandingConfig(sensors=sensors, max_time=1.0))
    quantum = 2.0 * math.pi / (counts / rate)
    ticks = r.measured_wheel_rate / quantum
    assert np.allclose(ticks, np.round(ticks), atol=1e-9)
    # Counts never get lost: the summed measured rate reproduces the angle to within one count.
    angle = simpson(r.wheel_rate[:, 0], x=r.time)
    assert abs(r.measured_wheel_rate[1:, 0].sum() / rate - angle) <= 2.0 * math.pi / counts * 1.01


@pytest.mark.parametrize(
    ("command", "message"),
    [
        ((math.nan, 0.0), r"command\[0\] \(left brake torque\) must be a finite number >= 0 N m, got nan"),
        ((0.0, math.inf), r"command\[1\] \(right brake torque\) must be a finite number >= 0 N m, got inf"),
        ((0.0, -1.0), r"command\[1\] \(right brake torque\) must be a finite number >= 0 N m, got -1.0"),
        ((1.0,), r"command must be two brake torques"),
        (("a", 1.0), r"command must be two brake torques"),
    ],
)
def test_invalid_commands_are_rejected_and_leave_the_state_alone(command, message):
    plant = Plant("Dry", AIRCRAFT, TRUTH_RUN)
    plant.step((1000.0, 1000.0))
    before = plant.truth()
    with pytest.raises(ValueError, match=message):
        plant.step(command)
    assert plant.truth() == before and plant.step_index == 1


def test_torque_law_returning_nan_names_the_step():
    def law(m):
        return (math.nan, 0.0) if m.step == 3 else (100.0, 100.0)

    with pytest.raises(ValueError, match=r"torque_law at step 3 .*command\[0\]"):
        simulate_landing("Dry", AIRCRAFT, law, TRUTH_RUN)


def test_torque_above_the_actuator_limit_saturates_and_max_time_ends_the_roll():
    r = simulate_landing("Dry", AIRCRAFT, ConstantTorque(1.0e9), dataclasses.replace(TRUTH_RUN, max_time=0.5))
    assert r.reason == "max_time" and len(r) == 501 and r.time[-1] == pytest.approx(0.5)
    assert r.torque.max() <= 8000.0 and np.isnan(r.stopping_distance)
    with pytest.raises(RuntimeError, match="finished"):
        plant = Plant("Dry", AIRCRAFT, dataclasses.replace(TRUTH_RUN, max_time=0.01))
        while True:
            plant.step((0.0, 0.0))


def test_touchdown_speed_must_exceed_the_stop_speed():
    with pytest.raises(ValueError, match="touchdown_speed must be > LandingConfig.stop_speed"):
        Plant("Dry", dataclasses.replace(AIRCRAFT, touchdown_speed=4.0), TRUTH_RUN)
    with pytest.raises(ValueError, match="seed must be an integer >= 0"):
        Plant("Dry", AIRCRAFT, TRUTH_RUN).reset(-1)


@pytest.mark.parametrize("road", ["dry", "wet"])
def test_slip_regulated_at_the_peak_stops_just_above_the_physical_bound(road):
    """No law can beat the roll at mu* throughout; regulating slip to lambda* comes within a few %."""
    curve = ROADS[road]
    law = SlipPI(curve.optimal_slip, AIRCRAFT.wheel_radius, kp=2.0e4, ki=2.0e5, max_torque=8000.0)
    r = simulate_landing(road.capitalize(), AIRCRAFT, law, TRUTH_RUN)
    bound = AIRCRAFT.minimum_roll_distance(curve.peak_friction, TRUTH_RUN.stop_speed)
    assert bound < r.stopping_distance < 1.05 * bound


def _same_roll(a: LandingResult, b: LandingResult) -> bool:
    """Every field equal, arrays bit for bit (NaN where NaN)."""
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            if not np.array_equal(x, y, equal_nan=x.dtype.kind == "f"):
                return False
        elif not (x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y))):
            return False
    return True


@pytest.mark.parametrize(
    ("scenario", "torque", "config"),
    [
        ("Dry", 3000.0, TRUTH_RUN),  # stiff: sub-steps, and the rate-limited ramp
        ("DSW", 3000.0, LandingConfig()),  # segment transitions, noise
        ("Snow", 8000.0, TRUTH_RUN),  # wheels that lock
    ],
)
def test_symmetric_step_equals_the_two_wheel_step(monkeypatch, scenario, torque, config):
    """The step that integrates one wheel for two equal ones gives the general step's roll bit for bit."""
    fast = simulate_landing(scenario, AIRCRAFT, ConstantTorque(torque), config, seed=2)
    enter = Plant._enter_segment

    def never_symmetric(plant: Plant, index: int) -> None:
        enter(plant, index)
        plant._symmetric = False

    monkeypatch.setattr(Plant, "_enter_segment", never_symmetric)
    general = simulate_landing(scenario, AIRCRAFT, ConstantTorque(torque), config, seed=2)
    assert general.reason == "stopped" and np.array_equal(general.wheel_rate[:, 0], general.wheel_rate[:, 1])
    assert _same_roll(fast, general)


@pytest.mark.parametrize(
    "config",
    [
        LandingConfig(),
        # Plain RK4 at 10 Hz on a stiff free-rolling wheel: the second step diverges.
        dataclasses.replace(TRUTH_RUN, rate_hz=10.0, max_substeps=1, touchdown_speed=6.0, stop_speed=0.5),
    ],
    ids=["stopped", "diverged"],
)
def test_recorder_protocol_records_what_simulate_landing_records(config):
    """The step-by-step LandingRecorder protocol and simulate_landing's own loop give the same result."""
    whole = simulate_landing("DSW", AIRCRAFT, _pi(), config, seed=4)
    plant = Plant("DSW", AIRCRAFT, config)
    plant.reset(4)
    recorder = LandingRecorder(plant)
    law = _pi()
    while not plant.finished:
        m = plant.measure()
        recorder.before_step(m)
        plant.step(law(m))
        recorder.after_step()
    stepwise = recorder.result()
    assert _same_roll(whole, stepwise)
    if plant.reason == "diverged":  # the last row is the last finite state, with the command that diverged
        assert len(whole) == plant.step_index + 1 and np.array_equal(whole.command[-1], plant.command)
    else:
        assert whole.reason == "stopped" and np.isnan(whole.command[-1]).all()
