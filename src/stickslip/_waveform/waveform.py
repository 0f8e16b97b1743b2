"""Driving waveforms (desired actuator trajectories) and their smoothing (Remark 2).

A waveform is the shape of one cycle on the normalized period [0, 1], rising from 0 to 1 during
the ramp (stick phase, fraction ``duty`` of the period) and returning to 0 during the retrace
(slip phase). Shapes are kept analytically as segments (polynomial plus sinusoid), so their Fourier
coefficients are exact. Smoothing multiplies the spectrum by the magnitude of a low-pass filter
(zero phase: nothing is delayed), and samples and derivatives are evaluated from the series —
never by finite differences.
"""

from __future__ import annotations

import csv
import math
import numbers
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np
import scipy.signal
from numpy.typing import ArrayLike, NDArray

from .._budget import check_size
from .._errors import WaveformError
from .._summary import summary_repr
from .._waveform.spectral import Spectrum, harmonic_count

Direction = Literal["forward", "backward"]
FilterKind = Literal["butterworth", "bessel", "gaussian", "none"]


# ---------------------------------------------------------------------------- segments
@dataclass(frozen=True)
class Segment:
    """f(tau) = poly(tau - t0) + sum_i amp_i * sin(omega_i * (tau - t0) + phase_i) on [t0, t1]."""

    t0: float
    t1: float
    poly: tuple[float, ...]  # ascending coefficients in local time tau - t0
    sines: tuple[tuple[float, float, float], ...] = ()  # (amp, omega, phase)

    def value(self, tau: NDArray[np.float64]) -> NDArray[np.float64]:
        x = tau - self.t0
        v = np.polynomial.polynomial.polyval(x, self.poly)
        for amp, om, ph in self.sines:
            v = v + amp * np.sin(om * x + ph)
        return np.asarray(v, dtype=float)


def _phi(z: NDArray[Any]) -> NDArray[np.complex128]:
    """(exp(z) - 1) / z, accurate near 0."""
    out = np.empty_like(z)
    small = np.abs(z) < 1e-3
    zs = z[small]
    out[small] = 1 + zs / 2 + zs**2 / 6 + zs**3 / 24
    zb = z[~small]
    out[~small] = (np.exp(zb) - 1) / zb
    return out


_GL_X, _GL_W = np.polynomial.legendre.leggauss(40)


