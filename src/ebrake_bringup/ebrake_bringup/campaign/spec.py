"""The campaign spec (YAML) and its expansion into landings, each with a content key.

A spec (``scripts/campaigns/*.yaml``, docs/campaign.md)::

    name: tiny
    scenarios: [Dry, table_i, runways/mine.yaml]   # names, groups, files (relative to the spec)
    policies: [oracle, mlp, {fixed: [0.10, 0.14]}]  # or "fixed@0.10"
    seeds: [0, 1]                                   # or {start: 0, count: 5}
    constants: {landing.max_time: 60.0}             # every landing
    grid: {actuator: [slow, fast]}                  # every combination of the lists
    draws:                                          # seeded random draws, one set per draw
      count: 3
      seed: 11
      parameters:
        mass: {uniform: [4000.0, 4965.0]}
        sensor_noise_scale: {choice: [0.5, 1.0, 2.0]}
    graph: {count: 2}                               # landings also run through the ROS graph

The landings are scenarios x (grid combinations x draws) x policies x seeds, in that nesting.
Draw ``i`` takes its values from ``numpy.random.default_rng([draws.seed, i])``, one parameter
after the other in sorted name order, so a landing's parameters are a function of the spec and
its indices alone. Its key is the SHA-256 of its resolved inputs (scenario file content, policy,
seed, parameters, model artifact, estimator and metric settings): the same landing in another
spec has the same key, and a changed input gives a new one.

Every value is validated here, before any landing runs; an error names the spec field.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ebrake_bringup.campaign.parameters import canonical_name, resolve
from ebrake_bringup.campaign.registry import policies as known_policies
from ebrake_bringup.campaign.registry import scenario_file, scenario_groups
from ebrake_bringup.metrics import MetricSettings
from ebrake_estimator.pipeline import EstimatorSettings
from ebrake_sim.runway import load_scenario

TOP_KEYS = ("name", "description", "scenarios", "policies", "seeds", "constants", "grid", "draws", "graph")
DISTRIBUTIONS = ("uniform", "loguniform", "normal", "integers", "choice")
GRAPH_LANDING_FIELDS = ("landing.touchdown_speed", "landing.sensor_noise", "landing.stop_speed",
                        "landing.max_time", "landing.rate_hz")  # fmt: skip
"""The ``landing.*`` parameters the simulator node takes; a landing with another one cannot run on the graph."""
KEY_LENGTH = 24
"""Hex digits of the SHA-256 kept as a landing key (96 bits)."""


@dataclass(frozen=True)
class Landing:
    """One landing of a campaign: everything that decides its result, and its key.

    Parameters
    ----------
    key : str
        Content key (hex), see the module docstring.
    scenario : str
        Scenario name (from its file), e.g. ``Dry``.
    scenario_source : str
        What loads it: a shipped name or an absolute file path.
    scenario_sha : str
        SHA-256 of the scenario file's bytes (hex).
    policy : str
        Label: the policy, or ``fixed@0.10`` for the fixed policy at 0.10.
    base_policy : str
        Controller policy (``fixed`` for every fixed set point).
    fixed_setpoint : float or None
        Set point of the fixed policy, 1.
    seed : int
        Sensor-noise and MC-dropout seed, >= 0.
    variant : int
        Index of the parameter set (grid combination x draw); landings of one scenario, variant and
        seed differ only by policy (the twins for "relative to oracle").
    params : tuple
        (canonical name, value) pairs, sorted by name.
    graph : bool
        Also run through the ROS graph.
    scenario_actuator : str or None
        Actuator preset the scenario file names (used unless the parameters set one).
    """

    key: str
    scenario: str
    scenario_source: str
    scenario_sha: str
    policy: str
    base_policy: str
    fixed_setpoint: float | None
    seed: int
    variant: int
    params: tuple[tuple[str, Any], ...]
    graph: bool = False
    scenario_actuator: str | None = None

    @property
    def param_dict(self) -> dict[str, Any]:
        """The parameters as a mapping."""
        return dict(self.params)


@dataclass(frozen=True)
class Campaign:
    """An expanded spec.

    Parameters
    ----------
    name : str
        Spec name.
    landings : tuple of Landing
        In spec order.
    parameter_names : tuple of str
        Every parameter a landing of the spec sets (the row's ``param.*`` columns).
    context : dict
        Inputs shared by every landing (model artifact digest, estimator and metric settings).
    """

    name: str
    landings: tuple[Landing, ...]
    parameter_names: tuple[str, ...]
    context: dict[str, Any] = field(default_factory=dict)

    def by_key(self, key: str) -> Landing:
        """The landing whose key starts with ``key``.

        Raises
        ------
        KeyError
            No landing, or several, match.
        """
        found = [landing for landing in self.landings if landing.key.startswith(key)]
        if len(found) != 1:
            raise KeyError(f"{len(found)} landings of campaign {self.name!r} have a key starting with {key!r}")
        return found[0]


class SpecError(ValueError):
    """A spec that cannot run; the message names the field."""


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes (hex)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def default_context(model: str | Path) -> dict[str, Any]:
    """The inputs every landing shares: the model artifact's digest, estimator and metric settings."""
    return {
        "model_sha256": file_sha256(model),
        "estimator": asdict(EstimatorSettings()),
        "metrics": asdict(MetricSettings()),
    }


def landing_key(payload: Mapping[str, Any]) -> str:
    """Content key of a landing's resolved inputs (canonical JSON, floats as Python's exact repr)."""
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:KEY_LENGTH]


