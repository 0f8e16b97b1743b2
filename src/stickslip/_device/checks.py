"""Argument checks shared by the device modules: one-line errors that name the fix."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._errors import StickslipError

__all__ = ["count", "nonnegative", "positive"]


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
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise StickslipError(f"{name} must be an integer >= 1, got {value!r}; {fix}")
    return int(value)