def segment_transform(seg: Segment, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
    """Exact int_{t0}^{t1} f(tau) exp(-j omega tau) dtau for each omega (rad per unit tau)."""
    omega = np.asarray(omega, dtype=float)
    length = seg.t1 - seg.t0
    out = np.zeros(omega.shape, dtype=complex)
    # Polynomial part: Gauss-Legendre for small omega*L, repeated integration by parts otherwise.
    small = np.abs(omega) * length <= 20.0
    if np.any(small):
        x = seg.t0 + 0.5 * length * (_GL_X + 1)
        w = 0.5 * length * _GL_W
        px = np.polynomial.polynomial.polyval(x - seg.t0, seg.poly)
        out[small] = np.exp(-1j * np.outer(omega[small], x)) @ (w * px)
    big = ~small
    if np.any(big):
        ob = omega[big]
        jw = 1j * ob
        e0 = np.exp(-jw * seg.t0)
        e1 = np.exp(-jw * seg.t1)
        acc = np.zeros(ob.shape, dtype=complex)
        coeffs = np.asarray(seg.poly, dtype=float)
        m = 0
        while coeffs.size and np.any(coeffs != 0):
            v0 = coeffs[0]
            v1 = np.polynomial.polynomial.polyval(length, coeffs)
            acc += (v0 * e0 - v1 * e1) / jw ** (m + 1)
            coeffs = np.polynomial.polynomial.polyder(coeffs) if coeffs.size > 1 else np.zeros(0)
            m += 1
        out[big] = acc
    # Sinusoids: sin(a x + b) = (e^{j(a x + b)} - e^{-j(a x + b)}) / 2j, x = tau - t0.
    for amp, om, ph in seg.sines:
        for sign in (1.0, -1.0):
            z = 1j * (sign * om - omega) * length
            term = np.exp(1j * sign * ph) * np.exp(-1j * omega * seg.t0) * length * _phi(z)
            out += sign * amp * term / 2j
    return out


# ---------------------------------------------------------------------------- waveforms
class Waveform(Protocol):
    """One cycle on [0, 1], from 0 up to 1 and back to 0."""

    @property
    def name(self) -> str: ...

    def segments(self) -> tuple[Segment, ...]: ...

    @property
    def decay_order(self) -> int:
        """Fourier coefficients fall as 1/k**decay_order (1: jump, 2: corner, 3: ...)."""
        ...


#: The shortest ramp, as a fraction of the period (below it the waveform's coefficients
#: lose every digit).
MIN_DUTY = 1e-6


def _check_duty(duty: float) -> None:
    if not (isinstance(duty, int | float) and math.isfinite(duty) and 0.0 < duty <= 1.0):
        raise WaveformError(f"duty (ramp fraction) must be in (0, 1], got {duty!r}")
    if duty < MIN_DUTY:
        raise WaveformError(f"duty (ramp fraction) must be at least {MIN_DUTY:g}, got {duty!r}")


def _retrace(duty: float) -> tuple[Segment, ...]:
    if duty >= 1.0:
        return ()
    return (Segment(duty, 1.0, (1.0, -1.0 / (1.0 - duty))),)


@dataclass(frozen=True)
class Sawtooth:
    """Linear ramp over ``duty`` of the period, linear retrace over the rest.

    ``duty = 1.0`` is the ideal instantaneous retrace of the paper's Fig. 1.
    """

    duty: float = 1.0
    name: str = field(default="sawtooth", init=False)

    def __post_init__(self) -> None:
        _check_duty(self.duty)

    def segments(self) -> tuple[Segment, ...]:
        return (Segment(0.0, self.duty, (0.0, 1.0 / self.duty)), *_retrace(self.duty))

    @property
    def decay_order(self) -> int:
        return 1 if self.duty >= 1.0 else 2


@dataclass(frozen=True)
class Hybrid:
    """Ramp mixing a sawtooth and a parabola, y = (1 - blend) tau/d + blend (tau/d)**2.

    ``blend = 0`` is the sawtooth, ``blend = 1`` the parabolic waveform; linear retrace.
    """

    duty: float = 1.0
    blend: float = 0.5
    name: str = field(default="hybrid", init=False)

    def __post_init__(self) -> None:
        _check_duty(self.duty)
        if not (math.isfinite(self.blend) and 0.0 <= self.blend <= 1.0):
            raise WaveformError(f"blend must be in [0, 1], got {self.blend!r}")

    def segments(self) -> tuple[Segment, ...]:
        d = self.duty
        ramp = Segment(0.0, d, (0.0, (1 - self.blend) / d, self.blend / d**2))
        return (ramp, *_retrace(d))

    @property
    def decay_order(self) -> int:
        return 1 if self.duty >= 1.0 else 2


@dataclass(frozen=True)
class Parabolic:
    """Constant-acceleration ramp y = (tau/d)**2 (the mass is pushed with constant force)."""

    duty: float = 1.0
    name: str = field(default="parabolic", init=False)

    def __post_init__(self) -> None:
        _check_duty(self.duty)

    def segments(self) -> tuple[Segment, ...]:
        d = self.duty
        return (Segment(0.0, d, (0.0, 0.0, 1.0 / d**2)), *_retrace(d))

    @property
    def decay_order(self) -> int:
        return 1 if self.duty >= 1.0 else 2


@dataclass(frozen=True)
class Cycloidal:
    """Cycloidal ramp y = x - sin(2 pi x)/(2 pi), x = tau/d: zero velocity and acceleration at
    both ends of the ramp; linear retrace."""

    duty: float = 1.0
    name: str = field(default="cycloidal", init=False)

    def __post_init__(self) -> None:
        _check_duty(self.duty)

    def segments(self) -> tuple[Segment, ...]:
        d = self.duty
        om = 2 * np.pi / d
        ramp = Segment(0.0, d, (0.0, 1.0 / d), ((-1.0 / (2 * np.pi), om, 0.0),))
        return (ramp, *_retrace(d))

    @property
    def decay_order(self) -> int:
        return 1 if self.duty >= 1.0 else 2


@dataclass(frozen=True, eq=False)
class Samples:
    """A user-given cycle: evenly spaced samples over one period, linearly interpolated.

    The samples are normalized so that their minimum maps to 0 and maximum to 1; the amplitude
    of the trajectory scales them. The first sample is at tau = 0; the last sample is followed by
    the first one of the next cycle.
    """

    values: NDArray[np.float64]
    name: str = field(default="samples", init=False)

    def __post_init__(self) -> None:
        v = np.asarray(self.values, dtype=float).ravel()
        if v.size < 4:
            raise WaveformError(f"a sampled waveform needs at least 4 samples, got {v.size}")
        if not np.all(np.isfinite(v)):
            raise WaveformError("the sampled waveform has non-finite values; remove NaN/inf rows")
        span = v.max() - v.min()
        if span <= 0:
            raise WaveformError("the sampled waveform is constant; it must move")
        v = (v - v.min()) / span
        v.setflags(write=False)
        object.__setattr__(self, "values", v)

    @classmethod
    def from_csv(cls, path: str | os.PathLike[str], column: str | None = None) -> Samples:
        """Read one period of positions from a CSV, with or without a header row.

        The column is ``column`` if given, else ``position``, ``desired`` or the last column. A
        first row of numbers is data (a file without a header: its last column is used).
        """
        p = Path(path)
        if not p.is_file():
            raise WaveformError(f"waveform file {p} not found; give a CSV with a header row")
        try:
            with p.open(newline="", encoding="utf-8") as fh:
                lines = [
                    (k, r)
                    for k, r in enumerate(csv.reader(fh), start=1)
                    if any(x.strip() for x in r)
                ]
        except UnicodeDecodeError:
            raise WaveformError(
                f"waveform file {p} is not UTF-8 text; give a CSV of positions"
            ) from None
        if not lines:
            raise WaveformError(f"waveform file {p} is empty; give a CSV of positions")
        if _all_numbers(lines[0][1]):  # no header row: every row is data
            if column is not None:
                raise WaveformError(
                    f"waveform file {p} has no header row, so it has no column {column!r}"
                )
            header = [f"column {i + 1}" for i in range(len(lines[0][1]))]
            data = lines
        else:
            header = [h.strip() for h in lines[0][1]]
            data = lines[1:]
        if not data:
            raise WaveformError(f"waveform file {p} has no data rows after the header")
        if column is None:
            column = next((c for c in ("position", "desired") if c in header), header[-1])
        if column not in header:
            raise WaveformError(f"waveform file {p} has no column {column!r}; columns: {header}")
        i = header.index(column)
        vals = []
        for lineno, row in data:
            try:
                vals.append(float(row[i]))
            except (ValueError, IndexError):
                raise WaveformError(
                    f"waveform file {p}, line {lineno}: {column} is not a number"
                ) from None
        return cls(np.array(vals))

    def segments(self) -> tuple[Segment, ...]:
        v = self.values
        n = v.size
        nxt = np.roll(v, -1)
        return tuple(
            Segment(i / n, (i + 1) / n, (float(v[i]), float((nxt[i] - v[i]) * n))) for i in range(n)
        )

    def values_at(self, tau: ArrayLike) -> NDArray[np.float64]:
        """The linear interpolant at normalized times tau (wrapped into [0, 1))."""
        v = self.values
        x = np.mod(np.asarray(tau, dtype=float), 1.0) * v.size
        return np.asarray(np.interp(x, np.arange(v.size + 1), np.append(v, v[0])))

    def transform(self, nu: ArrayLike) -> NDArray[np.complex128]:
        """Exact transform of one cycle (as :func:`cycle_transform`) in O(n log n).

        The interpolant is a sum of hat functions: interior ones transform to
        ``e^{-j w i/n} sinc^2(nu/n) / n`` and the two half hats at the ends in closed form, so
        the transform is a discrete Fourier sum of the samples: an FFT for whole harmonics, a
        chirp-z transform for any other evenly spaced ``nu``, and a direct sum otherwise.
        """
        nu = np.asarray(nu, dtype=float)
        flat = nu.ravel()
        v = self.values
        n = v.size
        h = 1.0 / n
        omega = 2 * np.pi * flat
        s = _sample_sum(v, flat)  # sum_{i<n} v_i e^{-j w i/n}
        hat = h * np.sinc(flat * h) ** 2
        half = _half_hat(omega, h)  # int_0^h (1 - t/h) e^{-j w t} dt
        half_neg = _half_hat(-omega, h)
        # the full hat at i = 0 is replaced by its right half and a right-end half at tau = 1
        out = (s - v[0]) * hat + v[0] * (half + np.exp(-1j * omega) * half_neg)
        return np.asarray(out.reshape(nu.shape))

    @property
    def decay_order(self) -> int:
        return 2

    def __repr__(self) -> str:
        return summary_repr(self)


def _all_numbers(row: list[str]) -> bool:
    try:
        [float(x) for x in row]
    except ValueError:
        return False
    return True


def _half_hat(omega: NDArray[np.float64], h: float) -> NDArray[np.complex128]:
    """int_0^h (1 - t/h) exp(-j omega t) dt = h (z - 1 + e^-z) / z^2 with z = j omega h."""
    z = 1j * omega * h
    out = np.empty(z.shape, dtype=complex)
    small = np.abs(z) < 1e-2
    zs = z[small]
    out[small] = h * (0.5 - zs / 6 + zs**2 / 24 - zs**3 / 120 + zs**4 / 720)
    zb = z[~small]
    out[~small] = h * (zb - 1 + np.exp(-zb)) / zb**2
    return out


def _sample_sum(v: NDArray[np.float64], nu: NDArray[np.float64]) -> NDArray[np.complex128]:
    """sum_i v_i exp(-j 2 pi nu i / n) at each nu: FFT, chirp-z or a direct sum."""
    n = v.size
    if nu.size == 0:
        return np.zeros(0, dtype=complex)
    whole = np.round(nu)
    if np.all(np.abs(nu - whole) <= 1e-12 * np.maximum(1.0, np.abs(nu))):
        return np.asarray(np.fft.fft(v)[np.mod(whole.astype(np.int64), n)])
    if nu.size > 2:
        step = (nu[-1] - nu[0]) / (nu.size - 1)
        if step != 0 and np.allclose(np.diff(nu), step, rtol=1e-9, atol=0):
            w = np.exp(-2j * np.pi * step / n)
            a = np.exp(2j * np.pi * nu[0] / n)
            return np.asarray(scipy.signal.czt(v, nu.size, w, a))
    out = np.empty(nu.size, dtype=complex)
    i = np.arange(n)
    for start in range(0, nu.size, 256):
        chunk = nu[start : start + 256]
        out[start : start + 256] = np.exp(-2j * np.pi * np.outer(chunk, i) / n) @ v
    return out


WAVEFORMS: dict[str, type] = {
    "sawtooth": Sawtooth,
    "parabolic": Parabolic,
    "cycloidal": Cycloidal,
    "hybrid": Hybrid,
}


def cycle_transform(waveform: Waveform, nu: NDArray[np.float64]) -> NDArray[np.complex128]:
    """int_0^1 w(tau) exp(-j 2 pi nu tau) dtau at normalized frequencies nu (cycles per period)."""
    fast = getattr(waveform, "transform", None)
    if fast is not None:
        return np.asarray(fast(nu))
    omega = 2 * np.pi * np.asarray(nu, dtype=float)
    out = np.zeros(omega.shape, dtype=complex)
    for seg in waveform.segments():
        out += segment_transform(seg, omega)
    return out


def cycle_values(waveform: Waveform, tau: ArrayLike) -> NDArray[np.float64]:
    """The unsmoothed shape at normalized times tau (wrapped into [0, 1))."""
    fast = getattr(waveform, "values_at", None)
    if fast is not None:
        return np.asarray(fast(tau))
    x: NDArray[np.float64] = np.mod(np.asarray(tau, dtype=float), 1.0)
    out = np.zeros(x.shape)
    for seg in waveform.segments():
        inside = (x >= seg.t0) & (x < seg.t1)
        out[inside] = seg.value(x[inside])
    return out


# ---------------------------------------------------------------------------- smoothing
@dataclass(frozen=True)
class Smoothing:
    """Zero-phase low-pass smoothing (Remark 2): the spectrum is multiplied by |H(f)|.

    ``kind``: ``"butterworth"`` or ``"bessel"`` (analog prototypes of ``order``, -3 dB at
    ``cutoff_hz``), ``"gaussian"`` (|H| = exp(-ln2/2 (f/fc)^2)), or ``"none"``.
    """

    cutoff_hz: float = 500.0
    kind: FilterKind = "butterworth"
    order: int = 4

    def __post_init__(self) -> None:
        if self.kind not in ("butterworth", "bessel", "gaussian", "none"):
            raise WaveformError(
                f"unknown smoothing filter {self.kind!r}; use butterworth, bessel, gaussian or none"
            )
        if self.kind != "none" and not (math.isfinite(self.cutoff_hz) and self.cutoff_hz > 0):
            raise WaveformError(f"cutoff must be a positive number of Hz, got {self.cutoff_hz!r}")
        if self.kind in ("butterworth", "bessel") and not (
            isinstance(self.order, int) and 1 <= self.order <= 12
        ):
            raise WaveformError(f"filter order must be an integer from 1 to 12, got {self.order!r}")

    def magnitude(self, frequency_hz: ArrayLike) -> NDArray[np.float64]:
        f = np.abs(np.asarray(frequency_hz, dtype=float))
        if self.kind == "none":
            return np.ones_like(f)
        x = f / self.cutoff_hz
        if self.kind == "butterworth":
            return np.asarray(1.0 / np.sqrt(1.0 + x ** (2 * self.order)))
        if self.kind == "gaussian":
            return np.asarray(np.exp(-0.5 * math.log(2.0) * x**2))
        b, a = scipy.signal.bessel(self.order, 2 * np.pi * self.cutoff_hz, analog=True, norm="mag")
        _, h = scipy.signal.freqs(b, a, worN=2 * np.pi * f)
        return np.asarray(np.abs(h))

    @property
    def decay_order(self) -> float:
        """|H| falls as f**-decay_order (inf for the Gaussian, 0 without smoothing)."""
        return {"none": 0.0, "gaussian": math.inf}.get(self.kind, float(self.order))

    def tail_s(self) -> float:
        """How long the zero-phase impulse response takes to fall below 1e-12 of its peak."""
        if self.kind == "none":
            return 0.0
        if self.kind == "gaussian":
            return math.sqrt(27.7 * 0.5 * math.log(2.0)) / (math.pi * self.cutoff_hz) * 1.5
        if self.kind == "butterworth":
            _z, p, _ = scipy.signal.butter(self.order, 1.0, analog=True, output="zpk")
        else:
            _z, p, _ = scipy.signal.bessel(self.order, 1.0, analog=True, norm="mag", output="zpk")
        rate = float(np.min(np.abs(np.real(p)))) * 2 * np.pi * self.cutoff_hz
        return 27.7 / rate


# ---------------------------------------------------------------------------- trajectories
@dataclass(frozen=True, eq=False)
class Trajectory:
    """A desired trajectory sampled at a uniform rate, with exact derivatives.

    ``derivatives[m]`` is the m-th time derivative (output_unit / s**m) at ``t_s``.
    ``spectrum`` is the exact band-limited Fourier series the samples come from; for a
    ``periodic`` trajectory its period is the waveform's, for a finite move it spans the whole
    record (which starts and ends at rest).
    """

    t_s: NDArray[np.float64]
    derivatives: NDArray[np.float64]
    sample_rate_hz: float
    spectrum: Spectrum
    periodic: bool
    unit: str
    frequency_hz: float
    amplitude: float
    cycles: int
    waveform: str
    settings: dict[str, Any]

    @property
    def y(self) -> NDArray[np.float64]:
        return self.derivatives[0]

    @property
    def n_samples(self) -> int:
        return int(self.t_s.size)

    @property
    def max_order(self) -> int:
        return int(self.derivatives.shape[0] - 1)

    @property
    def period_s(self) -> float:
        return 1.0 / self.frequency_hz

    def derivative(self, order: int) -> NDArray[np.float64]:
        if order > self.max_order:
            raise WaveformError(
                f"the trajectory holds derivatives up to order {self.max_order}, not {order}; "
                f"build it with derivatives={order}"
            )
        return self.derivatives[order]

    def range(self) -> float:
        """Peak-to-peak of the sampled trajectory (output units)."""
        return float(np.ptp(self.y))

    def __repr__(self) -> str:
        shown = ["waveform", "frequency_hz", "amplitude", "unit", "cycles", "periodic"]
        return summary_repr(self, [*shown, "sample_rate_hz", "t_s", "derivatives"])


#: The largest amplitude of a trajectory (output unit; 1e12 um is 1000 km): above it the
#: derivatives of a sharp waveform leave the floating-point range.
MAX_AMPLITUDE = 1e12


def _validate_common(
    frequency_hz: float, amplitude: float, sample_rate_hz: float, cycles: int, direction: str
) -> None:
    for name, v in (
        ("frequency_hz", frequency_hz),
        ("amplitude", amplitude),
        ("sample_rate_hz", sample_rate_hz),
    ):
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v) or v <= 0:
            raise WaveformError(f"{name} must be a positive finite number, got {v!r}")
    if amplitude > MAX_AMPLITUDE:
        raise WaveformError(
            f"amplitude {amplitude:g} is more than {MAX_AMPLITUDE:g} (in the output unit): its "
            "derivatives overflow; lower the amplitude (--amplitude)"
        )
    if isinstance(cycles, bool) or not isinstance(cycles, numbers.Integral) or cycles < 1:
        raise WaveformError(f"cycles must be a positive integer, got {cycles!r}")
    if direction not in ("forward", "backward"):
        raise WaveformError(f"direction must be 'forward' or 'backward', got {direction!r}")


