"""Bad input: unusable estimates fall back, lost measurements release, bad parameters are rejected."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from ebrake_common.actuator import load_actuator
from ebrake_common.aircraft import load_aircraft
from ebrake_controller.controller import Controller, ControllerConfig
from ebrake_controller.interfaces import (
    MODE_FALLBACK,
    MODE_PILOT,
    MODE_REGULATING,
    MODE_RELEASED,
    STATUS_DEGRADED,
    STATUS_INVALID,
    STATUS_OK,
    STATUS_STALE,
    STATUS_WARMING_UP,
    Measurement,
    SlipEstimate,
)
from ebrake_controller.parameters import load_controller_config
from ebrake_controller.pilot import PilotDemand
from ebrake_controller.setpoint import SetpointParams, SetpointPolicy
from ebrake_controller.sliding_mode import SlidingModeGains

AIRCRAFT = load_aircraft()
ACTUATOR = load_actuator()
DT = 1e-3
FALLBACK = 0.06


def controller(policy: str = "mlp", **overrides) -> Controller:
    config = load_controller_config(policy=policy, pilot__ramp_time=0.0, **overrides)
    assert config.setpoint.fallback_setpoint == FALLBACK
    return Controller(config, AIRCRAFT, ACTUATOR)


def measurement(k: int, slip: float = 0.12, speed: float = 30.0, torque: float = 3000.0) -> Measurement:
    w = (1.0 - slip) * speed / AIRCRAFT.wheel_radius
    return Measurement(k, k * DT, speed, (w, w), (torque, torque))


def estimate(k: int, wheel: int, value: float = 0.13, status: int = STATUS_OK, age: float = 0.0, sigma: float = 0.005):
    return SlipEstimate(k, k * DT - age, wheel, value, sigma, sigma / value if value else math.nan, status)


def both(k: int, **kw) -> list[SlipEstimate]:
    return [estimate(k, 0, **kw), estimate(k, 1, **kw)]


def test_usable_estimate_is_the_setpoint_and_is_clipped():
    c = controller()
    out = c.command(measurement(0), both(0, value=0.13))
    assert out.mode == (MODE_REGULATING, MODE_REGULATING)
    assert out.slip_setpoint == (pytest.approx(0.13), pytest.approx(0.13))
    out = c.command(measurement(1), both(1, value=0.45))
    assert out.slip_setpoint[0] == c.config.setpoint.max_setpoint


@pytest.mark.parametrize(
    ("kwargs", "reason"),
    [
        ({"status": STATUS_WARMING_UP}, "WARMING_UP"),
        ({"status": STATUS_STALE}, "STALE"),
        ({"status": STATUS_INVALID}, "INVALID"),
        ({"status": 17}, "17"),
        ({"value": math.nan}, "not finite"),
        ({"value": math.inf}, "not finite"),
        ({"value": 0.0}, "outside (0, 1)"),
        ({"value": 1.5}, "outside (0, 1)"),
        ({"age": 0.051}, "stale"),
        ({"age": -0.01}, "future"),
    ],
)
def test_unusable_estimate_falls_back_with_the_reason(kwargs, reason):
    c = controller()
    out = c.command(measurement(0), both(0, **kwargs))
    assert out.mode == (MODE_FALLBACK, MODE_FALLBACK)
    assert out.slip_setpoint == (FALLBACK, FALLBACK)
    assert reason in out.status


def test_no_estimate_yet_falls_back():
    out = controller().command(measurement(0))
    assert out.mode == (MODE_FALLBACK, MODE_FALLBACK)
    assert "no estimate" in out.status


def test_estimate_becomes_stale_in_sim_time_and_a_fresh_one_recovers():
    c = controller()
    assert c.command(measurement(0), both(0)).mode == (MODE_REGULATING, MODE_REGULATING)
    assert c.command(measurement(50)).mode == (MODE_REGULATING, MODE_REGULATING)  # 50 ms: still within the limit
    out = c.command(measurement(51))
    assert out.mode == (MODE_FALLBACK, MODE_FALLBACK) and "stale" in out.status
    assert c.command(measurement(60), both(60)).mode == (MODE_REGULATING, MODE_REGULATING)


def test_each_wheel_is_judged_on_its_own_estimate():
    c = controller()
    out = c.command(measurement(0), [estimate(0, 0), estimate(0, 1, status=STATUS_INVALID)])
    assert out.mode == (MODE_REGULATING, MODE_FALLBACK)
    assert out.slip_setpoint == (pytest.approx(0.13), FALLBACK)


def test_an_older_estimate_does_not_replace_a_newer_one():
    c = controller()
    c.command(measurement(10), both(10, value=0.13))
    out = c.command(measurement(11), both(0, value=0.2))
    assert out.slip_setpoint == (pytest.approx(0.13), pytest.approx(0.13))


def test_oracle_uses_ground_truth_and_falls_back_without_it():
    c = controller("oracle")
    out = c.command(measurement(0), (), (0.17, 0.06))
    assert out.slip_setpoint == (pytest.approx(0.17), pytest.approx(0.06))
    assert out.mode == (MODE_REGULATING, MODE_REGULATING)
    out = c.command(measurement(1), (), None)
    assert out.mode == (MODE_FALLBACK, MODE_FALLBACK) and "oracle" in out.status
    assert c.command(measurement(2), (), (math.nan, 0.1)).mode == (MODE_FALLBACK, MODE_REGULATING)


def test_fixed_policy_needs_no_estimate():
    out = controller("fixed", fixed_setpoint=0.08).command(measurement(0))
    assert out.mode == (MODE_REGULATING, MODE_REGULATING)
    assert out.slip_setpoint == (0.08, 0.08)


def test_uncertainty_aware_aims_at_the_lower_confidence_bound_floored_at_lambda_c():
    params = load_controller_config(policy="uncertainty_aware", confidence_sigmas=1.5).setpoint
    policy = SetpointPolicy(params)
    lam_c = params.conservative_setpoint

    def setpoint(lam: float, sigma: float) -> float:
        return policy.choose(SlipEstimate(0, 0.0, 0, lam, sigma, sigma / lam, STATUS_DEGRADED), None, 0.0).setpoint

    assert setpoint(0.17, 0.0) == pytest.approx(0.17)
    assert setpoint(0.17, 0.02) == pytest.approx(0.17 - 1.5 * 0.02)
    assert setpoint(0.17, 0.5) == pytest.approx(lam_c)  # never below the conservative set point ...
    assert setpoint(0.04, 0.01) == pytest.approx(0.04)  # ... nor raised toward it
    assert setpoint(0.5, 0.01) == pytest.approx(params.max_setpoint)
    plain = SetpointPolicy(replace(params, confidence_sigmas=0.0))
    assert plain.choose(SlipEstimate(0, 0.0, 0, 0.17, 0.05, 0.3, STATUS_OK), None, 0.0).setpoint == pytest.approx(0.17)
    for sigma in (math.nan, math.inf, -0.01):
        bad = SlipEstimate(0, 0.0, 0, 0.1, sigma, sigma / 0.1, STATUS_OK)
        assert policy.choose(bad, None, 0.0).mode == MODE_FALLBACK


def test_lost_wheel_rate_holds_then_releases_to_the_pilot_and_recovers():
    c = controller("fixed")
    pilot = c.config.pilot.torque
    regulated = c.command(measurement(0, slip=0.3))
    assert regulated.torque[0] < pilot
    held = regulated.torque
    timeout_steps = round(c.config.measurement_timeout / DT)
    for k in range(1, timeout_steps + 1):
        w = measurement(k, slip=0.3)
        out = c.command(replace(w, wheel_rates=(math.nan, w.wheel_rates[1])))
        assert out.torque[0] == held[0] and "holding" in out.status
        assert out.mode[1] == MODE_REGULATING
    w = measurement(timeout_steps + 1, slip=0.3)
    out = c.command(replace(w, wheel_rates=(math.nan, w.wheel_rates[1])))
    assert out.mode[0] == MODE_RELEASED and out.torque[0] == pilot
    assert "released" in out.status
    out = c.command(measurement(timeout_steps + 2, slip=0.3))
    assert out.mode == (MODE_REGULATING, MODE_REGULATING)
    assert out.torque[0] < pilot


def test_a_step_without_any_measurement_holds_then_releases_both_wheels_and_recovers():
    """What the node answers to a /clock tick whose measurements never came: every field NaN, at the tick's time."""
    c = controller("fixed")
    pilot = c.config.pilot.torque
    start = 10
    for k in range(start):
        regulated = c.command(measurement(k, slip=0.3))
    assert regulated.mode == (MODE_REGULATING, MODE_REGULATING) and max(regulated.torque) < pilot
    last_valid = (start - 1) * DT
    nan_pair = (math.nan, math.nan)
    released = None
    for k in range(start, start + 3 * round(c.config.measurement_timeout / DT)):
        out = c.command(Measurement(k, k * DT, math.nan, nan_pair, nan_pair))
        assert all(math.isfinite(t) and 0.0 <= t <= pilot for t in out.torque), out
        if k * DT - last_valid <= c.config.measurement_timeout:
            assert out.torque == regulated.torque and "holding last command" in out.status, (k, out)
        else:
            released = k if released is None else released
            assert out.mode == (MODE_RELEASED, MODE_RELEASED), (k, out)
            assert out.torque == (pilot, pilot) and out.status.count("released to pilot demand") == 2, (k, out)
    # Released at the first step beyond the timeout: at most one step after it.
    assert released is not None and (released - 1) * DT - last_valid <= c.config.measurement_timeout
    back = c.command(measurement(released + 40, slip=0.3))
    assert back.mode == (MODE_REGULATING, MODE_REGULATING) and max(back.torque) < pilot


