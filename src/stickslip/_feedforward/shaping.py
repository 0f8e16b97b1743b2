"""Input shaping (Singer and Seering 1990; Singhose et al. for EI) of the DC-gain drive.

A shaper is a train of impulses ``A_i`` at times ``t_i`` (``sum A_i = 1``, so the DC gain is
kept); convolving a command with it cancels the residual vibration of a lightly damped mode:

- ZV: two impulses, zero residual vibration at the design frequency;
- ZVD: three impulses, zero vibration and zero derivative of the vibration with respect to
  frequency at the design frequency (robust to frequency error);
- EI (extra-insensitive, Singhose, Seering and Singer 1990/1994): three impulses whose residual
  vibration equals the tolerance ``V`` at the design frequency, is stationary there
  (dV/dw = 0) and vanishes at two frequencies either side; wider insensitive band than ZVD. The
  damped EI is solved exactly from these constraints (Newton iterations from the undamped closed
  form, ``A = [(1+V)/4, (1-V)/2, (1+V)/4]`` at ``t = [0, T/2, T]``), not from curve fits.

Several modes: the shapers of the modes are convolved (:func:`convolve`).

Residual vibration (Singer and Seering): for a mode of natural frequency w and damping zeta,
after the last impulse t_N,
``V(w, zeta) = exp(-zeta w t_N) sqrt(C^2 + S^2)``,
``C = sum A_i exp(zeta w t_i) cos(w_d t_i)``, ``S = sum A_i exp(zeta w t_i) sin(w_d t_i)``,
``w_d = w sqrt(1 - zeta^2)``; V = 1 for a single unit impulse.

Sampling (:func:`shape`): impulse times are generally not on the sample grid. Each impulse
at ``t = (m + f) / fs`` (0 <= f < 1) is split over samples m and m + 1 with weights ``(1 - f) A``
and ``f A`` (linear interpolation of the delayed command). The split impulse pair differs from
the ideal delayed impulse by ``A f (1 - f) (w / fs)^2 / 2 + O((w/fs)^3)`` at angular frequency w,
so the residual vibration of the applied (sampled) shaper exceeds the design value by at most
``sum_i A_i f_i (1 - f_i) (w / fs)^2 / 2 <= (w / fs)^2 / 8`` — 1.3e-4 at 510 Hz and 100 kHz.
:meth:`Shaper.sampled` returns the shaper actually applied, so this can be checked exactly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.optimize
from numpy.typing import ArrayLike, NDArray

from .._actuator.simulate import Hold
from .._errors import StickslipError
from .._model.model import ActuatorModel
from .._waveform.waveform import Trajectory
from .base import SampledMethod

__all__ = [
    "InputShaping",
    "Mode",
    "Shaper",
    "convolve",
    "dominant_modes",
    "ei",
    "ei_zero_frequencies_hz",
    "input_shaping_input",
    "residual_vibration",
    "shape",
    "shapers_for",
    "zv",
    "zvd",
]

ShaperKind = Literal["zv", "zvd", "ei"]


def residual_vibration(
    amplitudes: ArrayLike, times_s: ArrayLike, frequency_hz: ArrayLike, damping: float
) -> NDArray[np.float64]:
    """V(w, zeta) of an impulse train (closed form above) at natural frequencies in Hz."""
    a = np.asarray(amplitudes, dtype=float)
    t = np.asarray(times_s, dtype=float)
    w = 2 * np.pi * np.asarray(frequency_hz, dtype=float)[..., None]
    wd = w * math.sqrt(1.0 - damping**2)
    decay = np.exp(-damping * w * (t.max() - t))  # exp(-zeta w t_N) exp(zeta w t_i), no overflow
    c = np.sum(a * decay * np.cos(wd * t), axis=-1)
    s = np.sum(a * decay * np.sin(wd * t), axis=-1)
    return np.asarray(np.hypot(c, s))


@dataclass(frozen=True)
class Shaper:
    """Impulses ``amplitudes`` at ``times_s`` (sorted, first at 0 for a designed shaper)."""

    amplitudes: tuple[float, ...]
    times_s: tuple[float, ...]
    kind: str = "custom"
    modes: tuple[tuple[float, float], ...] = ()  # (frequency_hz, damping) designed for

    @property
    def duration_s(self) -> float:
        return float(max(self.times_s) - min(self.times_s))

    @property
    def centroid_s(self) -> float:
        """sum A_i t_i: the shaper's mean delay (its group delay at DC)."""
        return float(np.dot(self.amplitudes, self.times_s) / np.sum(self.amplitudes))

    def residual_vibration(self, frequency_hz: ArrayLike, damping: float) -> NDArray[np.float64]:
        return residual_vibration(self.amplitudes, self.times_s, frequency_hz, damping)

    def sampled(self, sample_rate_hz: float, advance_s: float = 0.0) -> Shaper:
        """The shaper :func:`shape` applies: impulses split over neighbouring samples."""
        idx, w = _taps(self, sample_rate_hz, advance_s)
        return Shaper(
            tuple(float(x) for x in w),
            tuple(float(i) / sample_rate_hz for i in idx),
            kind=f"{self.kind} (sampled)",
            modes=self.modes,
        )


