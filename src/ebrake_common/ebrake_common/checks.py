"""Range checks for parameter dataclasses, with messages that name the field and the range."""

from __future__ import annotations

import math
import numbers


def check_number(
    owner: str,
    name: str,
    value: object,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    unit: str = "",
) -> None:
    """Raise ValueError unless ``value`` is a finite real number inside the given range.

    Parameters
    ----------
    owner, name : str
        Class and field, as in ``"AircraftParams"``, ``"mass"``.
    value : object
        The value to check; bools are rejected, they are not quantities.
    low, high : float or None
        Bounds; None means unbounded on that side.
    low_open, high_open : bool
        Exclude the bound itself.
    unit : str
        Unit shown after the range, e.g. ``"kg"``.

    Raises
    ------
    ValueError
        ``"<owner>.<name> must be a finite number <range> <unit>, got <value>"``.
    """
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)
    if ok and low is not None:
        ok = value > low if low_open else value >= low
    if ok and high is not None:
        ok = value < high if high_open else value <= high
    if not ok:
        allowed = describe_range(low, high, low_open, high_open, unit)
        raise ValueError(f"{owner}.{name} must be a finite number {allowed}, got {value!r}")


def check_int(owner: str, name: str, value: object, *, low: int = 0, high: int | None = None) -> None:
    """Raise ValueError unless ``value`` is an int in ``[low, high]``."""
    ok = isinstance(value, numbers.Integral) and not isinstance(value, bool) and value >= low
    if ok and high is not None:
        ok = value <= high
    if not ok:
        limit = f"in [{low}, {high}]" if high is not None else f">= {low}"
        raise ValueError(f"{owner}.{name} must be an integer {limit}, got {value!r}")


def describe_range(
    low: float | None, high: float | None, low_open: bool = False, high_open: bool = False, unit: str = ""
) -> str:
    """Human form of a range: ``> 0 kg``, ``in [0, 1]``, ``in (0, 0.5]``."""
    suffix = f" {unit}" if unit else ""
    if low is not None and high is not None:
        return f"in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}{suffix}"
    if low is not None:
        return f"{'>' if low_open else '>='} {low:g}{suffix}"
    if high is not None:
        return f"{'<' if high_open else '<='} {high:g}{suffix}"
    return "(any)" + suffix
