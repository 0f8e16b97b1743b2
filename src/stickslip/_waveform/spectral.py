"""Fourier-series machinery shared by waveforms, feedforward and periodic responses.

A band-limited signal on a window of length ``period_s`` is kept as its complex Fourier
coefficients ``c_k`` (k = 0..K) with ``y(t) = c_0 + 2 Re sum_k c_k exp(j 2 pi k t / period_s)``.
Samples and exact derivatives at any uniform sample rate come from one inverse real FFT.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.signal import czt

from .._errors import WaveformError
from .._summary import summary_repr

_MAX_GRID = 1 << 24
_CZT_BLOCK = 4096  # samples per chirp-z block off the grid


@dataclass(frozen=True)
class Spectrum:
    """Fourier coefficients of a real signal of period ``period_s`` (one-sided, k = 0..K)."""

    period_s: float
    coefficients: NDArray[np.complex128]

    @property
    def frequencies_hz(self) -> NDArray[np.float64]:
        return np.arange(self.coefficients.size) / self.period_s

    def scaled(self, factor: NDArray[Any] | complex) -> Spectrum:
        c = np.asarray(self.coefficients * factor, dtype=complex)
        c.setflags(write=False)
        return Spectrum(self.period_s, c)

    def derivative_coefficients(self, order: int) -> NDArray[np.complex128]:
        w = 2j * np.pi * self.frequencies_hz
        return self.coefficients * w**order

    def sample(
        self, sample_rate_hz: float, n_samples: int, orders: tuple[int, ...] = (0,)
    ) -> NDArray[np.float64]:
        """Values of the listed derivatives at t = n / sample_rate_hz, shape (len(orders), n)."""
        return sample_series(self, sample_rate_hz, n_samples, orders)

    def __repr__(self) -> str:
        return summary_repr(self)


def _grid(period_s: float, sample_rate_hz: float) -> tuple[int, int] | None:
    """(q, p): q samples span exactly p periods, or None when no short common grid exists."""
    ratio = sample_rate_hz * period_s
    frac = Fraction(ratio).limit_denominator(10_000)
    q, p = frac.numerator, frac.denominator
    if abs(q / p - ratio) > 1e-12 * ratio or q > _MAX_GRID:
        return None
    return q, p


def sample_series(
    spec: Spectrum, sample_rate_hz: float, n_samples: int, orders: tuple[int, ...] = (0,)
) -> NDArray[np.float64]:
    """Evaluate the series and its derivatives exactly at uniform sample times from t = 0."""
    k_max = spec.coefficients.size - 1
    out = np.empty((len(orders), n_samples))
    grid = _grid(spec.period_s, sample_rate_hz)
    # the common grid (one inverse FFT of q points) unless q is far longer than the record
    if (
        grid is not None
        and 2 * k_max * grid[1] < grid[0]
        and grid[0] <= max(4 * n_samples, 1 << 16)
    ):
        q, p = grid
        for i, m in enumerate(orders):
            x = np.zeros(q // 2 + 1, dtype=complex)
            x[np.arange(k_max + 1) * p] = spec.derivative_coefficients(m) * q
            one = np.fft.irfft(x, n=q)
            reps = -(-n_samples // q)
            out[i] = np.tile(one, reps)[:n_samples] if reps > 1 else one[:n_samples]
        return out
    if 2 * k_max / spec.period_s >= sample_rate_hz:
        raise WaveformError(
            f"the signal has content up to {k_max / spec.period_s:.10g} Hz, above the Nyquist "
            f"frequency of sample rate {sample_rate_hz:.10g} Hz; raise the sample rate above "
            f"{2 * k_max / spec.period_s:.10g} Hz"
        )
    # No short common grid: the series at t_k = k / fs is a chirp-z transform of the coefficients
    # (z = exp(i w_1 / fs)); in blocks of _CZT_BLOCK samples, each started by rotating the
    # coefficients to its first sample, so the chirp phases stay small (rounding ~1e-12).
    step = spec.period_s * sample_rate_hz  # samples per period
    j = np.arange(k_max + 1)
    w = np.exp(2j * np.pi / step)
    for i, m in enumerate(orders):
        c = spec.derivative_coefficients(m)
        for k0 in range(0, n_samples, _CZT_BLOCK):
            nb = min(_CZT_BLOCK, n_samples - k0)
            turns = np.mod(j * (k0 / step), 1.0)  # phase of harmonic j at sample k0, in turns
            x = czt(c * np.exp(2j * np.pi * turns), m=nb, w=w, a=1.0)
            out[i, k0 : k0 + nb] = 2.0 * x.real - c[0].real
    return out


def harmonic_count(period_s: float, sample_rate_hz: float) -> int:
    """Largest harmonic index strictly below the Nyquist frequency."""
    k = math.floor(sample_rate_hz * period_s / 2 - 1e-9)
    return max(k, 0)


__all__ = [
    "Spectrum",
    "harmonic_count",
    "sample_series",
]
