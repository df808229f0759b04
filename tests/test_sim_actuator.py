"""The actuator's closed-form response against a fine numerical integration of its ODE."""

from __future__ import annotations

import math

import pytest

from ebrake_common.actuator import ActuatorParams, load_actuator


def _integrate(params: ActuatorParams, torque: float, command: float, duration: float, h: float = 1e-5) -> float:
    """dT/dt = clip((sat(c) - T) / tau, -R, R) by classical RK4 on a fine grid."""
    target = min(max(command, 0.0), params.max_torque)
    tau, rate = params.time_constant, params.rate_limit

    def f(t: float) -> float:
        return min(max((target - t) / tau, -rate), rate)

    for _ in range(round(duration / h)):
        k1 = f(torque)
        k2 = f(torque + h / 2 * k1)
        k3 = f(torque + h / 2 * k2)
        k4 = f(torque + h * k3)
        torque += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return torque


@pytest.mark.parametrize(
    ("torque", "command"),
    [(1000.0, 1500.0), (0.0, 6000.0), (7000.0, 500.0), (2000.0, 20000.0), (3000.0, -50.0), (4000.0, 4000.0)],
    ids=["lag-only", "ramp-up-then-lag", "ramp-down-then-lag", "saturated-high", "saturated-low", "at-rest"],
)
def test_closed_form_matches_integration(torque, command):
    params = load_actuator()
    for duration in (0.005, 0.05, 0.3):
        exact = params.response(torque, command, duration)
        assert exact == pytest.approx(_integrate(params, torque, command, duration), abs=1e-3)
        assert 0.0 <= exact <= params.max_torque


def test_rate_limit_and_lag_values():
    params = ActuatorParams(time_constant=0.02, rate_limit=40000.0, max_torque=8000.0)
    # From 0 to 8 kN m the error exceeds R tau = 800 N m until T = 7.2 kN m, reached at 0.18 s.
    assert params.response(0.0, 8000.0, 0.1) == pytest.approx(4000.0)
    assert params.response(0.0, 8000.0, 0.18) == pytest.approx(7200.0)
    assert params.response(0.0, 8000.0, 0.18 + 0.02) == pytest.approx(8000.0 - 800.0 * math.exp(-1.0))
    assert params.response(500.0, 1000.0, 0.02) == pytest.approx(1000.0 - 500.0 * math.exp(-1.0))