@pytest.mark.parametrize("field", ["speed", "time"])
def test_lost_speed_or_time_releases_both_wheels(field):
    c = controller("fixed")
    c.command(measurement(0))
    k = round(c.config.measurement_timeout / DT) + 1
    out = c.command(replace(measurement(k), **{field: math.nan}), now=k * DT)
    assert out.mode == (MODE_RELEASED, MODE_RELEASED)
    assert out.torque == (c.config.pilot.torque, c.config.pilot.torque)


def test_a_measurement_older_than_the_timeout_counts_as_lost():
    c = controller("fixed")
    m = measurement(0)
    assert c.command(m).mode == (MODE_REGULATING, MODE_REGULATING)
    out = c.command(m, now=c.config.measurement_timeout + 2 * DT)
    assert out.mode == (MODE_RELEASED, MODE_RELEASED)


def test_answering_the_same_measurement_twice_gives_the_same_command():
    c = controller("fixed")
    for k in range(30):
        c.command(measurement(k, slip=0.1 + 0.002 * k))
    m = measurement(30, slip=0.2)
    first, again = c.command(m), c.command(m)
    assert again.torque == first.torque


def test_reconfigure_applies_new_policy_gains_and_limits_at_once():
    c = controller("fixed", fixed_setpoint=0.08)
    for k in range(20):
        c.command(measurement(k, slip=0.08))
    c.reconfigure(load_controller_config(policy="fixed", fixed_setpoint=0.12, pilot__torque=500.0,
                                         sliding_mode__reaching_gain=40.0, observer_time_constant=0.004))  # fmt: skip
    out = c.command(measurement(20, slip=0.08))
    assert out.slip_setpoint == (0.12, 0.12)
    assert max(out.torque) <= 500.0
    assert all(w.law.gains.reaching_gain == 40.0 for w in c._wheels)
    with pytest.raises(ValueError, match="ControllerConfig"):
        c.reconfigure(None)


