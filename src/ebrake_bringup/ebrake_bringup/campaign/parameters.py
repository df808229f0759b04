"""A landing's parameters by dotted name, resolved onto the frozen configs of the plant and the controller.

Names (``docs/campaign.md``):

``aircraft.<field>``
    A field of :class:`~ebrake_common.aircraft.AircraftParams` (``aircraft.mass``, ...).
``actuator.<field>``, ``actuator.preset``
    A field of :class:`~ebrake_common.actuator.ActuatorParams`, or a named preset of the code
    (:func:`~ebrake_bringup.campaign.registry.actuator_presets`); the preset is applied first.
``sensors.<field>``, ``sensors.noise_scale``
    A field of :class:`~ebrake_sim.sensors.SensorParams`, or a factor (>= 0) on the three noise
    standard deviations, applied after the fields.
``landing.<field>``
    A scalar field of :class:`~ebrake_sim.plant.LandingConfig` (``landing.touchdown_speed``, ...).
``controller.<name>``
    A controller parameter by its ROS name (``controller.sliding_mode.reaching_gain``); the policy
    and the fixed set point are the spec's policy axis, not parameters.

Short names: ``mass`` (aircraft.mass), ``touchdown_speed`` (landing.touchdown_speed),
``actuator`` (actuator.preset), ``sensor_noise_scale`` (sensors.noise_scale).
Every value is checked by the dataclass it lands in, so an out-of-range value fails with that
class's message (``AircraftParams.mass must be ...``), prefixed with the parameter's name.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from ebrake_bringup.campaign.registry import actuator_presets
from ebrake_common.actuator import ActuatorParams, load_actuator
from ebrake_common.aircraft import AircraftParams, load_aircraft
from ebrake_controller.controller import ControllerConfig
from ebrake_controller.parameters import PARAMETERS as CONTROLLER_PARAMETERS
from ebrake_controller.parameters import config_from_parameters, read_parameters
from ebrake_sim.plant import LandingConfig
from ebrake_sim.sensors import SensorParams, load_sensors

ALIASES = {
    "mass": "aircraft.mass",
    "touchdown_speed": "landing.touchdown_speed",
    "actuator": "actuator.preset",
    "sensor_noise_scale": "sensors.noise_scale",
}
"""Short names of the parameters a brake engineer spreads most."""
SPEC_AXES = ("policy", "fixed_setpoint")
"""Controller parameters set by the spec's policy axis, not by name."""
NOISE_FIELDS = ("speed_noise", "wheel_rate_noise", "torque_noise")
"""The SensorParams fields that ``sensors.noise_scale`` multiplies."""


def _fields(cls: type) -> dict[str, str]:
    """Init fields of a dataclass, name -> annotation text."""
    return {f.name: str(f.type) for f in dataclasses.fields(cls) if f.init}


_AIRCRAFT = {k: v for k, v in _fields(AircraftParams).items() if k != "name"}
_ACTUATOR = _fields(ActuatorParams)
_SENSORS = _fields(SensorParams)
_LANDING = {k: v for k, v in _fields(LandingConfig).items() if k not in ("actuator", "sensors")}
_CONTROLLER = {k: "float" for k in CONTROLLER_PARAMETERS if k not in SPEC_AXES}


def allowed_names() -> list[str]:
    """Every canonical parameter name a spec may spread."""
    names = [f"aircraft.{k}" for k in _AIRCRAFT] + [f"actuator.{k}" for k in _ACTUATOR] + ["actuator.preset"]
    names += [f"sensors.{k}" for k in _SENSORS] + ["sensors.noise_scale"]
    names += [f"landing.{k}" for k in _LANDING] + [f"controller.{k}" for k in _CONTROLLER]
    return names


def canonical_name(name: str) -> str:
    """The canonical dotted name of ``name`` (aliases resolved).

    Raises
    ------
    ValueError
        An unknown name; the message lists the allowed ones.
    """
    name = ALIASES.get(name, name)
    if name not in allowed_names():
        group = name.split(".", 1)[0]
        near = [n for n in allowed_names() if n.startswith(group + ".")] or allowed_names()
        raise ValueError(f"unknown parameter {name!r}; allowed: {', '.join(near)} (short names: {', '.join(ALIASES)})")
    return name


def _typed(annotation: str, value: Any) -> Any:
    """YAML ``5000`` for a float field is 5000.0; anything else is left to the dataclass's checks."""
    if annotation.startswith("float") and isinstance(value, numbers.Integral) and not isinstance(value, bool):
        return float(value)
    return value


