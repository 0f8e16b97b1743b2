"""Amplifier limits on a feedforward input: range and slew rate, refused or clipped."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._actuator.kernels import slew_limit
from .._errors import InputLimitError, StickslipError

__all__ = ["InputLimits", "StickslipWarning", "apply_limits"]


class StickslipWarning(UserWarning):
    """Something was changed to make a request work (e.g. an input was clipped)."""


@dataclass(frozen=True)
class InputLimits:
    """Amplifier limits: output range [low, high] (input unit) and optional slew rate (unit/s).

    With ``clip`` an input beyond the limits is clipped (and rate-limited) with a warning;
    otherwise it raises :class:`InputLimitError`.

    Parameters
    ----------
    low, high
        The amplifier's output range in the model's input unit (V); ``-inf``/``inf`` for no
        limit on that side.
    slew_per_s
        Largest rate of change of the input (input unit per s), or None for no limit.
    clip
        Clip (and rate-limit) an input beyond the limits, with a :class:`StickslipWarning`,
        instead of raising :class:`InputLimitError`.
    """

    low: float = -150.0
    high: float = 150.0
    slew_per_s: float | None = None
    clip: bool = False

    def __post_init__(self) -> None:
        if not (self.low < self.high):  # also refuses NaN; +-inf means no limit on that side
            raise StickslipError(f"input range must have low < high, got [{self.low}, {self.high}]")
        if self.slew_per_s is not None and not (
            math.isfinite(self.slew_per_s) and self.slew_per_s > 0
        ):
            raise StickslipError(f"slew-rate limit must be positive, got {self.slew_per_s!r}")


def _outward(v: float, *, up: bool) -> float:
    """``v`` rounded away from the inside of a range (up, or down) to two significant digits."""
    if v == 0 or not math.isfinite(v):
        return v
    step = 10.0 ** (math.floor(math.log10(abs(v))) - 1)
    return (math.ceil(v / step) if up else math.floor(v / step)) * step


def apply_limits(
    u: NDArray[np.float64], sample_rate_hz: float, limits: InputLimits
) -> tuple[NDArray[np.float64], bool]:
    """Check (or clip) an input against amplifier limits; returns (input, clipped)."""
    clipped = False
    over = np.maximum(u - limits.high, limits.low - u)
    k = int(np.argmax(over))
    if over[k] > 0:
        msg = (
            f"input reaches {u[k]:.4g} at t = {k / sample_rate_hz:.6g} s, outside the amplifier "
            f"range [{limits.low:g}, {limits.high:g}] by {over[k]:.4g}"
        )
        if not limits.clip:
            # a range that holds this input: the limits widened to it, rounded outwards
            lo = min(limits.low, _outward(float(np.min(u)), up=False))
            hi = max(limits.high, _outward(float(np.max(u)), up=True))
            raise InputLimitError(
                msg + "; lower the amplitude or raise the amplifier range (--input-range "
                f"{lo:g}:{hi:g} holds this input)",
                size=float(over[k]),
                time_s=k / sample_rate_hz,
            )
        warnings.warn(msg + "; clipped", StickslipWarning, stacklevel=3)
        u = np.clip(u, limits.low, limits.high)
        clipped = True
    if limits.slew_per_s is not None and u.size > 1:
        rate = np.abs(np.diff(u)) * sample_rate_hz
        k = int(np.argmax(rate))
        if rate[k] > limits.slew_per_s * (1 + 1e-12):
            msg = (
                f"input slews at {rate[k]:.4g} per s at t = {k / sample_rate_hz:.6g} s, above the "
                f"limit {limits.slew_per_s:g} per s"
            )
            if not limits.clip:
                raise InputLimitError(
                    msg + "; lower the amplitude or frequency, or raise the limit (--slew-rate)",
                    size=float(rate[k] - limits.slew_per_s),
                    time_s=k / sample_rate_hz,
                )
            warnings.warn(msg + "; rate-limited", StickslipWarning, stacklevel=3)
            u = slew_limit(u, limits.slew_per_s / sample_rate_hz)
            clipped = True
    return u, clipped