def _check_smoothness(waveform: Waveform, smoothing: Smoothing, derivatives: int) -> None:
    # sum_k k**m * k**-(decay + filter) converges iff decay + filter - m > 1
    total = waveform.decay_order + smoothing.decay_order
    if total - derivatives <= 1:
        need = math.floor(derivatives + 1 - waveform.decay_order) + 1
        raise WaveformError(
            f"a {waveform.name} with duty {getattr(waveform, 'duty', '-')} smoothed by "
            f"{smoothing.kind} (order {smoothing.order}) has an unbounded derivative of order "
            f"{derivatives}; use a filter of order >= {need} or the gaussian filter"
        )


_MAX_HARMONICS = 200_000  # harmonics searched by required_sample_rate_hz


def required_sample_rate_hz(
    waveform: Waveform, frequency_hz: float, smoothing: Smoothing, tolerance: float = 1e-6
) -> float:
    """Smallest sample rate that keeps every smoothed harmonic above ``tolerance`` (relative).

    Also at least 2.5 times the smoothing cutoff and 20 samples per period.
    """
    if not math.isfinite(20 * frequency_hz):
        return math.inf
    # Cap the search with the bound |c_k| <= V / (2 pi k), V the total variation of the cycle:
    # harmonics 1..k up to the first k where that bound falls below the tolerance (of at most
    # _MAX_HARMONICS), found in chunks that grow geometrically, so that the cost follows k
    tau = np.linspace(0.0, 1.0, 4097)
    variation = float(np.sum(np.abs(np.diff(cycle_values(waveform, tau))))) + 2.0
    start, size = 1, 256
    k = np.arange(1, _MAX_HARMONICS + 1)
    while start <= _MAX_HARMONICS:
        chunk = np.arange(start, min(start + size, _MAX_HARMONICS + 1))
        bound = variation / (2 * np.pi * chunk) * smoothing.magnitude(chunk * frequency_hz)
        below = np.nonzero(bound < tolerance)[0]
        if below.size:
            k = np.arange(1, int(chunk[below[0]]) + 1)
            break
        start, size = start + size, 4 * size
    mag = np.abs(cycle_transform(waveform, k.astype(float))) * smoothing.magnitude(k * frequency_hz)
    above = np.nonzero(mag > tolerance)[0]
    f_top = (k[above[-1]] + 1) * frequency_hz if above.size else frequency_hz
    floor = 20 * frequency_hz
    if smoothing.kind != "none":
        floor = max(floor, 2.5 * smoothing.cutoff_hz)
    if above.size and above[-1] == _MAX_HARMONICS - 1:
        raise WaveformError(
            f"the {waveform.name} is not smooth enough to sample: it has content beyond "
            f"{k[-1] * frequency_hz:.3g} Hz; choose a smoothing filter (e.g. butterworth 500 Hz)"
        )
    return float(max(2 * f_top, floor))