@dataclass(frozen=True)
class Resolved:
    """The configs of one landing.

    Parameters
    ----------
    aircraft : AircraftParams
        Plant and controller model of the aircraft.
    landing : LandingConfig
        Actuator, sensors, step rate, stop speed, touchdown speed.
    controller : dict
        Controller parameters by ROS name that differ from ``config/controller.yaml`` (policy included).
    controller_config : ControllerConfig
        The validated controller configuration.
    """

    aircraft: AircraftParams
    landing: LandingConfig
    controller: dict[str, Any]
    controller_config: ControllerConfig


@lru_cache(maxsize=1)
def _defaults() -> tuple[AircraftParams, ActuatorParams, SensorParams, dict[str, Any]]:
    return load_aircraft(), load_actuator(), load_sensors(), read_parameters()


def resolve(
    params: Mapping[str, Any], policy: str, fixed_setpoint: float | None = None, scenario_actuator: str | None = None
) -> Resolved:
    """Configs of a landing from its parameters (canonical or short names) and its policy.

    The actuator is the preset ``actuator.preset`` names, else the preset the scenario file names
    (``scenario_actuator``), else the aircraft file's (the precedence of ``run_closed_loop``), then
    any ``actuator.<field>`` on top.

    Raises
    ------
    ValueError
        An unknown name, or a value out of range: ``"<name>: <Class>.<field> must be ..., got ..."``.
    """
    aircraft, actuator, sensors, controller_file = _defaults()
    groups: dict[str, dict[str, Any]] = {"aircraft": {}, "actuator": {}, "sensors": {}, "landing": {}, "controller": {}}
    named: dict[str, str] = {}
    for raw, value in params.items():
        name = canonical_name(raw)
        group, field = name.split(".", 1)
        groups[group][field] = value
        named[f"{group}.{field}"] = raw

    def attempt(name: str, build):
        try:
            return build()
        except (ValueError, TypeError) as exc:
            raise ValueError(f"parameter {name}: {exc}") from None

    def first(group: str) -> str:
        return next((named[f"{group}.{k}"] for k in groups[group]), group)

    aircraft = attempt(first("aircraft"), lambda: dataclasses.replace(
        aircraft, **{k: _typed(_AIRCRAFT[k], v) for k, v in groups["aircraft"].items()}))  # fmt: skip
    act = dict(groups["actuator"])
    preset = act.pop("preset", None)
    if preset is None and scenario_actuator:
        actuator = actuator_presets()[scenario_actuator]
    if preset is not None:
        presets = actuator_presets()
        if preset not in presets:
            allowed = ", ".join(presets) if presets else "none (this code version has no actuator presets)"
            raise ValueError(
                f"parameter {named['actuator.preset']}: unknown actuator preset {preset!r}; allowed: {allowed}"
            )
        actuator = presets[preset]
    actuator = attempt(first("actuator"), lambda: dataclasses.replace(
        actuator, **{k: _typed(_ACTUATOR[k], v) for k, v in act.items()}))  # fmt: skip
    sens = dict(groups["sensors"])
    scale = sens.pop("noise_scale", None)
    sensors = attempt(first("sensors"), lambda: dataclasses.replace(
        sensors, **{k: _typed(_SENSORS[k], v) for k, v in sens.items()}))  # fmt: skip
    if scale is not None:
        ok = isinstance(scale, numbers.Real) and not isinstance(scale, bool) and math.isfinite(scale) and scale >= 0
        if not ok:
            raise ValueError(f"parameter {named['sensors.noise_scale']}: sensors.noise_scale must be a finite "
                             f"number >= 0, got {scale!r}")  # fmt: skip
        sensors = dataclasses.replace(sensors, **{k: getattr(sensors, k) * float(scale) for k in NOISE_FIELDS})
    fields = {k: _typed(_LANDING[k], v) for k, v in groups["landing"].items()}
    landing = attempt(first("landing"), lambda: LandingConfig(actuator=actuator, sensors=sensors, **fields))
    overrides: dict[str, Any] = {"policy": policy}
    if fixed_setpoint is not None:
        overrides["fixed_setpoint"] = float(fixed_setpoint)
    overrides.update({k: _typed("float", v) for k, v in groups["controller"].items()})
    where = first("controller") if groups["controller"] else "policy"
    config = attempt(where, lambda: config_from_parameters({**controller_file, **overrides}))
    return Resolved(aircraft, landing, overrides, config)
