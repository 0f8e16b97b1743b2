"""Inversion in the frequency domain with a trade-off: optimal and band-limited inversion.

Both are :class:`~stickslip._feedforward.stable.StableMethod` s solved per harmonic of the
trajectory's Fourier series into an :class:`~stickslip._feedforward.stable.InverseInput`.

``OptimalInverse(input_weight=Q, error_weight=R)`` -- Dewey, Leang and Devasia (1998); Devasia
    (2002). Per harmonic of the trajectory's Fourier series it minimizes

        J = int R(f) |Y_d(f) - G(j 2 pi f) U(f)|^2 + Q(f) |U(f)|^2 df

    whose minimizer is ``U = conj(G) R / (R |G|^2 + Q) Y_d``. Q and R are constants or callables
    of frequency in Hz (Q in (input unit)^-2 relative to R in (output unit)^-2, i.e. Q is
    compared with R |G|^2). Q -> 0 gives the exact (periodic, noncausal) inverse Y_d / G.

``BandLimitedInverse(band_hz=(f_lo, f_hi))`` or ``BandLimitedInverse.from_uncertainty(...)``
    ``U = [w(f) / G + (1 - w(f)) / K_dc] Y_d`` (``outside="dc-gain"``) or ``w(f) Y_d / G``
    (``outside="zero"``), with ``w = 1`` inside the band, 0 outside, and raised-cosine tapers of
    width ``transition_hz`` *inside* the band edges (``w = 0.5 (1 - cos(pi (f - f_lo) / df))``
    over [f_lo, f_lo + df], ``w = 0.5 (1 + cos(pi (f - (f_hi - df)) / df))`` over
    [f_hi - df, f_hi]; no taper at f_lo = 0), so the model is never inverted where it is not
    trusted. From an uncertainty curve (``frequency_hz``, ``|dG/G|``, or a
    :class:`ModelUncertainty`) the band is [0, f_1], f_1 the first frequency where |dG/G|
    reaches 1 (interpolated; the end of the data if it stays below 1) -- the inversion band of
    Devasia (IEEE TAC 47(11), 2002), trusting the model's DC gain below the data.

Both treat a finite move as one period of its record, so the record must end with enough rest
for the (noncausal) input to settle; it is refused otherwise.

With a DAC's hold (``hold="zoh"`` or ``"foh"``) G is the held model's response H(e^{j w T})
(:mod:`~stickslip._feedforward.held`): the trade-off is made for the samples the DAC plays.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._actuator.simulate import Hold
from .._errors import ModelError, MoveRestError, StickslipError
from .._model.model import ActuatorModel
from .._waveform.spectral import sample_series
from .._waveform.waveform import Trajectory
from .base import MoveRest, check_trajectory
from .held import inversion_response, periodic_state_for
from .stable import _EDGE_TOL, InverseInput, StableMethod, _result, actuation_times, noncausal_rest

__all__ = [
    "BandLimitedInverse",
    "OptimalInverse",
    "band_limited_inverse",
    "band_weight",
    "optimal_inverse",
]

Weight = float | Callable[[NDArray[np.float64]], ArrayLike]


@dataclass(frozen=True)
class OptimalInverse(StableMethod):
    """Optimal inversion: minimizes J = int R |Y_d - G U|^2 + Q |U|^2 df per frequency, so
    U = conj(G) R / (R |G|^2 + Q) Y_d.

    Parameters
    ----------
    input_weight
        Q: a non-negative constant or a callable ``f(frequency_hz) -> array``, in (input
        unit)^-2 relative to R (compared with R |G|^2). 0 gives the exact periodic inverse.
    error_weight
        R: a non-negative constant or callable of frequency in Hz.
    name
        The method's name in results (default ``"optimal"``).
    hold
        ``"cubic"`` (default): G of the continuous model; ``"zoh"`` / ``"foh"``: the held
        model's response.
    """

    input_weight: Weight = 0.0
    error_weight: Weight = 1.0
    name: str = "optimal"
    hold: Hold = "cubic"

    def inverse(self, model: ActuatorModel, trajectory: Trajectory) -> InverseInput:
        """:func:`optimal_inverse` with this method."""
        return optimal_inverse(model, trajectory, self)

    @classmethod
    def from_settings(cls, model: ActuatorModel, settings: Mapping[str, Any]) -> OptimalInverse:
        """A constant input weight ``settings["input_weight"] * |G(0)|^2`` (default 0: the
        exact periodic inverse), so the model is inverted where |G| is well above
        sqrt(input_weight) times the DC gain."""
        w = settings.get("input_weight", 0.0)
        if not (math.isfinite(w) and w >= 0):
            raise StickslipError(f"--input-weight must be >= 0, got {w}")
        return cls(input_weight=w * model.dc_gain**2, hold=settings.get("hold", "cubic"))


@dataclass(frozen=True)
class BandLimitedInverse(StableMethod):
    """Exact inversion inside ``band_hz``, the DC-gain drive (or nothing) outside.

    Parameters
    ----------
    band_hz
        ``(low, high)`` in Hz, ``0 <= low <= high``.
    transition_hz
        Width of the raised-cosine transition inside each band edge (default: 20 % of the
        band's width).
    outside
        ``"dc-gain"``: the DC-gain drive outside the band; ``"zero"``: no input there.
    name
        The method's name in results (default ``"band-limited"``).
    hold
        ``"cubic"`` (default): G of the continuous model; ``"zoh"`` / ``"foh"``: the held
        model's response inside the band (its DC gain is the model's).
    """

    band_hz: tuple[float, float]
    transition_hz: float | None = None
    outside: Literal["dc-gain", "zero"] = "dc-gain"
    name: str = "band-limited"
    hold: Hold = "cubic"

    def __post_init__(self) -> None:
        super().__post_init__()
        lo, hi = (float(v) for v in self.band_hz)
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi):
            raise StickslipError(f"band_hz must be (low, high) with 0 <= low <= high, got {lo, hi}")
        object.__setattr__(self, "band_hz", (lo, hi))
        if self.transition_hz is not None and not (
            math.isfinite(self.transition_hz) and self.transition_hz >= 0
        ):
            raise StickslipError(
                f"transition_hz must be a non-negative number of Hz, got {self.transition_hz!r}"
            )
        if self.outside not in ("dc-gain", "zero"):
            raise StickslipError(f"outside must be 'dc-gain' or 'zero', got {self.outside!r}")

    def inverse(self, model: ActuatorModel, trajectory: Trajectory) -> InverseInput:
        """:func:`band_limited_inverse` with this method."""
        return band_limited_inverse(model, trajectory, self)

    def finite_move_rest(self, model: ActuatorModel) -> MoveRest:
        """As the noncausal inverse, with twice the rest after the motion: the band edge's
        taper rings on in time."""
        return noncausal_rest(model, post_factor=2.0)

    @classmethod
    def from_settings(cls, model: ActuatorModel, settings: Mapping[str, Any]) -> BandLimitedInverse:
        """The band ``settings["band_hz"]`` (required), DC-gain outside."""
        band = settings.get("band_hz")
        if band is None:
            raise StickslipError("--method band-limited needs --band-hz LOW:HIGH")
        return cls(band, hold=settings.get("hold", "cubic"))

    @classmethod
    def from_uncertainty(
        cls,
        uncertainty: Any,
        relative_uncertainty: ArrayLike | None = None,
        *,
        transition_hz: float | None = None,
        outside: Literal["dc-gain", "zero"] = "dc-gain",
    ) -> BandLimitedInverse:
        """The band [0, f_1] where ``|dG/G| < 1`` (Devasia 2002).

        Give a :class:`ModelUncertainty` (its ``frequency_hz`` and ``relative_uncertainty``) or
        the two arrays ``(frequency_hz, relative_uncertainty)``. f_1 is the first frequency where
        the curve reaches 1, linearly interpolated; the last frequency if it stays below 1; 0
        (no inversion) if it starts at or above 1.
        """
        if relative_uncertainty is None:
            f = np.asarray(uncertainty.frequency_hz, dtype=float)
            du = np.asarray(uncertainty.relative_uncertainty, dtype=float)
        else:
            f = np.asarray(uncertainty, dtype=float)
            du = np.asarray(relative_uncertainty, dtype=float)
        if f.ndim != 1 or f.shape != du.shape or f.size < 1:
            raise StickslipError(
                "give the uncertainty as two 1-D arrays of equal length: frequency_hz and |dG/G|"
            )
        order = np.argsort(f)
        f, du = f[order], du[order]
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(du)) and np.all(f >= 0)):
            raise StickslipError("the uncertainty curve must be finite with frequencies >= 0 Hz")
        above = np.nonzero(du >= 1.0)[0]
        if above.size == 0:
            f1 = float(f[-1])
        elif above[0] == 0:
            f1 = 0.0
        else:
            i = int(above[0])
            f1 = float(np.interp(1.0, [du[i - 1], du[i]], [f[i - 1], f[i]]))
        return cls((0.0, f1), transition_hz=transition_hz, outside=outside)


def _weight(w: Weight, f: NDArray[np.float64], what: str) -> NDArray[np.float64]:
    val = np.asarray(w(f) if callable(w) else w, dtype=float)
    val = np.broadcast_to(val, f.shape).astype(float)
    if not np.all(np.isfinite(val)) or np.any(val < 0):
        raise StickslipError(f"the {what} must be finite and non-negative at every frequency")
    return val


def _spectral_result(
    model: ActuatorModel,
    trajectory: Trajectory,
    factor: NDArray[np.complex128],
    name: str,
    tolerance: float = _EDGE_TOL,
    hold: Hold = "cubic",
) -> InverseInput:
    spec = trajectory.spectrum.scaled(factor)
    fs = trajectory.sample_rate_hz
    u = sample_series(spec, fs, trajectory.n_samples)[0]
    x0 = periodic_state_for(model, spec, fs, hold)
    if not trajectory.periodic:
        edge = max(abs(u[0]), abs(u[-1]))
        if edge > tolerance * max(float(np.max(np.abs(u))), 1e-300):
            times = actuation_times(model, tolerance)
            rest = times.pre_s + times.post_s
            found = (
                f"the finite move is too short for the {name} inverse to settle (input "
                f"{edge:.3g} {model.input_unit} at the ends)"
            )
            raise MoveRestError(
                f"{found}; add rest: finite_move(..., "
                f"settle_s >= {math.ceil(max(rest, 1e-4) * 1e4) / 1e4:g})",
                diagnosis=found,
            )
    return _result(trajectory, u, x0, spec, name)


def optimal_inverse(
    model: ActuatorModel, trajectory: Trajectory, method: OptimalInverse
) -> InverseInput:
    """U = conj(G) R / (R |G|^2 + Q) Y_d per harmonic of the trajectory's series."""
    check_trajectory(model, trajectory, 0)
    f = trajectory.spectrum.frequencies_hz
    g = inversion_response(model, f, trajectory.sample_rate_hz, method.hold)
    q = _weight(method.input_weight, f, "input weight")
    r = _weight(method.error_weight, f, "error weight")
    den = r * np.abs(g) ** 2 + q
    if np.any(den == 0):
        bad = f[np.nonzero(den == 0)[0][0]]
        raise StickslipError(
            f"R |G|^2 + Q is zero at {bad:g} Hz: give a positive error or input weight there"
        )
    return _spectral_result(model, trajectory, np.conj(g) * r / den, method.name, hold=method.hold)