def _sample_rate_check(
    waveform: Waveform, frequency_hz: float, smoothing: Smoothing, sample_rate_hz: float
) -> None:
    need = required_sample_rate_hz(waveform, frequency_hz, smoothing)
    if not math.isfinite(need):
        if smoothing.kind != "none" and not math.isfinite(2.5 * smoothing.cutoff_hz):
            raise WaveformError(
                f"a {smoothing.cutoff_hz:g} Hz smoothing cutoff needs an unbounded sample rate; "
                "lower the cutoff (--cutoff-hz)"
            )
        raise WaveformError(
            f"a {frequency_hz:g} Hz {waveform.name} cannot be sampled at any finite rate; "
            "lower the frequency (--frequency-hz)"
        )
    if sample_rate_hz < need:
        why = (
            f"the {smoothing.cutoff_hz:g} Hz smoothing cutoff"
            if smoothing.kind != "none"
            else "the waveform"
        )
        # shown to 10 digits: a rate just below a round number (99999.9) is not shown as it
        advice = math.ceil(need / 1000) * 1000
        raise WaveformError(
            f"sample rate {sample_rate_hz:.10g} Hz is too low for a {frequency_hz:g} Hz "
            f"{waveform.name} with {why}; raise the sample rate to at least {advice:.10g} Hz "
            "(--sample-rate-hz; sample_rate_hz in a device file's [drive])"
        )