def _check_mode(frequency_hz: float, damping: float) -> None:
    if not (math.isfinite(frequency_hz) and frequency_hz > 0):
        raise StickslipError(f"mode frequency must be a positive number of Hz, got {frequency_hz}")
    if not (math.isfinite(damping) and 0 <= damping < 1):
        raise StickslipError(f"damping ratio must be in [0, 1), got {damping}")


def _damped_period(frequency_hz: float, damping: float) -> float:
    return 1.0 / (frequency_hz * math.sqrt(1.0 - damping**2))


def zv(frequency_hz: float, damping: float) -> Shaper:
    """Zero-vibration shaper: ``[1, K] / (1 + K)`` at ``[0, T_d/2]``.

    K = exp(-zeta pi / sqrt(1 - zeta^2)), T_d the damped period.

    Parameters
    ----------
    frequency_hz
        The mode's natural frequency (Hz).
    damping
        Its damping ratio, in [0, 1).

    Returns
    -------
    Shaper
        Two impulses.
    """
    _check_mode(frequency_hz, damping)
    k = math.exp(-damping * math.pi / math.sqrt(1 - damping**2))
    td = _damped_period(frequency_hz, damping)
    return Shaper((1 / (1 + k), k / (1 + k)), (0.0, td / 2), "zv", ((frequency_hz, damping),))


def zvd(frequency_hz: float, damping: float) -> Shaper:
    """Zero-vibration-derivative shaper: ``[1, 2K, K^2] / (1 + K)^2`` at ``[0, T_d/2, T_d]``.

    Parameters
    ----------
    frequency_hz
        The mode's natural frequency (Hz).
    damping
        Its damping ratio, in [0, 1).

    Returns
    -------
    Shaper
        Three impulses.
    """
    _check_mode(frequency_hz, damping)
    k = math.exp(-damping * math.pi / math.sqrt(1 - damping**2))
    td = _damped_period(frequency_hz, damping)
    d = (1 + k) ** 2
    return Shaper(
        (1 / d, 2 * k / d, k * k / d), (0.0, td / 2, td), "zvd", ((frequency_hz, damping),)
    )


