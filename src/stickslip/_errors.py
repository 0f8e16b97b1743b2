"""Errors with one-line messages that name the problem and the fix."""

from __future__ import annotations


class StickslipError(ValueError):
    """Bad input or an impossible request; the message says what to change.

    The CLI prints the message on one line and exits with code 2.
    """


class ModelError(StickslipError):
    """A model that is malformed, unstable, improper, or cannot be inverted as asked."""


class WaveformError(StickslipError):
    """A driving waveform that cannot be built or sampled as asked."""


class MoveRestError(StickslipError):
    """A finite move whose feedforward input does not start or end at rest within its record:
    too little rest before or after the motion, or a waveform whose smoothed content reaches
    the sample rate (then more rest does not help; more smoothing does).

    ``diagnosis`` is what was found (the message without its advice), for a caller such as the
    command line that gives its own advice.
    """

    def __init__(self, message: str, *, diagnosis: str) -> None:
        super().__init__(message)
        self.diagnosis = diagnosis


class InputLimitError(StickslipError):
    """A feedforward input that violates the amplifier range or slew-rate limit."""

    def __init__(self, message: str, *, size: float, time_s: float) -> None:
        super().__init__(message)
        self.size = size
        self.time_s = time_s


__all__ = [
    "InputLimitError",
    "ModelError",
    "StickslipError",
    "WaveformError",
]