def _check_record_size(
    frequency_hz: float, sample_rate_hz: float, cycles: int, derivatives: int, extra_s: float = 0.0
) -> None:
    """Refuse a record that would not fit in the memory budget (before any work)."""
    n = (cycles / frequency_hz + extra_s) * sample_rate_hz
    # the samples and their derivatives, and about six arrays of that length downstream (time,
    # input, simulated response, ...)
    check_size(
        n,
        8.0 * (derivatives + 7),
        what="this trajectory needs",
        fix="lower the sample rate or the number of cycles, or raise the frequency "
        "(--sample-rate-hz, --cycles, --frequency-hz)",
    )


def periodic_trajectory(
    waveform: Waveform,
    *,
    frequency_hz: float,
    amplitude: float,
    sample_rate_hz: float,
    cycles: int = 10,
    direction: Direction = "forward",
    smoothing: Smoothing | None = None,
    derivatives: int = 3,
    unit: str = "um",
) -> Trajectory:
    """``cycles`` periods of the periodic (steady-state) trajectory, sampled from t = 0.

    ``derivatives`` is the highest derivative returned (and checked bounded); inversion of a
    model of relative degree r needs r, Remark 2 asks for r + 1.

    Parameters
    ----------
    waveform
        One cycle's shape: :class:`Sawtooth`, :class:`Parabolic`, :class:`Cycloidal`,
        :class:`Hybrid` or :class:`Samples`.
    frequency_hz
        The driving frequency (Hz).
    amplitude
        The waveform's amplitude before smoothing (output unit, ``unit``).
    sample_rate_hz
        The sample rate (Hz); it must resolve the smoothing (:func:`required_sample_rate_hz`).
    cycles
        How many periods are sampled.
    direction
        ``"forward"``, or ``"backward"`` for the negated waveform (the motor runs backwards).
    smoothing
        The zero-phase smoothing of Remark 2 (default :class:`Smoothing`: 500 Hz Butterworth
        magnitude of order 4).
    derivatives
        The highest derivative returned.
    unit
        The output unit.

    Returns
    -------
    Trajectory
        Positions and derivatives at ``t = k / sample_rate_hz`` from the exact Fourier series
        (``trajectory.spectrum``), never from finite differences.

    Examples
    --------
    >>> import stickslip as ss
    >>> traj = ss.periodic_trajectory(
    ...     ss.Sawtooth(duty=0.8), frequency_hz=200.0, amplitude=50.0,
    ...     sample_rate_hz=100_000.0, cycles=4,
    ... )
    >>> traj.n_samples, traj.period_s
    (2000, 0.005)
    >>> traj.derivatives.shape  # y and its first three derivatives
    (4, 2000)
    """
    smoothing = Smoothing() if smoothing is None else smoothing
    _validate_common(frequency_hz, amplitude, sample_rate_hz, cycles, direction)
    _check_record_size(frequency_hz, sample_rate_hz, cycles, derivatives)
    _check_smoothness(waveform, smoothing, derivatives)
    _sample_rate_check(waveform, frequency_hz, smoothing, sample_rate_hz)
    period = 1.0 / frequency_hz
    k_max = harmonic_count(period, sample_rate_hz)
    k = np.arange(k_max + 1, dtype=float)
    sign = 1.0 if direction == "forward" else -1.0
    coeffs = sign * amplitude * cycle_transform(waveform, k) * smoothing.magnitude(k / period)
    coeffs.setflags(write=False)
    spec = Spectrum(period, coeffs)
    n = round(cycles * period * sample_rate_hz)
    samples = spec.sample(sample_rate_hz, n, tuple(range(derivatives + 1)))
    return _make(
        spec,
        samples,
        sample_rate_hz,
        True,
        unit,
        frequency_hz,
        amplitude,
        cycles,
        waveform,
        smoothing,
        direction,
        pre_roll_s=0.0,
    )