def _fail(where: str, message: str) -> SpecError:
    return SpecError(f"{where}: {message}")


def _plain(value: Any, where: str) -> Any:
    """A parameter value as a JSON-exact scalar: bool, int, finite float or str."""
    if isinstance(value, bool | str):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real) and math.isfinite(value):
        return float(value)
    raise _fail(where, f"must be a number, a bool or a string, got {value!r}")


def _scenarios(items: Any, base: Path, where: str) -> list[tuple[str, str, str, str | None]]:
    """(name, source, sha, actuator preset) of every scenario entry, groups expanded, in order, duplicates dropped."""
    if not isinstance(items, list) or not items:
        raise _fail(where, f"must be a non-empty list of scenario names, groups or files, got {items!r}")
    groups = scenario_groups()
    out: dict[str, tuple[str, str, str, str | None]] = {}
    for i, item in enumerate(items):
        if not isinstance(item, str) or not item:
            raise _fail(f"{where}[{i}]", f"must be a scenario name, group or file, got {item!r}")
        members = groups.get(item, (item,))
        for member in members:
            looks_like_path = member.endswith((".yaml", ".yml")) or "/" in member
            source = str((base / member).resolve()) if looks_like_path and not Path(member).is_absolute() else member
            try:
                path = scenario_file(source)
                scenario = load_scenario(source)
            except (ValueError, FileNotFoundError) as exc:
                raise _fail(f"{where}[{i}]", str(exc)) from None
            preset = getattr(scenario, "actuator", None)
            out.setdefault(str(path), (scenario.name, source, file_sha256(path), preset))
    return list(out.values())


def _policies(items: Any, where: str) -> list[tuple[str, str, float | None]]:
    """(label, policy, fixed set point) of every policy entry."""
    if not isinstance(items, list) or not items:
        raise _fail(where, f"must be a non-empty list of policies, got {items!r}")
    allowed = known_policies()
    out: list[tuple[str, str, float | None]] = []
    for i, item in enumerate(items):
        here = f"{where}[{i}]"
        if isinstance(item, Mapping) and set(item) == {"fixed"}:
            values = item["fixed"] if isinstance(item["fixed"], list) else [item["fixed"]]
            for value in values:
                if isinstance(value, bool) or not isinstance(value, numbers.Real):
                    raise _fail(here, f"fixed set points must be numbers, got {value!r}")
                out.append((f"fixed@{float(value):.2f}", "fixed", float(value)))
        elif isinstance(item, str) and item.startswith("fixed@"):
            try:
                value = float(item.split("@", 1)[1])
            except ValueError:
                raise _fail(here, f"fixed@<set point> needs a number, got {item!r}") from None
            out.append((f"fixed@{value:.2f}", "fixed", value))
        elif isinstance(item, str) and item in allowed and item != "fixed":
            out.append((item, item, None))
        else:
            raise _fail(here, f"unknown policy {item!r}; allowed: {', '.join(p for p in allowed if p != 'fixed')}, "
                        "fixed@<set point> or {fixed: [set points]}")  # fmt: skip
    labels = [label for label, _, _ in out]
    if len(set(labels)) != len(labels):
        raise _fail(where, f"policies repeat: {labels}")
    return out


def _seeds(value: Any, where: str) -> list[int]:
    if isinstance(value, Mapping):
        extra = set(value) - {"start", "count"}
        start, count = value.get("start", 0), value.get("count")
        if extra or not all(isinstance(v, int) and not isinstance(v, bool) for v in (start, count)):
            raise _fail(where, f"must be a list of seeds or {{start: int >= 0, count: int >= 1}}, got {value!r}")
        value = list(range(start, start + count)) if count >= 1 else []
    if not isinstance(value, list) or not value:
        raise _fail(where, f"must be a non-empty list of integer seeds >= 0, got {value!r}")
    for i, seed in enumerate(value):
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0 or seed > 2**31 - 1:
            raise _fail(f"{where}[{i}]", f"must be an integer in [0, 2147483647], got {seed!r}")
    if len(set(value)) != len(value):
        raise _fail(where, f"seeds repeat: {value}")
    return list(value)