def _ei_equations(x: NDArray[np.float64], zeta: float, v: float) -> NDArray[np.float64]:
    """EI constraints in normalized units (time in damped periods, frequency in w_n)."""
    a1, a2, t2, t3, nl, nh = x
    amps = np.array([a1, a2, 1 - a1 - a2])
    tau = np.array([0.0, t2, t3])
    q = zeta / math.sqrt(1 - zeta**2)

    def vec(nu: float) -> complex:
        # R(nu) = sum A_i exp(-zeta w (t_N - t_i)) exp(j w_d t_i), phases 2 pi nu tau
        return complex(np.sum(amps * np.exp(2 * np.pi * nu * (q * (tau - t3) + 1j * tau))))

    r1 = vec(1.0)
    dr1 = complex(
        np.sum(
            amps
            * np.exp(2 * np.pi * (q * (tau - t3) + 1j * tau))
            * 2
            * np.pi
            * (q * (tau - t3) + 1j * tau)
        )
    )
    rl, rh = vec(nl), vec(nh)
    return np.array(
        [
            abs(r1) - v,
            (np.conj(r1) * dr1).real,  # d|R|^2/dnu / 2 = 0 at the design frequency
            rl.real,
            rl.imag,
            rh.real,
            rh.imag,
        ]
    )


def ei(frequency_hz: float, damping: float, tolerance: float = 0.05) -> Shaper:
    """Extra-insensitive shaper: V(w_n) = tolerance, dV/dw(w_n) = 0, V = 0 at two frequencies.

    Solved exactly (to ~1e-13) by Newton iterations continued in damping from the undamped
    closed form. The two zero-vibration frequencies are in ``ei_zero_frequencies_hz``.

    Parameters
    ----------
    frequency_hz
        The mode's natural frequency (Hz).
    damping
        Its damping ratio, in [0, 1).
    tolerance
        The residual vibration allowed at the design frequency, in (0, 1).

    Returns
    -------
    Shaper
        Three impulses.
    """
    return _ei_solve(frequency_hz, damping, tolerance)[0]


def ei_zero_frequencies_hz(
    frequency_hz: float, damping: float, tolerance: float = 0.05
) -> tuple[float, float]:
    """The two natural frequencies (Hz) at which the EI shaper's residual vibration vanishes."""
    return _ei_solve(frequency_hz, damping, tolerance)[1]


def _ei_solve(
    frequency_hz: float, damping: float, tolerance: float
) -> tuple[Shaper, tuple[float, float]]:
    _check_mode(frequency_hz, damping)
    if not (0 < tolerance < 1):
        raise StickslipError(f"EI vibration tolerance must be in (0, 1), got {tolerance}")
    v = tolerance
    half = math.acos((1 - v) / (1 + v)) / math.pi
    x = np.array([(1 + v) / 4, (1 - v) / 2, 0.5, 1.0, 1 - half, 1 + half])
    steps = max(1, math.ceil(damping / 0.02))
    for zeta in np.linspace(0.0, damping, steps + 1)[1:] if damping > 0 else [0.0]:
        sol = scipy.optimize.root(_ei_equations, x, args=(float(zeta), v), method="hybr", tol=1e-14)
        if not sol.success and np.max(np.abs(sol.fun)) > 1e-10:
            raise StickslipError(
                f"could not solve the EI shaper for damping {damping:g} and tolerance {v:g}; "
                "use a ZVD shaper"
            )
        x = sol.x
    a1, a2, t2, t3, nl, nh = (float(c) for c in x)
    amps = (a1, a2, 1 - a1 - a2)
    if min(amps) <= 0 or not (0 < t2 < t3):
        raise StickslipError(
            f"the EI shaper for damping {damping:g} and tolerance {v:g} has no positive "
            "solution; use a ZVD shaper"
        )
    td = _damped_period(frequency_hz, damping)
    shaper = Shaper(amps, (0.0, t2 * td, t3 * td), "ei", ((frequency_hz, damping),))
    return shaper, (nl * frequency_hz, nh * frequency_hz)


def convolve(*shapers: Shaper) -> Shaper:
    """The shaper of several modes: the convolution of their impulse trains."""
    if not shapers:
        raise StickslipError("convolve needs at least one shaper")
    amps = np.array([1.0])
    times = np.array([0.0])
    for s in shapers:
        amps = np.outer(amps, s.amplitudes).ravel()
        times = np.add.outer(times, s.times_s).ravel()
    order = np.argsort(times, kind="stable")
    amps, times = amps[order], times[order]
    # merge coincident impulses
    out_a: list[float] = []
    out_t: list[float] = []
    for a, t in zip(amps, times, strict=True):
        if out_t and abs(t - out_t[-1]) <= 1e-12 * max(1.0, abs(t)):
            out_a[-1] += float(a)
        else:
            out_a.append(float(a))
            out_t.append(float(t))
    kind = "*".join(s.kind for s in shapers)
    modes = tuple(m for s in shapers for m in s.modes)
    return Shaper(tuple(out_a), tuple(out_t), kind, modes)


