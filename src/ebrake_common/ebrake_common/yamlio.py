"""Reading the package's YAML files with errors that name the file and the field."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar("T")

PROVENANCE = ("public", "assumption")
"""Allowed ``source`` tags of a documented parameter value."""
MAX_YAML_BYTES = 256 * 1024
"""Largest YAML file read, bytes: parameter and scenario files are a few kB."""


class _NoAliasLoader(yaml.SafeLoader):
    """Safe loader that refuses aliases (``*name``): no parameter file needs them, and nested
    aliases expand a file of a few hundred bytes into gigabytes (the "billion laughs")."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.composer.ComposerError(
                None, None, f"aliases are not allowed (found *{event.anchor})", event.start_mark
            )
        return super().compose_node(parent, index)


def read_yaml(path: str | Path, what: str) -> dict[str, Any]:
    """Parse ``path`` as a YAML mapping.

    Parameters
    ----------
    path : str or Path
        File to read.
    what : str
        What the file is (``aircraft file``, ``scenario``), for messages.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ValueError
        If it is larger than ``MAX_YAML_BYTES``, not valid YAML, uses an alias, or its top level is
        not a mapping.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what} {str(path)!r} does not exist")
    size = path.stat().st_size
    if size > MAX_YAML_BYTES:
        raise ValueError(f"{what} {str(path)!r} must be at most {MAX_YAML_BYTES} bytes, got {size}")
    try:
        doc = yaml.load(path.read_text(), Loader=_NoAliasLoader)
    except yaml.YAMLError as exc:
        raise ValueError(f"{what} {str(path)!r} is not valid YAML: {exc}") from None
    if not isinstance(doc, dict):
        raise ValueError(f"{what} {str(path)!r} must hold a mapping at the top level, got {type(doc).__name__}")
    return doc


def parameter_value(entry: Any, where: str) -> Any:
    """The value of one parameter entry: a plain value, or ``{value, unit, source, ref}``.

    The long form documents provenance: ``source`` is ``public`` (with ``ref``
    naming where the number is published) or ``assumption`` (with ``ref``
    giving the reasoning).
    """
    if not isinstance(entry, dict):
        return entry
    extra = set(entry) - {"value", "unit", "source", "ref"}
    if "value" not in entry or extra:
        raise ValueError(f"{where} must be a number or a mapping with keys value, unit, source, ref; got {entry!r}")
    source = entry.get("source")
    if source is not None and source not in PROVENANCE:
        raise ValueError(f"{where}.source must be one of {PROVENANCE}, got {source!r}")
    return entry["value"]


def build(cls: type[T], section: Any, where: str, **fixed: Any) -> T:
    """Construct the dataclass ``cls`` from a YAML mapping, rejecting unknown or missing keys.

    Parameters
    ----------
    cls : type
        A dataclass whose ``__post_init__`` validates ranges.
    section : Any
        The parsed YAML mapping of parameter entries.
    where : str
        Location for messages, e.g. ``"aircraft file 'p180.yaml': aircraft"``.
    **fixed
        Fields given by the caller rather than the file.
    """
    if not isinstance(section, Mapping):
        raise ValueError(f"{where} must be a mapping of parameters, got {type(section).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(section) - set(fields))
    if unknown:
        raise ValueError(f"{where}: unknown parameter(s) {unknown}; allowed: {sorted(fields)}")
    values = {key: parameter_value(entry, f"{where}.{key}") for key, entry in section.items()}
    values.update(fixed)
    missing = sorted(
        name
        for name, f in fields.items()
        if name not in values and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    )
    if missing:
        raise ValueError(f"{where}: missing parameter(s) {missing}")
    for name, value in values.items():
        if fields[name].type in ("float", float) and isinstance(value, int) and not isinstance(value, bool):
            values[name] = float(value)
    try:
        return cls(**values)
    except TypeError as exc:
        raise ValueError(f"{where}: {exc}") from None