def band_weight(
    frequency_hz: ArrayLike, band_hz: tuple[float, float], transition_hz: float | None = None
) -> NDArray[np.float64]:
    """The inversion weight w(f) of :class:`BandLimitedInverse` (1 inside, 0 outside,
    raised-cosine tapers inside the band edges)."""
    f = np.asarray(frequency_hz, dtype=float)
    lo, hi = band_hz
    df = 0.2 * (hi - lo) if transition_hz is None else float(transition_hz)
    df = min(df, hi - lo) if lo > 0 else min(df, hi)
    w = ((f >= lo) & (f <= hi)).astype(float)
    if df > 0:
        top = (f > hi - df) & (f <= hi)
        w[top] = 0.5 * (1 + np.cos(np.pi * (f[top] - (hi - df)) / df))
        if lo > 0:
            bottom = (f >= lo) & (f < lo + df)
            w[bottom] = np.minimum(w[bottom], 0.5 * (1 - np.cos(np.pi * (f[bottom] - lo) / df)))
    if hi <= lo:
        w[:] = 0.0
    return w


def band_limited_inverse(
    model: ActuatorModel, trajectory: Trajectory, method: BandLimitedInverse
) -> InverseInput:
    """Exact inversion in the band, DC-gain drive (or no input) outside; see the module doc."""
    check_trajectory(model, trajectory, 0)
    f = trajectory.spectrum.frequencies_hz
    g = inversion_response(model, f, trajectory.sample_rate_hz, method.hold)
    w = band_weight(f, method.band_hz, method.transition_hz)
    inv = np.zeros_like(g)
    use = w > 0
    if np.any(np.abs(g[use]) == 0):
        raise ModelError("the model has a zero on the imaginary axis inside the band")
    inv[use] = 1.0 / g[use]
    rest = (1.0 - w) / model.dc_gain if method.outside == "dc-gain" else 0.0
    # the band edge's raised-cosine taper has a time kernel that decays only algebraically
    # (~1/t^3), so the record ends hold ~1e-6 of the input: allow 1e-5 there
    return _spectral_result(
        model, trajectory, w * inv + rest, method.name, tolerance=1e-5, hold=method.hold
    )
