"""The simulator node's parameters: name, default and descriptor (range, allowed values), all read at startup."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from ebrake_common.aircraft import load_aircraft
from ebrake_common.roll_limits import MAX_TIME_S
from ebrake_sim.actuator_presets import ACTUATOR_PRESETS, check_preset_name, resolve_actuator
from ebrake_sim.plant import MAX_RATE_HZ, MIN_RATE_HZ, MIN_STOP_SPEED, LandingConfig, Plant
from ebrake_sim.runway import load_scenario
from ebrake_sim.sensors import load_sensors

MODES = ("lockstep", "wall_clock")
"""Values of ``mode``."""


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


def plant_from_parameters(p: Mapping[str, object]) -> Plant:
    """The plant of a roll from the node's parameter values (name -> value), reset with its ``seed``.

    Raises
    ------
    ValueError, FileNotFoundError
        A bad ``mode`` or ``actuator``, or a scenario or aircraft file that cannot be read (the message names it).
    """
    if p["mode"] not in MODES:
        raise ValueError(f"parameter mode must be one of {MODES}, got {p['mode']!r}")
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
    plant = Plant(scenario, load_aircraft(aircraft_file), config)
    plant.reset(p["seed"])
    return plant
