"""Runways as surface segments along the roll distance, and the scenario files that describe them.

A scenario file (YAML)::

    name: DSW
    description: Dry -> Snow -> Wet
    surfaces:                 # optional: more curves besides the named ones (NAMED_SURFACES)
      sticky: {b1: 1.1, b2: 20.0, b3: 0.4}                                  # Burckhardt
      grip: {law: pacejka, stiffness: 9.0, shape: 1.7, peak: 0.9, curvature: 0.6}
      soft: {law: kiencke, slope: 15.0, c1: 60.0, c2: 10.0}
    segments:                 # in order; the first starts at 0, the last runs to the end
      - {start: 0.0, surface: dry}             # start: m rolled since touchdown
      - {start: 40.0, surface: cobblestone_wet}
      - {start: 80.0, left: grip, right: dry}  # split-mu: one surface per wheel
    actuator: fast            # optional: brake actuator preset (ebrake_sim.actuator_presets)

A segment covers [start, next start); wheel 0 is left, 1 is right. A surface's ``law`` is
``burckhardt`` (the default), ``pacejka`` or ``kiencke``, with that law's parameters as keys;
each law refuses unphysical parameters (negative friction on slip [0, 1], no peak inside it)
naming the field. Files are read by ``yamlio.read_yaml``: at most ``MAX_YAML_BYTES``, no aliases.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ebrake_common.friction import ROADS, TABLE_ROADS, Burckhardt
from ebrake_common.friction_law import FrictionLaw
from ebrake_common.paths import data_dir
from ebrake_common.yamlio import read_yaml
from ebrake_sim.actuator_presets import check_preset_name
from ebrake_sim.kiencke import KIENCKE_ROADS, Kiencke
from ebrake_sim.magic_formula import MAGIC_FORMULA_ROADS, Pacejka

SCENARIO_SUFFIX = ".yaml"
WHEELS = 2
NAMED_SURFACES: dict[str, FrictionLaw] = {**TABLE_ROADS, **MAGIC_FORMULA_ROADS, **KIENCKE_ROADS, **ROADS}
"""Surfaces a segment may name without defining them: the paper's roads, the Burckhardt table, the
magic-formula and the Kiencke curves."""
LAWS: dict[str, tuple[type, tuple[str, ...]]] = {
    "burckhardt": (Burckhardt, ("b1", "b2", "b3")),
    "pacejka": (Pacejka, ("stiffness", "shape", "peak", "curvature")),
    "kiencke": (Kiencke, ("slope", "c1", "c2")),
}
"""Friction laws a scenario's ``surfaces`` may use, with their parameters."""
OFF_FAMILY = ("OffTable", "OffLaws", "OffSplit")
"""Shipped scenarios off the estimator's training family (table roads, unseen laws)."""


@dataclass(frozen=True)
class Segment:
    """One stretch of runway.

    Parameters
    ----------
    start : float
        Distance from the touchdown point where the segment begins, m, >= 0.
    surfaces : tuple of str
        Surface name under the (left, right) wheel.
    """

    start: float
    surfaces: tuple[str, str]