def finite_move(
    waveform: Waveform,
    *,
    frequency_hz: float,
    amplitude: float,
    sample_rate_hz: float,
    cycles: int = 10,
    direction: Direction = "forward",
    smoothing: Smoothing | None = None,
    derivatives: int = 3,
    settle_s: float = 0.0,
    unit: str = "um",
) -> Trajectory:
    """``cycles`` cycles that start and end at rest: the smoothed pulse train of the cycles.

    The smoothing makes the start and stop smooth (no jump in position or its derivatives); the
    record begins a pre-roll before the first cycle (``settings['pre_roll_s']``) and ends after a
    post-roll plus ``settle_s`` of rest, so the trajectory and its derivatives are zero at both
    ends to about 1e-12 of the amplitude.

    The parameters are those of :func:`periodic_trajectory`, and ``settle_s``, the rest kept
    after the motion (s). Returns a :class:`Trajectory` (``periodic`` False).

    Examples
    --------
    >>> import stickslip as ss
    >>> move = ss.finite_move(
    ...     ss.Sawtooth(duty=0.8), frequency_hz=200.0, amplitude=50.0,
    ...     sample_rate_hz=100_000.0, cycles=4,
    ... )
    >>> bool(abs(move.y[0]) < 1e-9 and abs(move.y[-1]) < 1e-9), move.periodic
    (True, False)
    """
    smoothing = Smoothing() if smoothing is None else smoothing
    _validate_common(frequency_hz, amplitude, sample_rate_hz, cycles, direction)
    _check_smoothness(waveform, smoothing, derivatives)
    if not (math.isfinite(settle_s) and settle_s >= 0):
        raise WaveformError(f"settle_s must be a non-negative number of seconds, got {settle_s!r}")
    _check_record_size(
        frequency_hz, sample_rate_hz, cycles, derivatives, settle_s + 2 * smoothing.tail_s()
    )
    _sample_rate_check(waveform, frequency_hz, smoothing, sample_rate_hz)
    period = 1.0 / frequency_hz
    pre = math.ceil(smoothing.tail_s() * sample_rate_hz) / sample_rate_hz  # whole samples
    n = math.ceil((cycles * period + 2 * pre + settle_s) * sample_rate_hz)
    window = n / sample_rate_hz
    k_max = harmonic_count(window, sample_rate_hz)
    f = np.arange(k_max + 1) / window
    nu = f * period  # cycles per waveform period
    one = cycle_transform(waveform, nu) * period  # transform of one cycle (in s)
    shifts = np.exp(-2j * np.pi * f * pre)
    z = np.exp(-2j * np.pi * f * period)
    # sum_{i<cycles} z**i, stable also where z == 1
    with np.errstate(invalid="ignore", divide="ignore"):
        geo = np.where(np.abs(1 - z) < 1e-12, cycles, (1 - z**cycles) / (1 - z))
    sign = 1.0 if direction == "forward" else -1.0
    coeffs = sign * amplitude * one * shifts * geo * smoothing.magnitude(f) / window
    coeffs.setflags(write=False)
    spec = Spectrum(window, coeffs)
    samples = spec.sample(sample_rate_hz, n, tuple(range(derivatives + 1)))
    return _make(
        spec,
        samples,
        sample_rate_hz,
        False,
        unit,
        frequency_hz,
        amplitude,
        cycles,
        waveform,
        smoothing,
        direction,
        pre_roll_s=pre,
    )


