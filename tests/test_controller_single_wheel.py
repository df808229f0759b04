"""The slip law against a closed-form single wheel: constant ground speed, a known Burckhardt road.

At constant speed v the wheel obeys J w' = r mu(lambda) F_z - T_b with lambda = 1 - r w / v,
so the slip dynamics are lambda' = (r / (J v)) (T_b - r mu(lambda) F_z): an equilibrium at
lambda_ref needs T_b = r mu(lambda_ref) F_z, and with the exact tire torque the law makes
s' = -k sat(s / phi) exactly, so the reaching time from s(0) is (|s(0)| - phi) / k.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from ebrake_common.actuator import ActuatorParams
from ebrake_common.aircraft import load_aircraft
from ebrake_common.friction import road
from ebrake_controller.controller import Controller
from ebrake_controller.interfaces import MODE_REGULATING, Measurement
from ebrake_controller.parameters import load_controller_config
from ebrake_controller.sliding_mode import SlidingModeGains, SlidingModeLaw

AIRCRAFT = load_aircraft()
R, J = AIRCRAFT.wheel_radius, AIRCRAFT.wheel_inertia
SPEED = 30.0
LOAD = AIRCRAFT.normal_load(SPEED)


def wheel_rhs(w: float, torque: float, curve) -> float:
    """w' of a wheel at constant ground speed SPEED (rad/s^2)."""
    slip = 1.0 - R * w / SPEED
    return (R * curve.mu(slip) * LOAD - torque) / J


def rk4(w: float, torque: float, curve, h: float) -> float:
    k1 = wheel_rhs(w, torque, curve)
    k2 = wheel_rhs(w + h / 2 * k1, torque, curve)
    k3 = wheel_rhs(w + h / 2 * k2, torque, curve)
    k4 = wheel_rhs(w + h * k3, torque, curve)
    return w + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def ideal_run(gains: SlidingModeGains, slip0: float, setpoint: float, curve, duration: float, torque_bias: float = 0.0,
              dt: float = 1e-4):  # fmt: skip
    """Law with the exact tire torque (+ bias), no actuator, evaluated every dt; returns (times, s, slip, torque)."""
    law = SlidingModeLaw(gains, R, J)
    w = (1.0 - slip0) * SPEED / R
    times, s_hist, slips, torques = [], [], [], []
    for n in range(int(round(duration / dt))):
        slip = 1.0 - R * w / SPEED
        out = law.evaluate(slip, SPEED, setpoint, R * curve.mu(slip) * LOAD + torque_bias, 0.0)
        law.advance(out, dt)
        times.append(n * dt)
        s_hist.append(out.sliding)
        slips.append(slip)
        torques.append(out.torque)
        for _ in range(4):
            w = rk4(w, out.torque, curve, dt / 4)
    return times, s_hist, slips, torques


@pytest.mark.parametrize("surface", ["dry", "wet", "snow"])
def test_ideal_law_converges_to_the_setpoint_with_the_equilibrium_torque(surface):
    curve = road(surface)
    setpoint = curve.optimal_slip
    _, _, slips, torques = ideal_run(SlidingModeGains(20.0, 0.1), 0.0, setpoint, curve, 0.2)
    assert slips[-1] == pytest.approx(setpoint, abs=1e-6)
    assert torques[-1] == pytest.approx(R * curve.mu(setpoint) * LOAD, rel=1e-5)


@pytest.mark.parametrize(("slip0", "setpoint"), [(0.6, 0.1), (0.0, 0.3), (0.9, 0.06)])
def test_reaching_time_is_the_reaching_law_bound(slip0, setpoint):
    gains = SlidingModeGains(20.0, 0.1)
    times, s_hist, _, _ = ideal_run(gains, slip0, setpoint, road("wet"), 0.1)
    s0 = abs(s_hist[0])
    reach = next(t for t, s in zip(times, s_hist, strict=True) if abs(s) <= gains.boundary_layer)
    bound = (s0 - gains.boundary_layer) / gains.reaching_gain
    # With Delta = 0 the law is exactly s' = -k sign(s) outside the layer: the bound is reached, not just respected.
    assert reach == pytest.approx(bound, abs=5e-4)  # 5 law steps: the torque is held over each
    assert all(abs(s) <= gains.boundary_layer + 1e-9 for t, s in zip(times, s_hist, strict=True) if t >= reach)