@dataclass(frozen=True)
class Scenario:
    """A runway: surface segments per wheel along the roll distance.

    Parameters
    ----------
    name : str
        Scenario name (Table I names for the shipped ones: ``Dry``, ``DSW``, ...).
    segments : tuple of Segment
        In increasing ``start`` order, the first at 0 m.
    curves : Mapping of str to FrictionLaw
        Every surface name the segments use, with its friction curve.
    description : str
        Free text.
    actuator : str or None
        Brake actuator preset the scenario asks for (a key of ``ACTUATOR_PRESETS``); None: the
        aircraft file's actuator. A preset named for the run takes precedence.
    """

    name: str
    segments: tuple[Segment, ...]
    curves: Mapping[str, FrictionLaw] = field(default_factory=lambda: dict(NAMED_SURFACES))
    description: str = ""
    actuator: str | None = None

    def __post_init__(self) -> None:
        owner = f"Scenario {self.name!r}"
        if not self.segments:
            raise ValueError(f"{owner}: segments must hold at least one segment, got none")
        previous = None
        for i, seg in enumerate(self.segments):
            if not (isinstance(seg.start, int | float) and math.isfinite(seg.start) and seg.start >= 0.0):
                raise ValueError(f"{owner}: segments[{i}].start must be a finite number >= 0 m, got {seg.start!r}")
            if i == 0 and seg.start != 0.0:
                raise ValueError(f"{owner}: segments[0].start must be 0 m (the touchdown point), got {seg.start!r}")
            if previous is not None and seg.start <= previous:
                raise ValueError(
                    f"{owner}: segments[{i}].start must be > segments[{i - 1}].start ({previous!r} m),"
                    f" got {seg.start!r}"
                )
            previous = seg.start
            if len(seg.surfaces) != WHEELS:
                raise ValueError(
                    f"{owner}: segments[{i}] must name {WHEELS} surfaces (left, right), got {seg.surfaces!r}"
                )
            for name in seg.surfaces:
                if name not in self.curves:
                    raise ValueError(
                        f"{owner}: segments[{i}] surface must be one of {sorted(self.curves)}, got {name!r}"
                    )
        if self.actuator is not None:
            try:
                check_preset_name(self.actuator)
            except ValueError as exc:
                raise ValueError(f"{owner}: actuator: {exc}") from None

    @property
    def starts(self) -> tuple[float, ...]:
        """Start of every segment, m."""
        return tuple(seg.start for seg in self.segments)

    def segment_index(self, position: float) -> int:
        """Index of the segment under ``position`` (m rolled; before 0 counts as the first)."""
        return max(bisect.bisect_right(self.starts, position) - 1, 0)

    def surface_at(self, position: float, wheel: int) -> tuple[str, FrictionLaw]:
        """Surface name and friction curve under ``wheel`` (0 left, 1 right) at ``position`` (m)."""
        if wheel not in (0, 1):
            raise ValueError(f"wheel must be 0 (left) or 1 (right), got {wheel!r}")
        name = self.segments[self.segment_index(position)].surfaces[wheel]
        return name, self.curves[name]


def scenario_dir() -> Path:
    """Folder of the shipped scenario files."""
    return data_dir("ebrake_sim", "scenarios")


def list_scenarios() -> list[str]:
    """Names of the shipped scenarios, sorted (``load_scenario`` accepts each, case-insensitively)."""
    return sorted(_scenario_name(path) for path in scenario_dir().glob("*" + SCENARIO_SUFFIX))


