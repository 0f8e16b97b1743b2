"""Argument checks shared by the device modules: one-line errors that name the fix."""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable
from typing import Any

from .._errors import StickslipError

__all__ = ["count", "nonnegative", "one_of", "positive"]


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


def count(name: str, value: Any, fix: str) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise StickslipError(f"{name} must be an integer >= 1, got {value!r}; {fix}")
    return int(value)


def one_of(names: Iterable[str]) -> str:
    """``'a'``, ``'a' or 'b'``, ``'a', 'b' or 'c'``: the names for an error message."""
    quoted = [repr(x) for x in names]
    return quoted[0] if len(quoted) == 1 else ", ".join(quoted[:-1]) + " or " + quoted[-1]