def test_reaching_time_with_a_model_error_stays_below_the_robust_bound():
    gains = SlidingModeGains(20.0, 0.1)
    bias = 400.0  # N m of tire-torque error: Delta = r bias / (J v) in slip per second
    delta = R * bias / (J * SPEED)
    assert delta < gains.reaching_gain
    times, s_hist, _, _ = ideal_run(gains, 0.6, 0.1, road("dry"), 0.1, torque_bias=bias)
    reach = next(t for t, s in zip(times, s_hist, strict=True) if abs(s) <= gains.boundary_layer)
    assert reach <= (abs(s_hist[0]) - gains.boundary_layer) / (gains.reaching_gain - delta) + 2e-4


def test_boundary_layer_offset_is_phi_delta_over_k_and_the_integrator_removes_it():
    bias = 300.0
    delta = R * bias / (J * SPEED)
    setpoint = 0.1
    plain = SlidingModeGains(20.0, 0.1)
    _, _, slips, _ = ideal_run(plain, 0.0, setpoint, road("dry"), 0.3, torque_bias=bias)
    assert slips[-1] - setpoint == pytest.approx(plain.boundary_layer * delta / plain.reaching_gain, rel=1e-3)
    integrating = SlidingModeGains(20.0, 0.1, integral_gain=20.0)
    _, _, slips, _ = ideal_run(integrating, 0.0, setpoint, road("dry"), 1.0, torque_bias=bias)
    assert abs(slips[-1] - setpoint) < 1e-5


def test_conditional_integrator_cannot_wind_up_outside_the_layer():
    gains = SlidingModeGains(20.0, 0.05, integral_gain=10.0)
    law = SlidingModeLaw(gains, R, J)
    for _ in range(20000):  # 20 s of a large error, as while the wheel is locked
        law.advance(law.evaluate(0.9, SPEED, 0.1, 0.0, 0.0), 1e-3)
    assert abs(gains.integral_gain * law.integrator) <= gains.boundary_layer * (1 + 1e-9)


def actuated_run(surface: str, setpoint: float, duration: float = 1.0):
    """Full Controller (observer, limits) on the constant-speed wheel behind the sim's actuator model at 1 kHz.

    The controller's model is told the truth: constant speed is an aircraft of unbounded mass
    without drag, so its deceleration estimate is 0 and the equilibrium is the closed form.
    """
    actuator = ActuatorParams(time_constant=0.02, rate_limit=40000.0, max_torque=8000.0)
    config = load_controller_config(policy="fixed", fixed_setpoint=setpoint)
    controller = Controller(config, replace(AIRCRAFT, mass=1e15, drag_coefficient=0.0), actuator)
    curve = road(surface)
    w, torque, dt = SPEED / R, 0.0, 1e-3
    slips, torques, modes = [], [], []
    for k in range(int(round(duration / dt))):
        m = Measurement(k, k * dt, SPEED, (w, w), (torque, torque))
        out = controller.command(m)
        slips.append(1.0 - R * w / SPEED)
        torques.append(torque)
        modes.append(out.mode)
        h = dt / 10
        for _ in range(10):
            applied = actuator.response(torque, out.torque[0], h)
            w = rk4(w, 0.5 * (torque + applied), curve, h)
            torque = applied
    return slips, torques, modes


@pytest.mark.parametrize(("surface", "setpoint"), [("dry", 0.17), ("wet", 0.10), ("snow", 0.06), ("dry", 0.05)])
def test_controller_with_actuator_settles_at_the_setpoint(surface, setpoint):
    slips, torques, modes = actuated_run(surface, setpoint)
    tail = slips[-200:]
    assert max(abs(s - setpoint) for s in tail) < 1e-4
    assert torques[-1] == pytest.approx(R * road(surface).mu(setpoint) * LOAD, rel=1e-3)
    assert modes[-1] == (MODE_REGULATING, MODE_REGULATING)
    assert all(math.isfinite(s) for s in slips)
