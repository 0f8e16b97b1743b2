"""Argument checks shared by the device modules: one-line errors that name the fix."""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable
from typing import Any

from .._errors import StickslipError

__all__ = [
    "MAX_ACTUATORS",
    "PHYSICAL_RANGE",
    "count",
    "nonnegative",
    "one_of",
    "physical",
    "positive",
]


def positive(name: str, value: Any, fix: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise StickslipError(f"{name} must be a number, got {value!r}; {fix}") from None
    if not (math.isfinite(x) and x > 0.0):
        raise StickslipError(f"{name} must be finite and > 0, got {value!r}; {fix}")
    return x


def nonnegative(name: str, value: Any, fix: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise StickslipError(f"{name} must be a number, got {value!r}; {fix}") from None
    if not (math.isfinite(x) and x >= 0.0):
        raise StickslipError(f"{name} must be finite and >= 0, got {value!r}; {fix}")
    return x


#: The largest magnitude of a body's or a friction law's number in SI units: beyond it the
#: products the simulation forms (weight, torque, energy) leave the floating-point range or
#: lose every digit, and the speeds come out NaN (a disk of 1e308 kg).
PHYSICAL_RANGE = (1e-15, 1e12)
#: Most actuators a device may have (arrays of actuators x samples are built).
MAX_ACTUATORS = 64


def physical(name: str, value: Any, fix: str, *, zero: bool = False) -> float:
    """A positive (``zero``: or zero) SI number within :data:`PHYSICAL_RANGE`."""
    x = nonnegative(name, value, fix) if zero else positive(name, value, fix)
    lo, hi = PHYSICAL_RANGE
    if x > hi or (0 < x < lo):
        raise StickslipError(
            f"{name} = {value!r} is outside the range {lo:g}..{hi:g} (SI units) the simulation "
            f"handles; {fix}"
        )
    return x


def count(name: str, value: Any, fix: str, *, maximum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise StickslipError(f"{name} must be a whole number >= 1, got {value!r}; {fix}")
    if maximum is not None and int(value) > maximum:
        raise StickslipError(f"{name} must be at most {maximum}, got {value!r}; {fix}")
    return int(value)


def one_of(names: Iterable[str]) -> str:
    """``'a'``, ``'a' or 'b'``, ``'a', 'b' or 'c'``: the names for an error message."""
    quoted = [repr(x) for x in names]
    return quoted[0] if len(quoted) == 1 else ", ".join(quoted[:-1]) + " or " + quoted[-1]
