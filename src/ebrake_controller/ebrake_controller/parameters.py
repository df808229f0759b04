"""Controller parameters: the names the node declares, and their mapping onto ControllerConfig.

Parameter names are the ROS parameter names of ``config/controller.yaml`` (nested
groups flattened with dots, as ROS 2 does): ``policy``, ``sliding_mode.reaching_gain``,
``pilot.torque``, ... :data:`PARAMETERS` lists each with its unit, description and range, for
the node's parameter descriptors; :func:`config_from_parameters` builds the validated
:class:`~ebrake_controller.controller.ControllerConfig` from such a flat mapping, so
the node and the in-process loop share one translation.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple

import yaml

from ebrake_common.paths import data_dir
from ebrake_controller.controller import ControllerConfig
from ebrake_controller.pilot import PilotDemand
from ebrake_controller.setpoint import POLICIES, SetpointParams
from ebrake_controller.sliding_mode import MAX_INTEGRAL_GAIN, MAX_REACHING_GAIN, SlidingModeGains
from ebrake_controller.slope_probe import ProbeParams

PACKAGE = "ebrake_controller"
FILE_NAME = "controller.yaml"


def default_parameter_file() -> Path:
    """The package's ``config/controller.yaml``: the source tree's when running from it, else the installed one.

    Raises
    ------
    FileNotFoundError
        If neither the source tree nor the ament index has it.
    """
    return data_dir(PACKAGE, "config") / FILE_NAME


class ParameterSpec(NamedTuple):
    """One controller parameter: its unit, what it is, and the closed range the core's checks lie in."""

    unit: str
    description: str
    low: float | None = None
    """Lower end of the range (None: not a number); the core may refuse the end itself (an open interval)."""
    high: float | None = None
    """Upper end of the range, ``math.inf`` where the core asks only for a finite number."""
    choices: tuple[str, ...] = ()
    """The values a string parameter allows."""


SETPOINT_RANGE = (0.0, 1.0)
"""Every set point and both clip limits lie in (0, 1): 0 < min_setpoint <= set points <= max_setpoint < 1."""

PARAMETERS: dict[str, ParameterSpec] = {
    "policy": ParameterSpec("", "set-point policy (oracle: evaluation only)", choices=POLICIES),
    "fixed_setpoint": ParameterSpec("1", "slip set point of the fixed policy", *SETPOINT_RANGE),
    "fallback_setpoint": ParameterSpec("1", "slip set point when the policy's is unusable", *SETPOINT_RANGE),
    "conservative_setpoint": ParameterSpec("1", "floor of the uncertainty_aware set point", *SETPOINT_RANGE),
    "min_setpoint": ParameterSpec("1", "lower clip of any set point", *SETPOINT_RANGE),
    "max_setpoint": ParameterSpec("1", "upper clip of any set point", *SETPOINT_RANGE),
    "max_estimate_age": ParameterSpec("s", "oldest estimate (sim time since its stamp) still used", 0.0, 10.0),
    "confidence_sigmas": ParameterSpec("1", "z of the uncertainty_aware set point lambda^ - z sigma", 0.0, 5.0),
    "change_sigmas": ParameterSpec("1", "z_c of the uncertainty_aware drop detector (in combined sigmas)", 0.0, 100.0),
    "release_time": ParameterSpec(
        "s", "uncertainty_aware: hold at or below lambda_c after a detected drop (0: off)", 0.0, 1.0
    ),
    "kalman_process_std": ParameterSpec("1", "kalman policy: random-walk step sqrt(q) per estimate", 0.0, 0.1),
    "kalman_reset_sigmas": ParameterSpec(
        "1", "kalman policy: innovation gate g (in innovation sigmas) that restarts the filter", 0.0, 100.0
    ),
    "sliding_mode.reaching_gain": ParameterSpec(
        "1/s", "reaching gain k of s' = -k sat(s / phi)", 0.0, MAX_REACHING_GAIN
    ),
    "sliding_mode.boundary_layer": ParameterSpec("1", "boundary layer phi, in slip", 0.0, 0.5),
    "sliding_mode.integral_gain": ParameterSpec(
        "1/s", "conditional integrator gain k_i (0: off)", 0.0, MAX_INTEGRAL_GAIN
    ),
    "observer_time_constant": ParameterSpec(
        "s", "wheel-acceleration filter time constant of the tire-torque observer", 0.0, 0.1
    ),
    "min_speed": ParameterSpec("m/s", "anti-skid cut-out speed", 0.0, 100.0),
    "measurement_timeout": ParameterSpec("s", "hold on missing data before release to the pilot's demand", 0.0, 1.0),
    "lock_slip": ParameterSpec("1", "measured slip from which a wheel counts as locked", 0.5, 1.0),
    "probe.amplitude": ParameterSpec("1", "probe policy: dither amplitude, fraction of the base set point", 0.0, 0.5),
    "probe.half_period": ParameterSpec("s", "probe policy: time between two switches of the dither", 0.0, 1.0),
    "probe.settle": ParameterSpec("1", "probe policy: fraction of each half left out of the fit", 0.0, 0.9),
    "probe.step": ParameterSpec("1", "probe policy: offset change per significant slope (of the base)", 0.0, 0.5),
    "probe.max_offset": ParameterSpec("1", "probe policy: bound of the offset's magnitude, in slip", 0.0, 0.3),
    "probe.significance": ParameterSpec(
        "1", "probe policy: z a torque difference must exceed (in standard errors) to move the offset", 0.0, 20.0
    ),
    "probe.jump": ParameterSpec("1", "probe policy: base set-point change that clears the offset", 0.0, 1.0),
    "pilot.torque": ParameterSpec("N m", "pilot's brake torque demand per wheel after the ramp", 0.0, math.inf),
    "pilot.delay": ParameterSpec("s", "time after touchdown before the pilot brakes", 0.0, math.inf),
    "pilot.ramp_time": ParameterSpec("s", "time for the demand to ramp from 0 to pilot.torque", 0.0, math.inf),
}
"""Every controller parameter. The ranges are those of the dataclasses' checks (``SetpointParams``,
``SlidingModeGains``, ``PilotDemand``, ``ProbeParams``, ``ControllerConfig``) closed at both ends; the set
points' mutual order is checked by ``SetpointParams`` alone. tests/test_controller_config.py holds each range to
the checks."""