def test_first_measurement_invalid_releases_at_once():
    out = controller("fixed").command(replace(measurement(0), speed=math.inf))
    assert out.mode == (MODE_RELEASED, MODE_RELEASED)


def test_below_the_cutout_speed_the_pilot_demand_passes_through():
    c = controller("fixed")
    out = c.command(measurement(0, speed=0.5 * c.config.min_speed))
    assert out.mode == (MODE_PILOT, MODE_PILOT)
    assert out.torque == (c.config.pilot.torque, c.config.pilot.torque)


def test_locked_wheel_is_released_fully():
    c = controller("fixed")
    c.command(measurement(0, slip=0.2))
    out = c.command(measurement(1, slip=1.0, torque=5000.0))
    assert out.torque == (0.0, 0.0)


def test_command_never_exceeds_pilot_demand_or_the_actuator_limit():
    low_pilot = controller("fixed", pilot__torque=1000.0)
    out = low_pilot.command(measurement(0, slip=0.0, torque=0.0))
    assert out.torque == (1000.0, 1000.0) and out.limiting == (False, False)
    above_actuator = controller("fixed", pilot__torque=2 * ACTUATOR.max_torque)
    out = above_actuator.command(measurement(0, slip=0.0, torque=2 * ACTUATOR.max_torque))
    assert out.torque == (ACTUATOR.max_torque, ACTUATOR.max_torque)
    out = above_actuator.command(measurement(1, speed=1.0))
    assert out.mode == (MODE_PILOT, MODE_PILOT) and out.torque == (ACTUATOR.max_torque, ACTUATOR.max_torque)


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: SlidingModeGains(0.0, 0.1), "SlidingModeGains.reaching_gain"),
        (lambda: SlidingModeGains(math.nan, 0.1), "SlidingModeGains.reaching_gain"),
        (lambda: SlidingModeGains(20.0, 0.0), "SlidingModeGains.boundary_layer"),
        (lambda: SlidingModeGains(20.0, 0.6), "SlidingModeGains.boundary_layer"),
        (lambda: SlidingModeGains(20.0, 0.1, -1.0), "SlidingModeGains.integral_gain"),
        (lambda: PilotDemand(-1.0), "PilotDemand.torque"),
        (lambda: PilotDemand(1.0, delay=math.inf), "PilotDemand.delay"),
        (lambda: load_controller_config(policy="best"), "SetpointParams.policy"),
        (lambda: load_controller_config(fixed_setpoint=0.5), "SetpointParams.fixed_setpoint"),
        (lambda: load_controller_config(fallback_setpoint=math.nan), "SetpointParams.fallback_setpoint"),
        (lambda: load_controller_config(min_setpoint=0.0), "SetpointParams.min_setpoint"),
        (lambda: load_controller_config(max_setpoint=0.01), "SetpointParams.max_setpoint"),
        (lambda: load_controller_config(max_estimate_age=0.0), "SetpointParams.max_estimate_age"),
        (lambda: load_controller_config(confidence_sigmas=-1.0), "SetpointParams.confidence_sigmas"),
        (lambda: load_controller_config(confidence_sigmas=6.0), "SetpointParams.confidence_sigmas"),
        (lambda: load_controller_config(observer_time_constant=0.0), "ControllerConfig.observer_time_constant"),
        (lambda: load_controller_config(min_speed=-1.0), "ControllerConfig.min_speed"),
        (lambda: load_controller_config(measurement_timeout=5.0), "ControllerConfig.measurement_timeout"),
        (lambda: load_controller_config(lock_slip=0.2), "ControllerConfig.lock_slip"),
        (lambda: load_controller_config(sliding_mode__reaching_gain=True), "SlidingModeGains.reaching_gain"),
    ],
)
def test_out_of_range_parameters_are_rejected_naming_the_field(build, message):
    with pytest.raises(ValueError, match=message.replace(".", r"\.")):
        build()


def test_unknown_or_missing_parameter_names_are_rejected():
    with pytest.raises(ValueError, match="unknown"):
        load_controller_config(gain=1.0)
    with pytest.raises(ValueError, match="ControllerConfig.gains"):
        ControllerConfig(None, SetpointParams("mlp", 0.1, 0.06, 0.06, 0.03, 0.3, 0.05, 1.0), PilotDemand(1.0),
                         0.002, 5.0, 0.02, 0.95)  # fmt: skip
