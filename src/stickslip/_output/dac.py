"""DAC quantization: amplifier volts -> DAC volts (through the amplifier's gain) -> integer codes.

A DAC of ``bits`` bits over ``[low_v, high_v]`` has ``2**bits`` codes, signed two's-complement
``-2**(bits-1) .. 2**(bits-1) - 1``, one count being ``(high_v - low_v) / 2**bits`` volts:

    dac_volts = center_v + code * volts_per_count,   center_v = (low_v + high_v) / 2,

so the lowest code plays ``low_v`` and the highest ``high_v - volts_per_count`` (for -10:10 V
and 16 bits: 305.18 uV a count, codes -32768..32767, -10 V..9.99969 V), the usual layout of a
bipolar converter and of 16-bit WAV samples. The amplifier multiplies by ``amplifier_gain``
(its volts per DAC volt), so the model input is ``amplifier_gain * dac_volts``. An input that
needs a code outside the range is refused (one line naming the peak, the range and the fix),
never clipped; within the range every code is the nearest one (within half a count).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._errors import InputLimitError, StickslipError
from .._model.model import ROOT_RANGE_RAD_S, ActuatorModel
from .._summary import summary_repr

__all__ = ["DAC", "Quantized", "quantize", "with_reconstruction_filter"]


@dataclass(frozen=True)
class DAC:
    """A DAC channel feeding an amplifier.

    Parameters
    ----------
    low_v, high_v
        The DAC's output range in volts (default -10:10).
    bits
        Its resolution, 2 to 32 bits (default 16).
    amplifier_gain
        Amplifier volts per DAC volt (default 15: a 10 V DAC drives +-150 V); the model's
        input unit is the amplifier's output.
    """

    low_v: float = -10.0
    high_v: float = 10.0
    bits: int = 16
    amplifier_gain: float = 15.0

    def __post_init__(self) -> None:
        if not (
            math.isfinite(self.low_v) and math.isfinite(self.high_v) and self.low_v < self.high_v
        ):
            raise StickslipError(
                f"the DAC range needs LOW < HIGH in volts (e.g. -10:10), got "
                f"{self.low_v:g}:{self.high_v:g}"
            )
        if (
            isinstance(self.bits, bool)
            or not isinstance(self.bits, int)
            or not 2 <= self.bits <= 32
        ):
            raise StickslipError(f"DAC bits must be a whole number from 2 to 32, got {self.bits!r}")
        g = self.amplifier_gain
        if not (math.isfinite(g) and g != 0):
            raise StickslipError(f"the amplifier gain must be a non-zero number, got {g!r}")

    @property
    def volts_per_count(self) -> float:
        """DAC volts of one count."""
        return (self.high_v - self.low_v) / 2.0**self.bits

    @property
    def center_v(self) -> float:
        """DAC volts of code 0."""
        return 0.5 * (self.low_v + self.high_v)

    @property
    def code_range(self) -> tuple[int, int]:
        """The lowest and highest code."""
        return -(2 ** (self.bits - 1)), 2 ** (self.bits - 1) - 1

    @property
    def input_per_count(self) -> float:
        """Model input (amplifier volts) of one count."""
        return self.volts_per_count * self.amplifier_gain

    def input_range(self) -> tuple[float, float]:
        """The model input (amplifier volts) of the lowest and the highest code."""
        lo, hi = self.code_range
        a = self.amplifier_gain * (self.center_v + lo * self.volts_per_count)
        b = self.amplifier_gain * (self.center_v + hi * self.volts_per_count)
        return (min(a, b), max(a, b))

    def played(self, codes: ArrayLike) -> NDArray[np.float64]:
        """The model input (amplifier volts) the codes play."""
        c = np.asarray(codes, dtype=float)
        return np.asarray(self.amplifier_gain * (self.center_v + c * self.volts_per_count))

    def dtype(self) -> np.dtype[np.signedinteger]:
        """The smallest signed integer type holding the codes (int8, int16 or int32)."""
        for t in (np.int8, np.int16, np.int32):
            if self.bits <= np.iinfo(t).bits:
                return np.dtype(t)
        raise AssertionError("unreachable")  # pragma: no cover - bits <= 32


@dataclass(frozen=True, eq=False)
class Quantized:
    """The codes of an input and what they play.

    Attributes
    ----------
    codes
        Integer DAC codes (``dac.dtype()``).
    played
        The model input (amplifier volts) the codes play.
    max_error
        max |played - input| (model input unit); at most half a count times the gain.
    """

    codes: NDArray[np.signedinteger]
    played: NDArray[np.float64]
    max_error: float

    def __repr__(self) -> str:
        return summary_repr(self)


def quantize(u: ArrayLike, dac: DAC) -> Quantized:
    """The nearest DAC codes of the model input ``u`` (amplifier volts).

    Parameters
    ----------
    u
        The input, in the model's input unit (amplifier volts).
    dac
        The DAC and the amplifier's gain.

    Returns
    -------
    Quantized
        Codes, the input they play and the largest rounding error.

    Raises
    ------
    InputLimitError
        When the input divided by the gain needs a code outside the DAC's range.
    """
    u = np.asarray(u, dtype=float).ravel()
    if u.size == 0 or not np.all(np.isfinite(u)):
        raise StickslipError("the input to quantize must hold finite samples")
    with np.errstate(over="ignore", invalid="ignore"):  # beyond the codes: refused below
        v = u / dac.amplifier_gain
        x = (v - dac.center_v) / dac.volts_per_count
    lo, hi = dac.code_range
    codes = np.rint(x)
    bad = ~np.isfinite(codes) | (codes < lo) | (codes > hi)
    if np.any(bad):
        k = int(np.argmax(np.where(bad, np.abs(x - 0.5 * (lo + hi)), -np.inf)))
        top = dac.center_v + hi * dac.volts_per_count
        raise InputLimitError(
            f"the input reaches {u[k]:.4g} (amplifier volts) = {v[k]:.4g} V at the DAC (gain "
            f"{dac.amplifier_gain:g}), outside the DAC's codes {dac.low_v:g}..{top:.6g} V; raise "
            "--amplifier-gain or --dac-range, or lower the amplitude",
            size=float(abs(v[k])),
            time_s=float("nan"),
        )
    c = codes.astype(dac.dtype())
    played = dac.played(c)
    return Quantized(codes=c, played=played, max_error=float(np.max(np.abs(played - u))))


def with_reconstruction_filter(
    model: ActuatorModel, cutoff_hz: float, order: int = 2, kind: str = "butterworth"
) -> ActuatorModel:
    """The actuator behind a known reconstruction low-pass (unit DC gain): the chain a DAC's
    output filter and the actuator make, to invert with the DAC's hold.

    Parameters
    ----------
    model
        The actuator model.
    cutoff_hz
        The low-pass's -3 dB frequency (Hz).
    order
        Its order, 1 to 8.
    kind
        ``"butterworth"`` or ``"bessel"`` (analog prototypes, as scipy.signal designs them).

    Returns
    -------
    ActuatorModel
        The filter's poles added to the model's, the gain scaled so that the DC gain is the
        model's (units and the s unit of ``model``).
    """
    import scipy.signal

    if not (math.isfinite(cutoff_hz) and cutoff_hz > 0):
        raise StickslipError(
            f"the filter cutoff must be a positive number of Hz, got {cutoff_hz!r}"
        )
    if isinstance(order, bool) or not isinstance(order, int) or not 1 <= order <= 8:
        raise StickslipError(f"the filter order must be a whole number from 1 to 8, got {order!r}")
    wc = 2 * math.pi * cutoff_hz
    top = ROOT_RANGE_RAD_S[1] / 2 / math.pi
    if wc > ROOT_RANGE_RAD_S[1]:
        raise StickslipError(
            f"the filter cutoff {cutoff_hz:g} Hz is above the {top:.3g} Hz a model's poles may "
            "reach; lower --dac-lowpass-hz (or leave it out for no filter)"
        )
    if kind == "butterworth":
        _, p, k = scipy.signal.butter(order, wc, analog=True, output="zpk")
    elif kind == "bessel":
        _, p, k = scipy.signal.bessel(order, wc, analog=True, output="zpk", norm="mag")
    else:
        raise StickslipError(f"unknown filter kind {kind!r}; use butterworth or bessel")
    scale = model.s_scale
    name = f"{model.name} behind a {kind} {order} {cutoff_hz:g} Hz reconstruction filter"
    return ActuatorModel(
        zeros=model.zeros,
        poles=np.concatenate([model.poles, np.asarray(p) / scale]),
        gain=model.gain * float(np.real(k)) / scale**order,
        s_unit=model.s_unit,
        input_unit=model.input_unit,
        output_unit=model.output_unit,
        name=name.strip(),
    )