def _names(mapping: Any, where: str) -> dict[str, Any]:
    """A mapping keyed by canonical parameter names (errors name the entry)."""
    if mapping is None:
        return {}
    if not isinstance(mapping, Mapping):
        raise _fail(where, f"must be a mapping of parameter names, got {mapping!r}")
    out: dict[str, Any] = {}
    for raw, value in mapping.items():
        try:
            name = canonical_name(str(raw))
        except ValueError as exc:
            raise _fail(f"{where}.{raw}", str(exc)) from None
        if name in out:
            raise _fail(f"{where}.{raw}", f"names {name!r} twice")
        out[name] = value
    return out


def _draw(spec: Mapping[str, Any], rng: np.random.Generator, where: str) -> Any:
    """One value of a distribution entry."""
    if not isinstance(spec, Mapping) or len(spec) != 1 or next(iter(spec)) not in DISTRIBUTIONS:
        raise _fail(where, f"must be one of {{{': [...], '.join(DISTRIBUTIONS)}: [...]}}, got {spec!r}")
    kind, args = next(iter(spec.items()))
    if kind == "choice":
        if not isinstance(args, list) or not args:
            raise _fail(f"{where}.choice", f"must be a non-empty list, got {args!r}")
        return args[int(rng.integers(len(args)))]
    if not (isinstance(args, list) and len(args) == 2 and all(isinstance(a, numbers.Real) for a in args)):
        raise _fail(f"{where}.{kind}", f"must be a list of two numbers, got {args!r}")
    a, b = (float(x) for x in args)
    if kind == "normal":
        if not b >= 0.0:
            raise _fail(f"{where}.normal", f"needs [mean, std >= 0], got {args!r}")
        return float(rng.normal(a, b))
    if not a <= b:
        raise _fail(f"{where}.{kind}", f"needs [low, high] with low <= high, got {args!r}")
    if kind == "integers":
        return int(rng.integers(int(a), int(b), endpoint=True))
    if kind == "loguniform":
        if not a > 0.0:
            raise _fail(f"{where}.loguniform", f"needs low > 0, got {args!r}")
        return float(math.exp(rng.uniform(math.log(a), math.log(b))))
    return float(rng.uniform(a, b))


def _variants(doc: Mapping[str, Any], where: str) -> list[dict[str, Any]]:
    """Parameter sets: constants, then every grid combination x every draw."""
    constants = {k: _plain(v, f"{where}.constants.{k}") for k, v in _names(doc.get("constants"), "constants").items()}
    grid = _names(doc.get("grid"), "grid")
    for name, values in grid.items():
        if not isinstance(values, list) or not values:
            raise _fail(f"grid.{name}", f"must be a non-empty list of values, got {values!r}")
    combos = [dict(zip(grid, combo, strict=True)) for combo in itertools.product(*grid.values())] or [{}]
    draws_doc = doc.get("draws")
    draws: list[dict[str, Any]] = [{}]
    if draws_doc is not None:
        if not isinstance(draws_doc, Mapping) or set(draws_doc) - {"count", "seed", "parameters"}:
            raise _fail("draws", f"must be a mapping with count, seed, parameters, got {draws_doc!r}")
        count, seed = draws_doc.get("count"), draws_doc.get("seed", 0)
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise _fail("draws.count", f"must be an integer >= 1, got {count!r}")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise _fail("draws.seed", f"must be an integer >= 0, got {seed!r}")
        dists = _names(draws_doc.get("parameters"), "draws.parameters")
        if not dists:
            raise _fail("draws.parameters", "must name at least one parameter")
        draws = []
        for i in range(count):
            rng = np.random.default_rng([seed, i])
            here = "draws.parameters."
            draws.append({n: _plain(_draw(dists[n], rng, here + n), here + n) for n in sorted(dists)})
        clash = set(dists) & (set(grid) | set(constants))
        if clash:
            raise _fail("draws.parameters", f"{sorted(clash)} also set by grid or constants")
    if set(grid) & set(constants):
        raise _fail("grid", f"{sorted(set(grid) & set(constants))} also set by constants")
    variants = []
    for combo in combos:
        for draw in draws:
            values = {**constants, **{k: _plain(v, f"grid.{k}") for k, v in combo.items()}, **draw}
            variants.append(dict(sorted(values.items())))
    return variants


def _graph_capable(landing: Landing) -> bool:
    """Whether the nodes' parameters can express the landing: the sim node's ``landing.*`` fields only, and no
    actuator field on top of a preset, the spec's or the scenario's (the sim node would apply the preset alone)."""
    names = [n for n, _ in landing.params]
    if any(n.startswith("landing.") and n not in GRAPH_LANDING_FIELDS for n in names):
        return False
    fields = any(n.startswith("actuator.") and n != "actuator.preset" for n in names)
    return not (fields and (landing.scenario_actuator or "actuator.preset" in names))


