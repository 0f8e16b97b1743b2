"""How good must the model be: model uncertainty from measurements, and the smoothing cutoff.

The relative model error is ``delta(f) = (G_true - G) / G`` with ``G`` the model and ``G_true``
the actuator, estimated by the measured response ``H``: ``r = H / G - 1``.

* Smoothing: ``r`` (complex) is smoothed by a local quadratic regression in log frequency with
  a Gaussian kernel of ``smoothing_octaves`` standard deviation; measurement noise averages out
  while a model error (smooth in frequency) stays. The local scatter of ``r`` about the smooth
  curve gives the standard error of the smoothed value.
* Several measurements (rows of ``response``): each is smoothed, their mean is the estimate and
  their spread (RMS deviation from the mean) is a genuine plant variation.
* The local-quadratic smoothing bias (it flattens peaks) is removed to leading order by one
  Richardson step with the curve smoothed at twice the width.
* Conservative bound: ``|dG/G| <= |mean| + coverage * sqrt(se^2 + spread^2)``.

Devasia (IEEE TAC 47(11), 2002, "Should model-based inverse inputs be used as feedforward under
plant uncertainty?"): with the inverse input ``u = G^-1 y_d`` the tracking error is
``-delta y_d``; without it (no feedforward) it is ``y_d``. Inverting helps at the frequencies
where ``|delta| < 1``: the *inversion band* is the range from the lowest measured frequency up
to the first frequency where the bound reaches 1 (or the end of the data, beyond which the model
is not known; the paper's Remark 1).

Stricter, against the DC-gain drive ``u = y_d / K`` (``K = G(0)``), whose error is
``(1 - G_true/K) y_d``: for every ``G_true = G (1 + delta)`` with ``|delta| <= b`` the inverse
error is the smaller when ``b (1 + |G/K|) < |1 - G/K|`` (triangle inequality:
``|1 - G_true/K| >= |1 - G/K| - |G/K| b``). Near DC both errors vanish and the condition fails;
it is reported as a frequency mask and its longest contiguous band.

Cutoff (the paper's Remarks 1 and 2): stay below the inversion-band edge (where the model is
trusted) and below the last resonance peak of the model within that band, above which the
model's gain falls and the inverse input grows (the paper chose 500 Hz for its peak at 508 Hz).
Without a resonance peak, the model's -3 dB frequency is used instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._errors import StickslipError
from .._model.model import ActuatorModel
from .._summary import summary_repr

__all__ = ["ModelUncertainty", "model_uncertainty"]

_G = TypeVar("_G", bound=np.generic)


@dataclass(frozen=True)
class ModelUncertainty:
    """Result of :func:`model_uncertainty`.

    Attributes
    ----------
    frequency_hz:
        The measured frequencies used (within the band), ascending.
    relative_error:
        The smoothed estimate of ``|dG/G|`` (mean over the measurements).
    relative_uncertainty:
        The conservative bound ``|dG/G| + coverage * sqrt(se^2 + spread^2)``.
    inversion_band_hz:
        ``(low, high)``: where the bound stays below 1 from the lowest frequency up (Devasia);
        ``high`` is interpolated between grid points, or the end of the data.
    crosses_one:
        True when the bound reaches 1 inside the data (False: trusted up to the end of the data).
    beats_dc_gain:
        Per frequency: the inverse input is guaranteed better than the DC-gain drive.
    dc_gain_band_hz:
        The longest contiguous range where ``beats_dc_gain`` holds, or None.
    input_edge_hz:
        The last resonance peak of the model within the inversion band (or its -3 dB
        frequency): above it the inverse input grows.
    recommended_cutoff_hz:
        ``min(inversion edge, input edge)``: the smoothing cutoff for the driving waveform.
    reason:
        One line saying why.
    """

    frequency_hz: NDArray[np.float64]
    relative_error: NDArray[np.float64]
    relative_uncertainty: NDArray[np.float64]
    inversion_band_hz: tuple[float, float]
    crosses_one: bool
    beats_dc_gain: NDArray[np.bool_]
    dc_gain_band_hz: tuple[float, float] | None
    input_edge_hz: float
    recommended_cutoff_hz: float
    reason: str

    def __repr__(self) -> str:
        return summary_repr(self)


def _readonly(a: NDArray[_G]) -> NDArray[_G]:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


def _local_quadratic(
    logf: NDArray[np.float64], r: NDArray[np.complex128], sigma: float
) -> tuple[NDArray[np.complex128], NDArray[np.float64]]:
    """Gaussian-kernel local quadratic regression of ``r`` on ``logf`` (octaves).

    Returns the smoothed values and, per point, ``sqrt(sum k^2) / sum k`` (the factor that turns
    the local noise level into the standard error of the smoothed value).
    """
    n = logf.size
    out = np.empty(n, dtype=complex)
    factor = np.empty(n)
    if sigma <= 0:
        return r.astype(complex), np.ones(n)
    lo = np.searchsorted(logf, logf - 3 * sigma, side="left")
    hi = np.searchsorted(logf, logf + 3 * sigma, side="right")
    for i in range(n):
        d = logf[lo[i] : hi[i]] - logf[i]
        k = np.exp(-0.5 * (d / sigma) ** 2)
        deg = min(2, d.size - 1)
        v = np.vander(d / sigma, deg + 1, increasing=True)
        a = v.T @ (v * k[:, None])
        rhs = v.T @ (k * r[lo[i] : hi[i]])
        try:
            coef = np.linalg.solve(a, rhs)
            # the smoothed value is a linear combination l @ r; its noise factor is |l|
            ell = np.linalg.solve(a, np.eye(deg + 1)[:, 0]) @ (v.T * k)
        except np.linalg.LinAlgError:
            coef = np.array([np.sum(k * r[lo[i] : hi[i]]) / np.sum(k)])
            ell = k / np.sum(k)
        out[i] = coef[0]
        factor[i] = float(np.sqrt(np.sum(ell**2)))
    return out, factor


def _local_mean(
    logf: NDArray[np.float64], y: NDArray[np.float64], sigma: float
) -> NDArray[np.float64]:
    if sigma <= 0:
        return y.copy()
    lo = np.searchsorted(logf, logf - 3 * sigma, side="left")
    hi = np.searchsorted(logf, logf + 3 * sigma, side="right")
    out = np.empty_like(y)
    for i in range(logf.size):
        d = logf[lo[i] : hi[i]] - logf[i]
        k = np.exp(-0.5 * (d / sigma) ** 2)
        out[i] = np.sum(k * y[lo[i] : hi[i]]) / np.sum(k)
    return out


def _first_crossing(
    f: NDArray[np.float64], u: NDArray[np.float64], level: float
) -> tuple[float, bool]:
    """First frequency where ``u`` reaches ``level`` (log-linear interpolation), or the end."""
    above = np.nonzero(u >= level)[0]
    if above.size == 0:
        return float(f[-1]), False
    i = int(above[0])
    if i == 0:
        return float(f[0]), True
    t = (level - u[i - 1]) / (u[i] - u[i - 1])
    return float(np.exp(np.log(f[i - 1]) + t * (np.log(f[i]) - np.log(f[i - 1])))), True


def _input_edge(model: ActuatorModel, f_lo: float, f_hi: float) -> tuple[float, str]:
    """The last resonance peak of |G| in [f_lo, f_hi], or the -3 dB frequency."""
    grid = np.geomspace(max(f_lo, 1e-6), f_hi, 8000)
    mag = np.abs(model.frequency_response(grid))
    k0 = abs(model.dc_gain)
    peaks = np.nonzero((mag[1:-1] > mag[:-2]) & (mag[1:-1] >= mag[2:]) & (mag[1:-1] > k0))[0] + 1
    if peaks.size:
        return float(grid[peaks[-1]]), "the last resonance peak"
    if mag[-1] >= k0:  # gain still rising at the edge: the input does not grow before it
        return float(f_hi), "the end of the trusted band"
    below = np.nonzero(mag < k0 / math.sqrt(2))[0]
    if below.size:
        return float(grid[below[0]]), "the model's -3 dB frequency"
    return float(f_hi), "the end of the trusted band"


def model_uncertainty(
    model: ActuatorModel,
    frequency_hz: ArrayLike,
    response: ArrayLike,
    *,
    band_hz: tuple[float, float] | None = None,
    smoothing_octaves: float = 1 / 48,
    coverage: float = 2.0,
) -> ModelUncertainty:
    """Estimate ``|dG/G|`` over frequency from measurements and recommend a smoothing cutoff.

    Parameters
    ----------
    model:
        The model (e.g. :attr:`FitResult.model`).
    frequency_hz:
        Measured frequencies in Hz (positive, distinct).
    response:
        Measured complex response, shape ``(n,)`` or ``(n_measurements, n)``.
    band_hz:
        Use only the measurements in this band (must lie within the data).
    smoothing_octaves:
        Standard deviation of the Gaussian smoothing kernel in octaves (0: no smoothing).
    coverage:
        Multiplier of the standard error and of the spread between measurements in the bound.
    """
    f = np.asarray(frequency_hz, dtype=float)
    h = np.asarray(response, dtype=complex)
    if h.ndim == 1:
        h = h[None, :]
    if f.ndim != 1 or f.size < 3 or h.ndim != 2 or h.shape[1] != f.size:
        raise StickslipError(
            "give frequency_hz as a 1-D array (at least 3 points) and response with one complex "
            "value per frequency (shape (n,) or (n_measurements, n))"
        )
    if not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise StickslipError("frequency_hz must be finite and positive; remove the DC point")
    if not np.all(np.isfinite(h)):
        raise StickslipError("response has NaN or inf values; remove those points")
    if not (math.isfinite(smoothing_octaves) and smoothing_octaves >= 0):
        raise StickslipError("smoothing_octaves must be a non-negative number")
    if not (math.isfinite(coverage) and coverage >= 0):
        raise StickslipError("coverage must be a non-negative number")
    order = np.argsort(f)
    f, h = f[order], h[:, order]
    if np.any(np.diff(f) <= 0):
        raise StickslipError("frequency_hz has repeated frequencies; average or remove them")
    if band_hz is not None:
        lo, hi = float(band_hz[0]), float(band_hz[1])
        if not (0 < lo < hi) or lo < f[0] * (1 - 1e-9) or hi > f[-1] * (1 + 1e-9):
            raise StickslipError(
                f"band {lo:g}-{hi:g} Hz is outside the measured data ({f[0]:g}-{f[-1]:g} Hz); "
                "choose a band within the data"
            )
        keep = (f >= lo) & (f <= hi)
        f, h = f[keep], h[:, keep]
        if f.size < 3:
            raise StickslipError("fewer than 3 measured points in the band; widen band_hz")

    g = model.frequency_response(f)
    logf = np.log2(f)
    smoothed = []
    noise = []
    for row in h:
        r = row / g - 1.0
        rs, fac = _local_quadratic(logf, r, smoothing_octaves)
        if smoothing_octaves > 0:  # Richardson step: the local-quadratic bias scales as h^4
            rs2, _ = _local_quadratic(logf, r, 2 * smoothing_octaves)
            rs = rs + (rs - rs2) / 15.0
        scatter = _local_mean(logf, np.abs(r - rs) ** 2, smoothing_octaves)
        smoothed.append(rs)
        noise.append(np.sqrt(scatter) * fac)
    rs_all = np.array(smoothed)
    mean = rs_all.mean(axis=0)
    k = rs_all.shape[0]
    se = np.sqrt(np.mean(np.array(noise) ** 2, axis=0) / k)
    spread = (
        np.sqrt(np.sum(np.abs(rs_all - mean) ** 2, axis=0) / (k - 1))
        if k > 1
        else np.zeros_like(se)
    )
    estimate = np.abs(mean)
    bound = estimate + coverage * np.sqrt(se**2 + spread**2)

    edge, crosses = _first_crossing(f, bound, 1.0)
    ratio = g / model.dc_gain
    beats = bound * (1 + np.abs(ratio)) < np.abs(1 - ratio)
    dc_band: tuple[float, float] | None = None
    edges = np.flatnonzero(np.diff(np.concatenate([[0], beats.astype(int), [0]])))
    if edges.size:
        runs = edges.reshape(-1, 2)  # [start, stop) of each run where beats holds
        start, stop = runs[int(np.argmax(runs[:, 1] - runs[:, 0]))]
        dc_band = (float(f[start]), float(f[stop - 1]))

    if crosses and edge <= f[0]:
        reason = (
            f"the model error reaches |dG/G| = 1 already at {f[0]:.4g} Hz: do not invert this "
            "model; refit it or use the DC-gain drive"
        )
        return ModelUncertainty(
            _readonly(f),
            _readonly(estimate),
            _readonly(bound),
            (float(f[0]), float(f[0])),
            True,
            _readonly(beats),
            dc_band,
            float(f[0]),
            float(f[0]),
            reason,
        )
    input_edge, what = _input_edge(model, float(f[0]), edge)
    cutoff = min(edge, input_edge)
    trust = (
        f"|dG/G| < 1 up to {edge:.4g} Hz"
        if crosses
        else f"|dG/G| < 1 up to the end of the data at {edge:.4g} Hz"
    )
    if input_edge <= edge:
        reason = (
            f"cutoff {cutoff:.4g} Hz at {what} of the model (the inverse input grows above it); "
            f"the model is trusted below {edge:.4g} Hz ({trust})"
        )
    else:  # pragma: no cover - input_edge is searched within the trusted band
        reason = f"cutoff {cutoff:.4g} Hz where the model stops being trusted ({trust})"
    return ModelUncertainty(
        _readonly(f),
        _readonly(estimate),
        _readonly(bound),
        (float(f[0]), edge),
        crosses,
        _readonly(beats),
        dc_band,
        input_edge,
        cutoff,
        reason,
    )