def _make(
    spec: Spectrum,
    samples: NDArray[np.float64],
    fs: float,
    periodic: bool,
    unit: str,
    frequency_hz: float,
    amplitude: float,
    cycles: int,
    waveform: Waveform,
    smoothing: Smoothing,
    direction: str,
    pre_roll_s: float,
) -> Trajectory:
    samples.setflags(write=False)
    t = np.arange(samples.shape[1]) / fs
    t.setflags(write=False)
    settings = {
        "waveform": waveform.name,
        "duty": getattr(waveform, "duty", None),
        "frequency_hz": frequency_hz,
        "amplitude": amplitude,
        "cycles": cycles,
        "direction": direction,
        "sample_rate_hz": fs,
        "smoothing": {
            "kind": smoothing.kind,
            "cutoff_hz": smoothing.cutoff_hz,
            "order": smoothing.order,
        },
        "periodic": periodic,
        "pre_roll_s": pre_roll_s,
    }
    return Trajectory(
        t_s=t,
        derivatives=samples,
        sample_rate_hz=fs,
        spectrum=spec,
        periodic=periodic,
        unit=unit,
        frequency_hz=frequency_hz,
        amplitude=amplitude,
        cycles=cycles,
        waveform=waveform.name,
        settings=settings,
    )


__all__ = [
    "WAVEFORMS",
    "Cycloidal",
    "Direction",
    "FilterKind",
    "Hybrid",
    "Parabolic",
    "Samples",
    "Sawtooth",
    "Segment",
    "Smoothing",
    "Trajectory",
    "Waveform",
    "cycle_transform",
    "cycle_values",
    "finite_move",
    "periodic_trajectory",
    "required_sample_rate_hz",
    "segment_transform",
]