def _graph_selection(doc: Any, landings: list[Landing]) -> set[str]:
    """Keys of the landings that also run through the graph."""
    if doc is None:
        return set()
    if not isinstance(doc, Mapping) or set(doc) - {"count", "keys"} or len(doc) != 1:
        raise _fail("graph", f"must be {{count: int >= 0}} or {{keys: [landing keys]}}, got {doc!r}")
    eligible = [x for x in landings if _graph_capable(x)]
    if "keys" in doc:
        keys = doc["keys"]
        if not isinstance(keys, list):
            raise _fail("graph.keys", f"must be a list of landing keys, got {keys!r}")
        chosen = set()
        for i, key in enumerate(keys):
            match = [x.key for x in eligible if isinstance(key, str) and key and x.key.startswith(key)]
            if len(match) != 1:
                raise _fail(f"graph.keys[{i}]", f"{key!r} matches {len(match)} graph-capable landings, need 1")
            chosen.add(match[0])
        return chosen
    count = doc["count"]
    if isinstance(count, bool) or not isinstance(count, int) or not 0 <= count <= len(eligible):
        raise _fail(
            "graph.count", f"must be an integer in [0, {len(eligible)}] (graph-capable landings), got {count!r}"
        )
    # The smallest keys: a pseudo-random subset that the spec alone decides.
    return {x.key for x in sorted(eligible, key=lambda x: x.key)[:count]}


def parse_spec(doc: Any, base: Path, context: Mapping[str, Any], name: str = "spec") -> Campaign:
    """Expand a parsed spec into landings, validating every field.

    Parameters
    ----------
    doc : Any
        The parsed YAML.
    base : Path
        Folder that relative scenario paths start from (the spec's).
    context : Mapping
        Inputs shared by every landing, hashed into each key (:func:`default_context`).
    name : str
        Name used when the spec has none.

    Raises
    ------
    SpecError
        The first invalid field, named.
    """
    if not isinstance(doc, Mapping):
        raise SpecError(f"spec must be a mapping at the top level, got {type(doc).__name__}")
    unknown = sorted(set(doc) - set(TOP_KEYS))
    if unknown:
        raise SpecError(f"spec: unknown key(s) {unknown}; allowed: {', '.join(TOP_KEYS)}")
    for required in ("scenarios", "policies", "seeds"):
        if required not in doc:
            raise SpecError(f"spec: missing {required!r}")
    scenarios = _scenarios(doc["scenarios"], base, "scenarios")
    policy_list = _policies(doc["policies"], "policies")
    seeds = _seeds(doc["seeds"], "seeds")
    variants = _variants(doc, "spec")
    for preset in dict.fromkeys(s[3] for s in scenarios):
        for v, values in enumerate(variants):
            for label, policy, fixed in policy_list:
                try:
                    resolve(values, policy, fixed, preset)
                except ValueError as exc:
                    raise SpecError(f"parameter set {v} ({values}), policy {label}: {exc}") from None
    landings: list[Landing] = []
    for scenario, source, sha, preset in scenarios:
        for v, values in enumerate(variants):
            for label, policy, fixed in policy_list:
                for seed in seeds:
                    key = landing_key({"scenario_sha256": sha, "policy": policy, "fixed_setpoint": fixed,
                                       "seed": seed, "params": values, **context})  # fmt: skip
                    landings.append(Landing(key, scenario, source, sha, label, policy, fixed, seed, v,
                                            tuple(values.items()), scenario_actuator=preset))  # fmt: skip
    keys = [x.key for x in landings]
    if len(set(keys)) != len(keys):
        raise SpecError("spec: two landings resolve to the same inputs (a scenario listed twice under two names?)")
    graph = _graph_selection(doc.get("graph"), landings)
    if graph:
        landings = [Landing(**{**x.__dict__, "graph": x.key in graph}) for x in landings]
    names = tuple(sorted({n for v in variants for n in v}))
    return Campaign(str(doc.get("name", name)), tuple(landings), names, dict(context))


def load_spec(path: str | Path, context: Mapping[str, Any]) -> Campaign:
    """Read (safe YAML) and expand a spec file; see :func:`parse_spec`.

    Raises
    ------
    FileNotFoundError, SpecError
        A missing file, invalid YAML, or an invalid field (named).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"campaign spec {str(path)!r} does not exist")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise SpecError(f"campaign spec {str(path)!r} is not valid YAML: {exc}") from None
    try:
        return parse_spec(doc, path.parent, context, name=path.stem)
    except SpecError as exc:
        raise SpecError(f"campaign spec {str(path)!r}: {exc}") from None


def policy_labels(landings: Sequence[Landing]) -> list[str]:
    """Policy labels in first-seen order."""
    return list(dict.fromkeys(x.policy for x in landings))
