"""Named brake-actuator presets (``slow``, ``medium``, ``fast``) and the rule that picks a run's actuator.

No public source gives the release rate of an aircraft electromechanical brake (EMB), so
the presets span what is published for simulated brakes and what the lock-free transition
needs; every value states whether it is published or an assumption (docs/sim.md,
"Actuator presets"):

``slow`` (the aircraft file's default, p180.yaml)
    20 ms lag, 40 kN m/s, 8 kN m: the assumption the project started from, between the
    10 ms and 30 ms lags of the public simulation examples. Too slow to shed the dry-road
    torque before a wheel that runs onto snow locks (issue 13).
``medium``
    10 ms lag (MathWorks ``sldemo_absbrake``, a hydraulic brake: public), 100 kN m/s
    (assumption: 0 to 8 kN m in 80 ms).
``fast``
    5 ms lag, 400 kN m/s (assumption: an EMB "equal to or faster than hydraulic", as
    manufacturers claim, taken as twice the hydraulic example; the slew is above the
    122-255 kN m/s that a single wheel needs to avoid the lock at a dry-to-snow change).

All three keep the 8 kN m torque limit: it is the brake's capacity sized to the aircraft
(about 25 % above the dry-asphalt peak friction torque), not a property of the motor's
speed, and so the controller, whose model of the actuator is only ``max_torque``, is the
same for every preset.

A run's actuator: the preset named for the run (sim node parameter ``actuator``,
``--actuator`` of the scripts, ``run_closed_loop(actuator=...)``), else the preset the
scenario file names (``actuator:`` field), else the aircraft file's ``actuator:`` section.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ebrake_common.actuator import ActuatorParams, load_actuator
from ebrake_common.checks import check_number

TIME_CONSTANT_RANGE = (0.001, 0.1)
"""Allowed lag time constant of a preset, s: from a 1 kHz-step-limited 1 ms to a 100 ms brake."""
RATE_LIMIT_RANGE = (1.0e3, 1.0e7)
"""Allowed slew limit of a preset, N m/s."""
MAX_TORQUE_RANGE = (1.0e3, 5.0e4)
"""Allowed torque limit of a preset, N m."""


@dataclass(frozen=True)
class ActuatorPreset:
    """A named actuator with its provenance.

    Parameters
    ----------
    name : str
        Registry key, non-empty.
    time_constant : float
        Lag time constant tau, s, in TIME_CONSTANT_RANGE = [0.001, 0.1].
    rate_limit : float
        Slew limit of the output torque, N m/s, in RATE_LIMIT_RANGE = [1e3, 1e7].
    max_torque : float
        Torque limit, N m, in MAX_TORQUE_RANGE = [1e3, 5e4].
    source : str
        Where each value comes from (``public``: the reference; ``assumption``: the reasoning).
    """

    name: str
    time_constant: float
    rate_limit: float
    max_torque: float
    source: str

    def __post_init__(self) -> None:
        owner = type(self).__name__
        if not (isinstance(self.name, str) and self.name):
            raise ValueError(f"{owner}.name must be a non-empty string, got {self.name!r}")
        check_number(owner, "time_constant", self.time_constant, low=TIME_CONSTANT_RANGE[0],
                     high=TIME_CONSTANT_RANGE[1], unit="s")  # fmt: skip
        check_number(owner, "rate_limit", self.rate_limit, low=RATE_LIMIT_RANGE[0], high=RATE_LIMIT_RANGE[1],
                     unit="N m/s")  # fmt: skip
        check_number(owner, "max_torque", self.max_torque, low=MAX_TORQUE_RANGE[0], high=MAX_TORQUE_RANGE[1],
                     unit="N m")  # fmt: skip
        if not (isinstance(self.source, str) and self.source):
            raise ValueError(f"{owner}.source must be a non-empty string, got {self.source!r}")

    @property
    def params(self) -> ActuatorParams:
        """The preset as the plant's actuator parameters."""
        return ActuatorParams(self.time_constant, self.rate_limit, self.max_torque)


ACTUATOR_PRESETS: dict[str, ActuatorPreset] = {
    preset.name: preset
    for preset in (
        ActuatorPreset(
            "slow", 0.02, 40_000.0, 8_000.0,
            "assumption (config/p180.yaml): 20 ms lag, about 8 Hz torque-loop bandwidth, between the 10 ms "
            "(MathWorks sldemo_absbrake) and 30 ms (OpenModelica ABS) lags of public simulations; 40 kN m/s: "
            "0 to 8 kN m in 0.2 s; 8 kN m: 25 % above the dry-asphalt peak friction torque",
        ),
        ActuatorPreset(
            "medium", 0.01, 100_000.0, 8_000.0,
            "public lag: 10 ms, MathWorks sldemo_absbrake (hydraulic); assumption: 100 kN m/s, 0 to 8 kN m in "
            "80 ms; 8 kN m as slow",
        ),
        ActuatorPreset(
            "fast", 0.005, 400_000.0, 8_000.0,
            "assumption: EMB response equal to or faster than hydraulic (manufacturers' claim, no public "
            "figure) taken as half the 10 ms hydraulic lag; 400 kN m/s is above the 122-255 kN m/s a single "
            "wheel needs to avoid the lock at a dry-to-snow change at 20-45 m/s (issue 13); 8 kN m as slow",
        ),
    )
}  # fmt: skip
"""The presets by name; ``slow`` equals the shipped aircraft file's actuator."""


def check_preset_name(name: str) -> str:
    """``name`` if it is a preset, else ValueError naming the allowed values."""
    if name not in ACTUATOR_PRESETS:
        raise ValueError(f"unknown actuator preset {name!r}; allowed: {', '.join(ACTUATOR_PRESETS)}")
    return name


def actuator_preset(name: str) -> ActuatorParams:
    """The actuator parameters of preset ``name`` (ValueError naming the allowed values if unknown)."""
    return ACTUATOR_PRESETS[check_preset_name(name)].params


def resolve_actuator(
    preset: str | None, scenario_preset: str | None = None, aircraft_file: str | Path | None = None
) -> ActuatorParams:
    """The actuator of a run: the run's preset, else the scenario's, else the aircraft file's section.

    Parameters
    ----------
    preset : str or None
        Preset named for the run; None or "" for none.
    scenario_preset : str or None
        Preset named by the scenario file (``Scenario.actuator``); None for none.
    aircraft_file : str or Path or None
        Aircraft file whose ``actuator:`` section is the default (None: config/p180.yaml).
    """
    if preset:
        return actuator_preset(preset)
    if scenario_preset:
        return actuator_preset(scenario_preset)
    return load_actuator(aircraft_file)


def actuator_label(actuator: ActuatorParams) -> str:
    """The preset name of ``actuator`` if it equals one, else its values (for titles and results)."""
    for name, preset in ACTUATOR_PRESETS.items():
        if preset.params == actuator:
            return name
    return (
        f"{actuator.time_constant * 1e3:g} ms, {actuator.rate_limit / 1e3:g} kN m/s, {actuator.max_torque / 1e3:g} kN m"
    )