_SETPOINT_FIELDS = (
    "policy",
    "fixed_setpoint",
    "fallback_setpoint",
    "conservative_setpoint",
    "min_setpoint",
    "max_setpoint",
    "max_estimate_age",
    "confidence_sigmas",
    "change_sigmas",
    "release_time",
    "kalman_process_std",
    "kalman_reset_sigmas",
)
_PROBE_FIELDS = ("amplitude", "half_period", "settle", "step", "max_offset", "significance", "jump")


def flatten(section: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested parameter groups as ROS names: ``{"pilot": {"torque": 1}}`` -> ``{"pilot.torque": 1}``."""
    flat: dict[str, Any] = {}
    for key, value in section.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


def _number(values: Mapping[str, Any], name: str) -> Any:
    """Ints become floats (YAML ``20`` for ``20.0``); anything else is left to the dataclass checks."""
    value = values[name]
    return float(value) if isinstance(value, int) and not isinstance(value, bool) else value


def config_from_parameters(values: Mapping[str, Any]) -> ControllerConfig:
    """ControllerConfig from a flat mapping of every name in :data:`PARAMETERS`.

    Raises
    ------
    ValueError
        A missing or unknown name (listed), or a value out of range (the dataclass names it).
    """
    unknown = sorted(set(values) - set(PARAMETERS))
    missing = sorted(set(PARAMETERS) - set(values))
    if unknown or missing:
        raise ValueError(f"controller parameters: unknown {unknown}, missing {missing}; expected {sorted(PARAMETERS)}")
    setpoint = SetpointParams(**{name: _number(values, name) for name in _SETPOINT_FIELDS})
    gains = SlidingModeGains(
        reaching_gain=_number(values, "sliding_mode.reaching_gain"),
        boundary_layer=_number(values, "sliding_mode.boundary_layer"),
        integral_gain=_number(values, "sliding_mode.integral_gain"),
    )
    pilot = PilotDemand(
        torque=_number(values, "pilot.torque"),
        delay=_number(values, "pilot.delay"),
        ramp_time=_number(values, "pilot.ramp_time"),
    )
    probe = ProbeParams(**{name: _number(values, f"probe.{name}") for name in _PROBE_FIELDS})
    return ControllerConfig(
        probe=probe,
        gains=gains,
        setpoint=setpoint,
        pilot=pilot,
        observer_time_constant=_number(values, "observer_time_constant"),
        min_speed=_number(values, "min_speed"),
        measurement_timeout=_number(values, "measurement_timeout"),
        lock_slip=_number(values, "lock_slip"),
    )


def read_parameters(path: str | Path | None = None) -> dict[str, Any]:
    """The flat parameters of a ROS 2 parameter file (the ``/**`` or first node's ``ros__parameters``).

    Parameters
    ----------
    path : str or Path, optional
        Parameter file; default :func:`default_parameter_file`.

    Raises
    ------
    FileNotFoundError, ValueError
        Missing file, or not a ROS 2 parameter file.
    """
    path = Path(path) if path is not None else default_parameter_file()
    if not path.is_file():
        raise FileNotFoundError(f"controller parameter file {str(path)!r} does not exist")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"controller parameter file {str(path)!r} is not valid YAML: {exc}") from None
    if not isinstance(doc, Mapping) or not doc:
        raise ValueError(f"controller parameter file {str(path)!r} must map a node name to ros__parameters")
    node = doc.get("/**", next(iter(doc.values())))
    if not isinstance(node, Mapping) or not isinstance(node.get("ros__parameters"), Mapping):
        raise ValueError(f"controller parameter file {str(path)!r}: no ros__parameters mapping under the node name")
    return flatten(node["ros__parameters"])


def load_controller_config(path: str | Path | None = None, **overrides: Any) -> ControllerConfig:
    """ControllerConfig from a parameter file, with ROS-named overrides (``policy="oracle"``).

    Overrides use the flat names with dots replaced by double underscores where a Python
    keyword is needed: ``sliding_mode__reaching_gain=30.0``.

    Raises
    ------
    FileNotFoundError, ValueError
        Missing file, bad names, or values out of range.
    """
    values = read_parameters(path)
    values.update({name.replace("__", "."): value for name, value in overrides.items()})
    return config_from_parameters(values)