def _scenario_name(path: Path) -> str:
    doc = read_yaml(path, "scenario")
    return str(doc.get("name", path.stem))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A shipped scenario by name (case-insensitive, e.g. ``"DSW"``) or any scenario file by path.

    Raises
    ------
    ValueError
        Unknown scenario name (the message lists the known ones), malformed YAML,
        unknown keys, or a field out of range (the message names it).
    FileNotFoundError
        A path that does not exist.
    """
    text = str(name_or_path)
    looks_like_path = isinstance(name_or_path, Path) or text.endswith((".yaml", ".yml")) or "/" in text
    if looks_like_path:
        return parse_scenario(read_yaml(text, "scenario"), text)
    path = scenario_dir() / (text.lower() + SCENARIO_SUFFIX)
    if not path.is_file():
        raise ValueError(f"unknown scenario {text!r}; known scenarios: {', '.join(list_scenarios())} (or a .yaml path)")
    return parse_scenario(read_yaml(path, "scenario"), str(path))


def road_scenario(name: str) -> Scenario:
    """A shipped scenario by name, else a runway of the named surface (``NAMED_SURFACES``) under both wheels.

    Raises
    ------
    ValueError
        A name that is neither a shipped scenario nor a named surface.
    """
    try:
        return load_scenario(name)
    except ValueError:
        return parse_scenario({"name": name, "segments": [{"start": 0.0, "surface": name}]}, source=name)


_TOP_KEYS = {"name", "description", "surfaces", "segments", "actuator"}
_SEGMENT_KEYS = {"start", "surface", "left", "right"}


def parse_scenario(doc: Mapping[str, Any], source: str = "<mapping>") -> Scenario:
    """Build a :class:`Scenario` from its parsed YAML mapping; ``source`` names it in errors.

    Raises
    ------
    ValueError
        Unknown keys, a missing or ill-typed field, or a value out of range; the message
        names the file and the field.
    """
    where = f"scenario {source!r}"
    unknown = sorted(set(doc) - _TOP_KEYS)
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(_TOP_KEYS)}")
    curves: dict[str, FrictionLaw] = dict(NAMED_SURFACES)
    custom = doc.get("surfaces") or {}
    if not isinstance(custom, Mapping):
        raise ValueError(
            f"{where}: surfaces must be a mapping name -> {{law, parameters}}, got {type(custom).__name__}"
        )
    for name, params in custom.items():
        curves[str(name)] = _law(params, f"{where}: surfaces.{name}")
    raw = doc.get("segments")
    if not isinstance(raw, list) or not raw:
        raise ValueError(f"{where}: segments must be a non-empty list of {{start, surface | left, right}}, got {raw!r}")
    segments = []
    for i, seg in enumerate(raw):
        at = f"{where}: segments[{i}]"
        if not isinstance(seg, Mapping):
            raise ValueError(f"{at} must be a mapping with start and surface (or left and right), got {seg!r}")
        extra = sorted(set(seg) - _SEGMENT_KEYS)
        if extra:
            raise ValueError(f"{at}: unknown key(s) {extra}; allowed: {sorted(_SEGMENT_KEYS)}")
        if "start" not in seg:
            raise ValueError(f"{at}.start is missing (distance from touchdown, m)")
        if "surface" in seg and not ({"left", "right"} & set(seg)):
            names = (seg["surface"], seg["surface"])
        elif {"left", "right"} <= set(seg) and "surface" not in seg:
            names = (seg["left"], seg["right"])
        else:
            raise ValueError(f"{at} must give either surface or both left and right, got keys {sorted(seg)}")
        for name in names:
            if str(name) not in curves:
                raise ValueError(f"{at} surface must be one of {sorted(curves)}, got {name!r}")
        segments.append(Segment(_number(seg["start"], f"{at}.start"), (str(names[0]), str(names[1]))))
    name = str(doc.get("name", Path(source).stem))
    actuator = doc.get("actuator")
    if actuator is not None and not isinstance(actuator, str):
        raise ValueError(f"{where}: actuator must be a preset name (string), got {actuator!r}")
    try:
        return Scenario(name, tuple(segments), curves, str(doc.get("description", "")), actuator)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


def _law(params: Any, where: str) -> FrictionLaw:
    """One ``surfaces`` entry as a friction law; ``where`` names it in errors."""
    if not isinstance(params, Mapping):
        raise ValueError(f"{where} must be a mapping {{law, parameters}}, got {type(params).__name__}")
    kind = params.get("law", "burckhardt")
    if kind not in LAWS:
        raise ValueError(f"{where}.law must be one of {sorted(LAWS)}, got {kind!r}")
    cls, names = LAWS[kind]
    keys = set(params) - {"law"}
    if keys != set(names):
        raise ValueError(
            f"{where}: a {kind} surface takes exactly the keys {', '.join(names)} (and law),"
            f" got {', '.join(sorted(map(str, keys))) or 'none'}"
        )
    try:
        return cls(*(_number(params[k], f"{where}.{k}") for k in names))
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{where} must be a number, got {value!r}")
    return float(value)
