"""Excitation signals for identifying an actuator on an analyzer or a DAQ (the paper's Fig. 3).

Three kinds, all sampled at ``sample_rate_hz`` and scaled to an amplifier range:

- :func:`chirp`: a linear or logarithmic sweep from ``f_lo_hz`` to ``f_hi_hz``
  (:func:`scipy.signal.chirp`), optionally faded in and out.
- :func:`multisine`: a periodic sum of sines on the lines ``k / period_s`` inside the band (all
  of them, or about ``n_lines`` log-spaced ones), with Schroeder phases improved by clipping
  iterations to a low crest factor (peak / rms); one period holds an integer number of samples,
  so a rectangular window over whole periods sees no leakage.
- :func:`band_limited_noise`: seeded white Gaussian noise through a zero-phase Butterworth band
  pass (:func:`scipy.signal.sosfiltfilt`), optionally faded in and out.

Scaling to the amplifier range ``(low, high)`` (input unit, e.g. ``(-150, 150)`` V or ``(0, 150)``
V for a unipolar piezo amplifier) with ``margin`` kept free at both ends: by default the signal's
minimum lands exactly on ``low + margin`` and its maximum exactly on ``high - margin`` (the
signal's zero, where fades start and end, is then ``settings["offset"]``); with ``amplitude`` the
signal is ``offset + amplitude * s / max|s|`` around the middle of the range (or ``offset``), and
it must fit inside the range.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import scipy.signal
from numpy.typing import NDArray

from .._budget import check_size
from .._errors import StickslipError
from .._feedforward.core import StickslipWarning
from .._io import atomic_write_text, write_files_atomically
from .._summary import summary_repr

__all__ = [
    "Excitation",
    "ExcitationInfo",
    "band_limited_noise",
    "chirp",
    "crest_factor_of",
    "excitation_csv",
    "excitation_sidecar",
    "find_excitation_sidecar",
    "multisine",
    "read_excitation_sidecar",
    "schroeder_phases",
    "write_excitation",
    "write_excitation_csv",
]

ExcitationKind = Literal["chirp-linear", "chirp-log", "multisine", "noise"]
KINDS: tuple[str, ...] = ("chirp-linear", "chirp-log", "multisine", "noise")
ChirpMethod = Literal["linear", "logarithmic"]
LineSpacing = Literal["linear", "log"]

#: Fewest samples an excitation may have.
MIN_SAMPLES = 16


@dataclass(frozen=True, eq=False)
class Excitation:
    """An excitation signal ``u`` (input unit) at the times ``t_s`` (s, from 0).

    ``crest_factor`` is max|u - mean(u)| / std(u) of the samples as written; ``band_hz`` is the
    excited band (f_lo, f_hi). ``settings`` (JSON-able) holds what was asked and what was
    achieved: the scaling (``input_range``, ``margin``, ``offset``, ``scale``), and per kind
    e.g. ``lines_hz`` and ``period_samples`` for a multisine.
    """

    t_s: NDArray[np.float64]
    u: NDArray[np.float64]
    sample_rate_hz: float
    kind: ExcitationKind
    settings: dict[str, Any] = field(default_factory=dict)
    crest_factor: float = float("nan")
    band_hz: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("t_s", "u"):
            a = np.array(getattr(self, name), dtype=float)
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        if self.t_s.shape != self.u.shape or self.u.ndim != 1:
            raise StickslipError("an excitation needs 1-D t_s and u of the same length")
        object.__setattr__(self, "settings", dict(self.settings))

    @property
    def duration_s(self) -> float:
        return self.u.size / self.sample_rate_hz

    def __len__(self) -> int:
        return int(self.u.size)

    def __repr__(self) -> str:
        return summary_repr(self)


# ---------------------------------------------------------------------------- checks
def _positive(name: str, value: float, hint: str) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise StickslipError(f"{name} must be a positive number, got {value!r}; {hint}")
    return v


def _check_band(
    f_lo_hz: float, f_hi_hz: float, sample_rate_hz: float, *, allow_zero: bool
) -> tuple[float, float, float]:
    fs = _positive("sample_rate_hz", sample_rate_hz, "give the DAQ/analyzer output rate in Hz")
    lo, hi = float(f_lo_hz), float(f_hi_hz)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise StickslipError(f"band must be finite, got f_lo={f_lo_hz!r}, f_hi={f_hi_hz!r} Hz")
    if lo < 0 or (lo == 0 and not allow_zero):
        need = ">= 0" if allow_zero else "> 0"
        raise StickslipError(f"f_lo must be {need} Hz for this excitation, got {lo:g} Hz")
    if not lo < hi:
        raise StickslipError(
            f"f_lo ({lo:g} Hz) must be below f_hi ({hi:g} Hz); swap them or widen the band"
        )
    if hi >= fs / 2:
        raise StickslipError(
            f"f_hi = {hi:g} Hz is not below the Nyquist frequency {fs / 2:g} Hz of "
            f"sample_rate_hz = {fs:g}; raise the sample rate above {2 * hi:g} Hz or lower f_hi"
        )
    return lo, hi, fs


def _n_samples(duration_s: float, fs: float, name: str = "duration_s") -> int:
    d = _positive(name, duration_s, "give the length of the signal in s")
    _check_excitation_size(d * fs, "lower --duration-s or --sample-rate-hz")
    n = round(d * fs)
    if n < MIN_SAMPLES:
        raise StickslipError(
            f"{name} = {d:g} s gives only {n} samples at {fs:g} Hz; make it at least "
            f"{MIN_SAMPLES / fs:g} s"
        )
    return int(n)


def _check_excitation_size(n: float, fix: str) -> None:
    # the signal, its time, the filter's work arrays and the CSV text (about 40 bytes a row)
    check_size(n, 8.0 * 12, what="this excitation needs", fix=fix)


def _check_range(input_range: tuple[float, float], margin: float) -> tuple[float, float]:
    try:
        low, high = (float(v) for v in input_range)
    except (TypeError, ValueError):
        raise StickslipError(
            f"input_range must be (low, high) in the input unit, got {input_range!r}"
        ) from None
    m = float(margin)
    if not (math.isfinite(m) and m >= 0):
        raise StickslipError(f"margin must be >= 0 (input unit), got {margin!r}")
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise StickslipError(
            f"amplifier range [{low:g}, {high:g}] is empty; give input_range with low < high"
        )
    if not low + m < high - m:
        raise StickslipError(
            f"margin {m:g} leaves nothing of the amplifier range [{low:g}, {high:g}]; "
            f"use a margin below {(high - low) / 2:g}"
        )
    return low + m, high - m


def _fade(x: NDArray[np.float64], fade_s: float, fs: float) -> NDArray[np.float64]:
    f = float(fade_s)
    if not (math.isfinite(f) and f >= 0):
        raise StickslipError(f"fade_s must be >= 0 s, got {fade_s!r}")
    if 2 * f * fs > x.size:
        raise StickslipError(
            f"fade_s = {f:g} s in and out is longer than the signal ({x.size / fs:g} s); "
            "shorten the fade or lengthen the signal"
        )
    m = round(f * fs)
    if m == 0:
        return x
    w = np.ones(x.size)
    ramp = 0.5 - 0.5 * np.cos(np.pi * np.arange(m) / m)  # raised cosine, 0 at the ends
    w[:m] = ramp
    w[x.size - m :] = ramp[::-1]
    return x * w


def _scale(
    s: NDArray[np.float64],
    input_range: tuple[float, float],
    margin: float,
    amplitude: float | None,
    offset: float | None,
) -> tuple[NDArray[np.float64], dict[str, Any]]:
    """Map the shape ``s`` (zero = rest) into the amplifier range; see the module docstring."""
    lo, hi = _check_range(input_range, margin)
    smin, smax = float(np.min(s)), float(np.max(s))
    if not smax > smin:
        raise StickslipError("the excitation is constant; widen the band or lengthen it")
    if amplitude is None:
        if offset is not None:
            raise StickslipError(
                "offset needs an amplitude; give both, or neither to fill the range"
            )
        scale = (hi - lo) / (smax - smin)
        off = lo - scale * smin
        u = off + scale * s
        # pin the extremes exactly (rounding in off + scale * s may miss them by an ulp)
        u[int(np.argmin(s))] = lo
        u[int(np.argmax(s))] = hi
        u = np.clip(u, lo, hi)
    else:
        a = _positive("amplitude", amplitude, "give the peak deviation from the offset")
        off = (lo + hi) / 2 if offset is None else float(offset)
        if not math.isfinite(off):
            raise StickslipError(f"offset must be finite, got {offset!r}")
        if off - a < lo - 1e-12 * a or off + a > hi + 1e-12 * a:
            room = max(0.0, min(off - lo, hi - off))
            raise StickslipError(
                f"offset {off:g} +- amplitude {a:g} leaves the usable range [{lo:g}, {hi:g}]; "
                f"use an amplitude of at most {room:g} or move the offset"
            )
        peak = max(abs(smin), abs(smax))
        scale = a / peak
        u = np.clip(off + scale * s, lo, hi)
    info = {
        "input_range": [float(input_range[0]), float(input_range[1])],
        "margin": float(margin),
        "offset": float(off),
        "scale": float(scale),
        "amplitude": None if amplitude is None else float(amplitude),
    }
    return u, info


def crest_factor_of(x: NDArray[np.float64]) -> float:
    """max|x - mean(x)| / std(x) (1 for a square wave, sqrt(2) for a sine)."""
    d = np.asarray(x, dtype=float) - float(np.mean(x))
    rms = float(np.sqrt(np.mean(d * d)))
    return float(np.max(np.abs(d)) / rms) if rms > 0 else float("inf")


def _finish(
    s: NDArray[np.float64],
    fs: float,
    kind: ExcitationKind,
    settings: dict[str, Any],
    band: tuple[float, float],
    input_range: tuple[float, float],
    margin: float,
    amplitude: float | None,
    offset: float | None,
) -> Excitation:
    u, info = _scale(s, input_range, margin, amplitude, offset)
    settings = {**settings, **info, "sample_rate_hz": fs, "n_samples": int(u.size)}
    t = np.arange(u.size) / fs
    return Excitation(t, u, fs, kind, settings, crest_factor_of(u), band)


# ---------------------------------------------------------------------------- chirp
def chirp(
    f_lo_hz: float,
    f_hi_hz: float,
    duration_s: float,
    sample_rate_hz: float,
    *,
    method: ChirpMethod = "linear",
    fade_s: float = 0.0,
    input_range: tuple[float, float] = (-150.0, 150.0),
    margin: float = 0.0,
    amplitude: float | None = None,
    offset: float | None = None,
) -> Excitation:
    """A sine sweep from ``f_lo_hz`` at t = 0 to ``f_hi_hz`` at t = ``duration_s``.

    ``method="logarithmic"`` spends equal time per decade (needs f_lo > 0). The sweep starts at
    phase 0 (a sine); ``fade_s`` tapers its first and last ``fade_s`` seconds (raised cosine).
    """
    if method not in ("linear", "logarithmic"):
        raise StickslipError(f"chirp method must be 'linear' or 'logarithmic', got {method!r}")
    lo, hi, fs = _check_band(f_lo_hz, f_hi_hz, sample_rate_hz, allow_zero=method == "linear")
    n = _n_samples(duration_s, fs)
    t = np.arange(n) / fs
    t1 = float(duration_s)
    s = scipy.signal.chirp(t, f0=lo, t1=t1, f1=hi, method=method, phi=-90.0)
    s = _fade(np.asarray(s, dtype=float), fade_s, fs)
    kind: ExcitationKind = "chirp-linear" if method == "linear" else "chirp-log"
    settings = {
        "kind": kind,
        "f_lo_hz": lo,
        "f_hi_hz": hi,
        "duration_s": t1,
        "method": method,
        "fade_s": float(fade_s),
    }
    return _finish(s, fs, kind, settings, (lo, hi), input_range, margin, amplitude, offset)


# ---------------------------------------------------------------------------- multisine
def _synth(bins: NDArray[np.int64], phases: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    spec = np.zeros(n // 2 + 1, dtype=complex)
    spec[bins] = np.exp(1j * phases) * (n / 2)
    return np.fft.irfft(spec, n)


def schroeder_phases(bins: NDArray[np.int64], power: NDArray[np.float64]) -> NDArray[np.float64]:
    """Schroeder's phases for lines at the integer ``bins`` with relative ``power``.

    The signal sweeps through the lines like a chirp, spending time in proportion to each
    line's power: phi_{i+1} = phi_i - 2 pi (k_{i+1} - k_i) P_i with P_i the cumulative power
    fraction (Schroeder 1970 for consecutive harmonics: phi_k = -pi k (k - 1) / K).
    """
    p = np.asarray(power, dtype=float) / float(np.sum(power))
    cum = np.cumsum(p)
    ph = np.zeros(bins.size)
    ph[1:] = -2 * np.pi * np.cumsum(np.diff(bins) * cum[:-1])
    return np.asarray(np.mod(ph, 2 * np.pi), dtype=float)


def multisine(
    f_lo_hz: float,
    f_hi_hz: float,
    period_s: float,
    sample_rate_hz: float,
    *,
    periods: int = 1,
    spacing: LineSpacing = "linear",
    n_lines: int | None = None,
    crest_factor: float | None = None,
    iterations: int = 200,
    input_range: tuple[float, float] = (-150.0, 150.0),
    margin: float = 0.0,
    amplitude: float | None = None,
    offset: float | None = None,
) -> Excitation:
    """A periodic multisine with equal-amplitude lines at ``k / period_s`` inside the band.

    The frequency resolution is ``1 / period_s``; ``period_s * sample_rate_hz`` must be a whole
    number of samples. ``spacing="log"`` keeps about ``n_lines`` log-spaced lines (fewer when
    they fall on the same line at the low end: ``settings["lines_hz"]`` lists those kept).
    Phases: Schroeder's, then up to ``iterations`` clipping iterations (clip the peaks, keep the
    new phases of the band lines, restore their amplitudes), keeping the lowest crest factor;
    with a target ``crest_factor`` the iterations stop once it is met, and a target not met is
    reported by a :class:`StickslipWarning` and ``settings["crest_factor_met"] = False``.
    ``periods`` repeats the period (discard the first one as a transient when estimating).

    Parameters
    ----------
    f_lo_hz, f_hi_hz
        The band (Hz); the lowest line is the first multiple of ``1 / period_s`` in it.
    period_s
        The period (s): the frequency resolution is its inverse.
    sample_rate_hz
        The sample rate (Hz).
    periods
        How many periods are written.
    spacing
        ``"linear"`` (every line in the band) or ``"log"`` (about ``n_lines`` of them).
    n_lines
        How many lines with ``spacing="log"``.
    crest_factor
        A target crest factor (peak over rms) at which the phase iterations stop.
    iterations
        The most clipping iterations.
    input_range
        The amplifier range (input unit): the signal fills it, less ``margin``.
    margin
        What is kept free at both ends of the range (input unit).
    amplitude, offset
        The peak deviation from ``offset`` (default: the middle of the range) instead of
        filling the range (see the module docstring).

    Returns
    -------
    Excitation
        Samples ``t_s``, ``u`` and the settings (the scaling, the lines) that
        :func:`write_excitation` writes into the sidecar.

    Examples
    --------
    >>> import stickslip as ss
    >>> exc = ss.multisine(10.0, 2000.0, 0.25, 20_000.0, periods=6)
    >>> exc.u.size, exc.band_hz  # lines every 4 Hz: the first in the band is 12 Hz
    (30000, (12.0, 2000.0))
    >>> float(abs(exc.u).max()), round(exc.crest_factor, 2)  # V: it fills -150:150
    (150.0, 1.44)
    """
    lo, hi, fs = _check_band(f_lo_hz, f_hi_hz, sample_rate_hz, allow_zero=False)
    T = _positive("period_s", period_s, "give the multisine period (1 / frequency resolution)")
    n_exact = T * fs
    _check_excitation_size(n_exact, "lower --duration-s or --sample-rate-hz")
    n = round(n_exact)
    if abs(n - n_exact) > 1e-6 * max(1.0, n_exact):
        raise StickslipError(
            f"period_s * sample_rate_hz = {n_exact:.6g} samples is not a whole number; choose "
            f"period_s = {max(n, 1) / fs:.10g} s (or another multiple of 1/sample_rate_hz)"
        )
    if n < MIN_SAMPLES:
        raise StickslipError(f"period_s = {T:g} s gives only {n} samples; make it longer")
    if isinstance(periods, bool) or not isinstance(periods, int | np.integer) or periods < 1:
        raise StickslipError(f"periods must be a whole number >= 1, got {periods!r}")
    _check_excitation_size(n * float(periods), "lower --periods, --duration-s or --sample-rate-hz")
    if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 0:
        raise StickslipError(f"iterations must be a whole number >= 0, got {iterations!r}")
    if crest_factor is not None and not (math.isfinite(crest_factor) and crest_factor >= 1.0):
        raise StickslipError(
            f"no signal has a crest factor below 1, got crest_factor={crest_factor!r}; ask for "
            "1.4 or more (a single sine has sqrt(2) = 1.414)"
        )
    df = fs / n
    k_lo = max(1, math.ceil(lo / df - 1e-9))
    k_hi = min(math.floor(hi / df + 1e-9), (n - 1) // 2)
    if k_hi < k_lo:
        raise StickslipError(
            f"the band {lo:g}..{hi:g} Hz holds no line of the resolution {df:g} Hz; "
            f"lengthen period_s to more than {1 / (hi - lo):g} s or widen the band"
        )
    if spacing == "linear":
        if n_lines is not None:
            raise StickslipError("n_lines is for spacing='log'; linear spacing uses every line")
        bins = np.arange(k_lo, k_hi + 1, dtype=np.int64)
    elif spacing == "log":
        want = 50 if n_lines is None else n_lines
        if isinstance(want, bool) or not isinstance(want, int) or want < 1:
            raise StickslipError(f"n_lines must be a whole number >= 1, got {n_lines!r}")
        if want == 1:
            bins = np.array([k_lo], dtype=np.int64)
        else:
            raw = np.geomspace(k_lo, k_hi, want)
            bins = np.unique(np.clip(np.round(raw), k_lo, k_hi).astype(np.int64))
    else:
        raise StickslipError(f"spacing must be 'linear' or 'log', got {spacing!r}")

    power = np.ones(bins.size)
    phases = schroeder_phases(bins, power)
    x = _synth(bins, phases, n)
    cf0 = _cf(x)
    best_x, best_cf, used = x, cf0, 0
    fracs = np.linspace(0.7, 0.97, max(iterations, 1))
    for it in range(iterations):
        if crest_factor is not None and best_cf <= crest_factor:
            break
        peak = float(np.max(np.abs(x)))
        clipped = np.clip(x, -fracs[it] * peak, fracs[it] * peak)
        phases = np.angle(np.fft.rfft(clipped)[bins])
        x = _synth(bins, phases, n)
        used = it + 1
        cf = _cf(x)
        if cf < best_cf:
            best_x, best_cf = x, cf
    met = None if crest_factor is None else bool(best_cf <= crest_factor)
    if met is False:
        warnings.warn(
            f"multisine crest factor {best_cf:.3f} after {used} iterations misses the requested "
            f"{crest_factor:.3f}; allow more iterations, more or linearly spaced lines, or a "
            "higher crest factor",
            StickslipWarning,
            stacklevel=2,
        )
    s = np.tile(best_x, int(periods))
    settings: dict[str, Any] = {
        "kind": "multisine",
        "f_lo_hz": lo,
        "f_hi_hz": hi,
        "period_s": n / fs,
        "period_samples": int(n),
        "periods": int(periods),
        "frequency_resolution_hz": df,
        "spacing": spacing,
        "n_lines": int(bins.size),
        "lines_hz": [float(k * df) for k in bins],
        "crest_factor_schroeder": float(cf0),
        "crest_factor": float(best_cf),
        "crest_factor_target": None if crest_factor is None else float(crest_factor),
        "crest_factor_met": met,
        "iterations": int(used),
    }
    band = (float(bins[0] * df), float(bins[-1] * df))
    return _finish(s, fs, "multisine", settings, band, input_range, margin, amplitude, offset)


def _cf(x: NDArray[np.float64]) -> float:
    return float(np.max(np.abs(x)) / np.sqrt(np.mean(x * x)))


# ---------------------------------------------------------------------------- noise
def band_limited_noise(
    f_lo_hz: float,
    f_hi_hz: float,
    duration_s: float,
    sample_rate_hz: float,
    *,
    seed: int = 0,
    order: int = 4,
    fade_s: float = 0.0,
    input_range: tuple[float, float] = (-150.0, 150.0),
    margin: float = 0.0,
    amplitude: float | None = None,
    offset: float | None = None,
) -> Excitation:
    """Seeded white Gaussian noise, zero-phase band-pass filtered to ``f_lo_hz..f_hi_hz``.

    The filter is a Butterworth of ``order`` run forward and backward (so its magnitude is
    squared, its phase zero); ``f_lo_hz = 0`` gives a low pass.
    """
    lo, hi, fs = _check_band(f_lo_hz, f_hi_hz, sample_rate_hz, allow_zero=True)
    n = _n_samples(duration_s, fs)
    if isinstance(order, bool) or not isinstance(order, int) or not 1 <= order <= 12:
        raise StickslipError(f"filter order must be a whole number in 1..12, got {order!r}")
    try:
        rng = np.random.default_rng(seed)
    except (TypeError, ValueError):
        raise StickslipError(f"seed must be a whole number, got {seed!r}") from None
    white = rng.standard_normal(n)
    if lo > 0:
        sos = scipy.signal.butter(order, [lo, hi], btype="bandpass", fs=fs, output="sos")
    else:
        sos = scipy.signal.butter(order, hi, btype="lowpass", fs=fs, output="sos")
    s = np.asarray(scipy.signal.sosfiltfilt(sos, white), dtype=float)
    s = _fade(s - float(np.mean(s)), fade_s, fs)
    settings = {
        "kind": "noise",
        "f_lo_hz": lo,
        "f_hi_hz": hi,
        "duration_s": float(duration_s),
        "seed": int(seed),
        "filter": f"butterworth order {order}, zero phase",
        "fade_s": float(fade_s),
    }
    return _finish(s, fs, "noise", settings, (lo, hi), input_range, margin, amplitude, offset)


# ---------------------------------------------------------------------------- output
def excitation_csv(exc: Excitation) -> str:
    """CSV text ``time_s,input`` (header row, then one row per sample)."""
    lines = ["time_s,input"]
    lines.extend(
        f"{t:.12g},{u:.12g}" for t, u in zip(exc.t_s.tolist(), exc.u.tolist(), strict=True)
    )
    return "\n".join(lines) + "\n"


def write_excitation_csv(
    exc: Excitation, path: str | os.PathLike[str], *, force: bool = False
) -> None:
    """Write ``time_s,input`` atomically; refuses to overwrite ``path`` unless ``force``."""
    atomic_write_text(path, excitation_csv(exc), force=force)


# ---------------------------------------------------------------------------- sidecar
@dataclass(frozen=True)
class ExcitationInfo:
    """What an excitation's JSON sidecar says (see :func:`excitation_sidecar`).

    ``period_samples`` and ``lines_hz`` are set for a multisine (one period's samples and the
    excited lines), None otherwise; ``periods`` is the number of periods written (1 for a
    chirp or noise); ``amplitude`` the peak deviation from ``offset`` (input unit); ``seed``
    the noise's seed (None for other kinds).
    """

    kind: str
    band_hz: tuple[float, float]
    sample_rate_hz: float
    n_samples: int
    period_samples: int | None
    periods: int
    lines_hz: tuple[float, ...] | None
    amplitude: float
    offset: float
    seed: int | None
    source: str = ""

    @property
    def periodic(self) -> bool:
        return self.period_samples is not None

    @property
    def period_s(self) -> float | None:
        return None if self.period_samples is None else self.period_samples / self.sample_rate_hz


def excitation_sidecar(exc: Excitation, csv_name: str = "") -> dict[str, Any]:
    """The JSON sidecar of an excitation: kind, band, period, sample rate, amplitude, seed.

    Parameters
    ----------
    exc:
        The excitation.
    csv_name:
        Name of the CSV file it describes (recorded in the sidecar).

    Returns
    -------
    dict
        JSON-able; ``"command": "excite"`` marks it as an excitation sidecar, ``"settings"``
        holds everything the generator recorded.
    """
    st = exc.settings
    offset = float(st.get("offset", 0.0))
    periodic = exc.kind == "multisine"
    return {
        "command": "excite",
        "csv": csv_name,
        "kind": exc.kind,
        "band_hz": [float(exc.band_hz[0]), float(exc.band_hz[1])],
        "sample_rate_hz": float(exc.sample_rate_hz),
        "n_samples": int(exc.u.size),
        "period_s": float(st["period_s"]) if periodic else None,
        "period_samples": int(st["period_samples"]) if periodic else None,
        "periods": int(st["periods"]) if periodic else 1,
        "lines_hz": list(st["lines_hz"]) if periodic else None,
        "amplitude": float(np.max(np.abs(exc.u - offset))),
        "offset": offset,
        "seed": int(st["seed"]) if "seed" in st else None,
        "crest_factor": float(exc.crest_factor),
        "settings": st,
    }


def write_excitation(
    exc: Excitation, path: str | os.PathLike[str], *, force: bool = False
) -> tuple[Path, Path]:
    """Write ``EXC.csv`` (``time_s,input``) and its sidecar ``EXC.json`` together, atomically.

    Parameters
    ----------
    exc:
        The excitation.
    path:
        The CSV path; it must end in ``.csv``.
    force:
        Replace existing files.

    Returns
    -------
    tuple
        The CSV and JSON paths.
    """
    csv_path = Path(path)
    if csv_path.suffix.lower() != ".csv":
        raise StickslipError(f"output {csv_path} should end in .csv (the sidecar gets .json)")
    json_path = csv_path.with_suffix(".json")
    sidecar = json.dumps(excitation_sidecar(exc, csv_path.name), indent=2) + "\n"
    write_files_atomically(
        {csv_path: excitation_csv(exc).encode(), json_path: sidecar.encode()}, force=force
    )
    return csv_path, json_path


def read_excitation_sidecar(path: str | os.PathLike[str]) -> ExcitationInfo:
    """Read an excitation sidecar written by :func:`write_excitation` / ``stickslip excite``.

    Parameters
    ----------
    path:
        The JSON file.

    Returns
    -------
    ExcitationInfo
        What the sidecar says.
    """
    p = Path(path)
    if not p.is_file():
        raise StickslipError(f"excitation file {p} not found; give the .json written by excite")
    try:
        d = json.loads(p.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise StickslipError(
            f"excitation file {p} is not JSON; give the .json sidecar that excite wrote"
        ) from None
    if not isinstance(d, dict) or d.get("command") != "excite":
        raise StickslipError(
            f"{p} is not an excitation sidecar (written by stickslip excite); give that .json"
        )
    try:
        kind = str(d["kind"])
        lo, hi = (float(v) for v in d["band_hz"])
        fs = float(d["sample_rate_hz"])
        n = int(d["n_samples"])
        per = None if d.get("period_samples") is None else int(d["period_samples"])
        periods = int(d.get("periods", 1))
        lines = None if d.get("lines_hz") is None else tuple(float(v) for v in d["lines_hz"])
        amp = float(d.get("amplitude", float("nan")))
        off = float(d.get("offset", 0.0))
        seed = None if d.get("seed") is None else int(d["seed"])
    except (KeyError, TypeError, ValueError) as exc:
        raise StickslipError(
            f"excitation sidecar {p} lacks or garbles {exc}; write it again with excite"
        ) from None
    if kind not in KINDS:
        raise StickslipError(f"excitation sidecar {p}: unknown kind {kind!r}")
    if not (math.isfinite(fs) and fs > 0 and 0 <= lo < hi and n >= 1):
        raise StickslipError(f"excitation sidecar {p}: band or sample rate out of range")
    if kind == "multisine" and (per is None or per < MIN_SAMPLES or not lines):
        raise StickslipError(f"excitation sidecar {p}: a multisine needs its period and lines")
    return ExcitationInfo(kind, (lo, hi), fs, n, per, periods, lines, amp, off, seed, str(p))


def find_excitation_sidecar(records: str | os.PathLike[str]) -> Path | None:
    """The excitation sidecar beside a records file: ``RECORDS.json`` if it is one, else the
    only excitation sidecar in the same folder; None when there is none.

    Raises
    ------
    StickslipError
        When the folder holds several, so that the choice is the user's.
    """
    rec = Path(records)
    own = rec.with_suffix(".json")
    if own.is_file() and _is_sidecar(own):
        return own
    found = sorted(q for q in rec.parent.glob("*.json") if q != own and _is_sidecar(q))
    if len(found) > 1:
        names = ", ".join(q.name for q in found[:4]) + (", ..." if len(found) > 4 else "")
        raise StickslipError(
            f"several excitation sidecars beside {rec.name} ({names}); choose one with "
            "--excitation FILE.json"
        )
    return found[0] if found else None


def _is_sidecar(p: Path) -> bool:
    try:
        if p.stat().st_size > 50_000_000:
            return False
        d = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False
    return isinstance(d, dict) and d.get("command") == "excite"