def _taps(
    shaper: Shaper, sample_rate_hz: float, advance_s: float = 0.0
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Sample offsets and weights (linear interpolation of fractional impulse times)."""
    if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
        raise StickslipError(f"sample rate must be positive, got {sample_rate_hz!r}")
    acc: dict[int, float] = {}
    for a, t in zip(shaper.amplitudes, shaper.times_s, strict=True):
        x = (t - advance_s) * sample_rate_hz
        m = math.floor(x + 1e-9)
        f = x - m
        if f < 1e-9:
            f = 0.0
        acc[m] = acc.get(m, 0.0) + (1 - f) * a
        if f > 0:
            acc[m + 1] = acc.get(m + 1, 0.0) + f * a
    idx = np.array(sorted(acc), dtype=np.int64)
    return idx, np.array([acc[int(i)] for i in idx])


def shape(
    u: ArrayLike,
    sample_rate_hz: float,
    shaper: Shaper,
    *,
    periodic: bool = False,
    advance_s: float = 0.0,
) -> NDArray[np.float64]:
    """Convolve the command samples ``u`` with ``shaper`` (same length as ``u``).

    ``periodic``: circular convolution (u is one or more whole periods). Otherwise the command
    is taken constant at ``u[0]`` before the record and at ``u[-1]`` after it (a move from rest
    to rest); the shaped move ends ``shaper.duration_s`` later, so give the record that much
    rest at its end. ``advance_s`` shifts the shaper earlier (e.g. by ``shaper.centroid_s`` to
    remove its mean delay; noncausal: uses future samples of u).
    """
    u = np.asarray(u, dtype=float).ravel()
    if u.size == 0:
        raise StickslipError("the command has no samples")
    idx, w = _taps(shaper, sample_rate_hz, advance_s)
    out = np.zeros(u.size)
    n = u.size
    if periodic:
        for i, wi in zip(idx, w, strict=True):
            out += wi * np.roll(u, int(i))
        return out
    lo, hi = max(0, int(idx.max())), max(0, -int(idx.min()))
    padded = np.concatenate([np.full(lo, u[0]), u, np.full(hi, u[-1])])
    for i, wi in zip(idx, w, strict=True):
        start = lo - int(i)
        out += wi * padded[start : start + n]
    return out


# ---------------------------------------------------------------------------- model modes
@dataclass(frozen=True)
class Mode:
    """A complex pole pair: natural frequency (Hz), damping, and its share of the step
    response, ``weight = 2 |r / p| / |G(0)|`` (r the residue at the pole p)."""

    frequency_hz: float
    damping: float
    weight: float


def dominant_modes(model: ActuatorModel, min_weight: float = 0.05) -> list[Mode]:
    """The model's resonances whose step-response share is at least ``min_weight``.

    Weights are residues of simple poles; a repeated complex pole gets weight inf (kept)."""
    p_all = model.poles_rad_s()
    z_all = model.zeros_rad_s()
    k = model.gain_rad_s()
    dc = abs(model.dc_gain)
    out = []
    for i, p in enumerate(p_all):
        if p.imag <= 0:
            continue
        others = np.delete(p_all, i)
        den = np.prod(p - others)
        wn = abs(p)
        if abs(den) <= 1e-12 * wn**others.size:  # repeated pole: keep the mode
            weight = math.inf
        else:
            weight = float(2 * abs(k * np.prod(p - z_all) / den / p) / dc)
        if weight >= min_weight:
            out.append(Mode(float(wn / (2 * np.pi)), float(-p.real / wn), weight))
    return out


def _design(kind: str, frequency_hz: float, damping: float, tolerance: float) -> Shaper:
    if kind == "zv":
        return zv(frequency_hz, damping)
    if kind == "zvd":
        return zvd(frequency_hz, damping)
    if kind == "ei":
        return ei(frequency_hz, damping, tolerance)
    raise StickslipError(f"unknown shaper kind {kind!r}; use zv, zvd or ei")


def shapers_for(
    model: ActuatorModel,
    kind: ShaperKind = "zvd",
    *,
    tolerance: float = 0.05,
    min_weight: float = 0.05,
    modes: Sequence[tuple[float, float]] | None = None,
) -> Shaper:
    """One shaper for the dominant modes of ``model`` (``model.resonances()`` weighted by their
    step-response share, see :func:`dominant_modes`), convolved; or for the given
    ``modes`` ((frequency_hz, damping) pairs). A model without resonances gets the identity."""
    if modes is None:
        modes = [(m.frequency_hz, m.damping) for m in dominant_modes(model, min_weight)]
    if not modes:
        return Shaper((1.0,), (0.0,), "identity")
    return convolve(*(_design(kind, f, z, tolerance) for f, z in modes))


# ---------------------------------------------------------------------------- strategy
@dataclass(frozen=True)
class InputShaping(SampledMethod):
    """The DC-gain drive ``y_d / K_dc`` convolved with shapers for the model's dominant modes.

    Parameters
    ----------
    kind
        ``"zv"``, ``"zvd"`` (default) or ``"ei"``.
    tolerance
        The EI shaper's residual vibration at the design frequency, in (0, 1).
    min_weight
        Modes whose step-response share is below this are not shaped (:func:`dominant_modes`).
    centered
        Advance the shaped command by the shaper's centroid (noncausal, uses the known future
        of the trajectory) so that the shaper adds no mean delay; otherwise the shaped drive
        lags the trajectory by ``shaper.centroid_s`` (the usual causal shaper).
    name
        The method's name in results (default ``"input-shaping"``).
    hold
        Hold-agnostic (the shaped command is the same for every reconstruction); ``hold`` says
        how it is played, so the initial state is the periodic steady state under that hold.
    """

    kind: ShaperKind = "zvd"
    tolerance: float = 0.05
    min_weight: float = 0.05
    centered: bool = False
    name: str = "input-shaping"
    hold: Hold = "cubic"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.kind not in ("zv", "zvd", "ei"):
            raise StickslipError(f"unknown shaper kind {self.kind!r}; use zv, zvd or ei")
        if not (0 < self.tolerance < 1):
            raise StickslipError(f"EI vibration tolerance must be in (0, 1), got {self.tolerance}")
        if not (math.isfinite(self.min_weight) and self.min_weight >= 0):
            raise StickslipError(f"min_weight must be >= 0, got {self.min_weight!r}")

    def input_for(self, model: ActuatorModel, trajectory: Trajectory) -> NDArray[np.float64]:
        """The shaped DC-gain drive at the trajectory's samples."""
        return input_shaping_input(model, trajectory, self)


def input_shaping_input(
    model: ActuatorModel, trajectory: Trajectory, strategy: InputShaping | None = None
) -> NDArray[np.float64]:
    """Input samples at ``trajectory.t_s``: the shaped DC-gain drive (see :class:`InputShaping`).

    Periodic trajectories are shaped circularly; finite moves as a move from rest to rest
    (the shaped move ends ``shaper.duration_s`` later: give the move that much ``settle_s``).
    """
    strategy = InputShaping() if strategy is None else strategy
    shaper = shapers_for(
        model, strategy.kind, tolerance=strategy.tolerance, min_weight=strategy.min_weight
    )
    u = trajectory.y / model.dc_gain
    return shape(
        u,
        trajectory.sample_rate_hz,
        shaper,
        periodic=trajectory.periodic,
        advance_s=shaper.centroid_s if strategy.centered else 0.0,
    )
