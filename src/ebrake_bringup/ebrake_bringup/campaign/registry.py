"""What a campaign spec may name, looked up from the code at run time (not copied lists).

Policies come from ``ebrake_controller.setpoint.POLICIES``; actuator presets from
``ebrake_sim.actuator_presets.ACTUATOR_PRESETS`` when that module exists (none otherwise);
scenario groups are ``table_i`` (Table I of the paper, in its order), ``shipped`` (every
shipped scenario file), every sub-folder of the shipped scenario folder (a group named after
it), ``off_family`` (``ebrake_sim.runway.OFF_FAMILY``, the runways outside the estimator's training
family) and any group a ``SCENARIO_GROUPS`` mapping of ``ebrake_sim.runway`` defines.
"""

from __future__ import annotations

import importlib
from pathlib import Path

from ebrake_common.actuator import ActuatorParams
from ebrake_sim import runway

TABLE_I = ("Snow", "Wet", "Dry", "SDS", "WSW", "DSD", "SWS", "WDW", "DWD", "SWD", "WDS", "DSW", "DW", "WD", "SD")
"""Table I of Crocetti et al. 2021, in the table's order (the scenario names of scripts/campaign.py)."""


def policies() -> tuple[str, ...]:
    """Set-point policies the controller accepts."""
    from ebrake_controller.setpoint import POLICIES

    return tuple(POLICIES)


def actuator_presets() -> dict[str, ActuatorParams]:
    """Named actuator presets of this code version, name -> parameters (empty if it has none)."""
    try:
        module = importlib.import_module("ebrake_sim.actuator_presets")
    except ModuleNotFoundError:
        return {}
    return {name: preset.params for name, preset in module.ACTUATOR_PRESETS.items()}


def scenario_groups() -> dict[str, tuple[str, ...]]:
    """Scenario groups, name -> scenario names or file paths, in a stable order."""
    groups: dict[str, tuple[str, ...]] = {"table_i": TABLE_I, "shipped": tuple(runway.list_scenarios())}
    root = runway.scenario_dir()
    for folder in sorted(p for p in root.iterdir() if p.is_dir()):
        files = tuple(str(f) for f in sorted(folder.glob("*" + runway.SCENARIO_SUFFIX)))
        if files:
            groups[folder.name] = files
    if getattr(runway, "OFF_FAMILY", None):
        groups["off_family"] = tuple(runway.OFF_FAMILY)
    for name, members in getattr(runway, "SCENARIO_GROUPS", {}).items():
        groups[name] = tuple(str(m) for m in members)
    return groups


def scenario_file(name_or_path: str) -> Path:
    """The file behind a shipped scenario name or a path (what the landing key hashes).

    Raises
    ------
    ValueError, FileNotFoundError
        Unknown name (the known ones listed) or a missing file.
    """
    text = str(name_or_path)
    if text.endswith((".yaml", ".yml")) or "/" in text:
        path = Path(text)
        if not path.is_file():
            raise FileNotFoundError(f"scenario file {text!r} does not exist")
        return path.resolve()
    path = runway.scenario_dir() / (text.lower() + runway.SCENARIO_SUFFIX)
    if not path.is_file():
        known = ", ".join(runway.list_scenarios())
        raise ValueError(f"unknown scenario {text!r}; known scenarios: {known}; groups: {', '.join(scenario_groups())}")
    return path
