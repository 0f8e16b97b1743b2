"""The identification workflow (the paper's Fig. 3): measured response -> fitted models -> report.

:func:`identify` fits the requested (phase-compensated) model and, when pole/zero pairs are fixed
beyond the band, also the lower-order model without them (a minimum-phase magnitude fit, like
the paper's dashed line); it measures the fit errors, estimates the model uncertainty and the
band where inversion is expected to help (Devasia 2002), and recommends the smoothing cutoff.
:func:`write_report` writes ``fit.json`` and a Fig. 3-style ``bode.png``.
"""

from __future__ import annotations

import itertools
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._errors import StickslipError
from .._identify.fit import FitResult, bode_figure, coherence_weight, fit_errors, fit_model
from .._identify.measure import FrequencyResponseData
from .._identify.uncertainty import ModelUncertainty, model_uncertainty
from .._model.model import ActuatorModel
from .._summary import summary_repr


@dataclass(frozen=True)
class Identification:
    """The fits of one measurement and what they say about inverting the model."""

    data: FrequencyResponseData
    fit: FitResult
    lower_order: FitResult | None
    errors: dict[str, Any]
    lower_order_errors: dict[str, Any] | None
    uncertainty: ModelUncertainty
    band_hz: tuple[float, float]

    @property
    def model(self) -> ActuatorModel:
        return self.fit.model

    def summary(self) -> dict[str, Any]:
        u = self.uncertainty
        out: dict[str, Any] = {
            "band_hz": list(self.band_hz),
            "n_points": int(self.fit.n_points),
            "model": {
                "s_unit": self.model.s_unit,
                "gain": self.model.gain,
                "zeros": [[z.real, z.imag] for z in self.model.zeros],
                "poles": [[p.real, p.imag] for p in self.model.poles],
                "dc_gain": self.model.dc_gain,
                "resonances_hz": [r[0] for r in self.model.resonances()],
                "damping_ratios": [r[1] for r in self.model.resonances()],
                "minimum_phase": self.model.is_minimum_phase,
            },
            "fit": {
                "method": self.fit.method,
                "iterations": self.fit.iterations,
                "converged": self.fit.converged,
                "refined": self.fit.refined,
                "starts": self.fit.starts,
                "residual": self.fit.residual,
                "notes": list(self.fit.notes),
            },
            "errors": self.errors,
            "uncertainty": {
                "inversion_band_hz": list(u.inversion_band_hz),
                "crosses_one": bool(u.crosses_one),
                "dc_gain_band_hz": None if u.dc_gain_band_hz is None else list(u.dc_gain_band_hz),
                "recommended_cutoff_hz": u.recommended_cutoff_hz,
                "reason": u.reason,
                "max_relative_uncertainty_in_band": float(np.max(u.relative_uncertainty)),
            },
        }
        if self.lower_order is not None and self.lower_order_errors is not None:
            out["lower_order"] = {
                "poles": self.lower_order.model.order,
                "zeros": int(self.lower_order.model.zeros.size),
                "errors": self.lower_order_errors,
            }
        return out

    def __repr__(self) -> str:
        return summary_repr(self)


def identify(
    data: FrequencyResponseData | Sequence[FrequencyResponseData],
    *,
    n_poles: int,
    n_zeros: int,
    band_hz: tuple[float, float] | None = None,
    fixed_zeros: Sequence[complex] = (),
    fixed_poles: Sequence[complex] = (),
    s_unit: str = "rad/ms",
    method: Literal["sk", "vf"] = "vf",
    weight: Literal["auto", "noise", "coherence", "none"] = "auto",
    minimum_phase: bool = False,
    name: str = "fitted",
) -> Identification:
    """Fit ``data`` and assess the fit (see the module docstring).

    Several measurements on the same frequencies are averaged for the fit, and their spread
    enters the uncertainty estimate. ``weight``: ``"noise"`` weights each point by the inverse
    of the measurement's ``relative_noise`` (smoothed over neighbouring points, floored at a
    tenth of its median), ``"coherence"`` by :func:`coherence_weight`, ``"none"`` equally;
    ``"auto"`` takes the noise when the data have it, else the coherence, else none.
    ``minimum_phase`` constrains the fit to a minimum-phase model (see :func:`fit_model`).
    """
    records = [data] if isinstance(data, FrequencyResponseData) else list(data)
    if not records:
        raise StickslipError("give at least one measurement")
    data = records[0]
    for r in records[1:]:
        if r.frequency_hz.shape != data.frequency_hz.shape or not np.allclose(
            r.frequency_hz, data.frequency_hz, rtol=1e-9
        ):
            raise StickslipError(
                f"measurement {r.source or '?'} has other frequencies than {data.source or '?'}; "
                "several measurements must share one frequency grid"
            )
    stack = np.array([r.response for r in records])
    if len(records) > 1:
        cohs = [r.coherence for r in records if r.coherence is not None]
        coh = np.mean(cohs, axis=0) if len(cohs) == len(records) else None
        noises = [r.relative_noise for r in records if r.relative_noise is not None]
        noise = (
            np.sqrt(np.mean(np.square(noises), axis=0) / len(records))
            if len(noises) == len(records)
            else None
        )
        data = FrequencyResponseData(
            data.frequency_hz,
            stack.mean(axis=0),
            coh,
            data.input_unit,
            data.output_unit,
            source=f"mean of {len(records)} measurements",
            relative_noise=noise,
        )
    if weight not in ("auto", "noise", "coherence", "none"):
        raise StickslipError(
            f"unknown weight {weight!r}; use 'auto', 'noise', 'coherence' or 'none'"
        )
    w = None
    if weight == "noise" and data.relative_noise is None:
        raise StickslipError(
            "weight='noise' needs a relative_noise estimate in the data (estimate a multisine "
            "with its excitation sidecar); use weight='coherence' or 'none'"
        )
    if weight in ("auto", "noise") and data.relative_noise is not None:
        w = noise_weight(data.relative_noise)
    elif weight in ("auto", "coherence") and data.coherence is not None:
        w = coherence_weight(data.coherence)
    common: dict[str, Any] = dict(
        band_hz=band_hz, s_unit=s_unit, input_unit=data.input_unit, output_unit=data.output_unit
    )
    fit = fit_model(
        data.frequency_hz,
        data.response,
        n_poles=n_poles,
        n_zeros=n_zeros,
        weight=w,
        fixed_zeros=fixed_zeros,
        fixed_poles=fixed_poles,
        method=method,
        minimum_phase=minimum_phase,
        name=name,
        **common,
    )
    lower = None
    if fixed_zeros or fixed_poles:
        lower = fit_model(
            data.frequency_hz,
            data.response,
            n_poles=n_poles - len(fixed_poles),
            n_zeros=n_zeros - len(fixed_zeros),
            weight=w,
            method="vf",
            target="magnitude",
            name=f"{name} (lower order)",
            **common,
        )
    band = fit.band_hz
    errors = fit_errors(fit.model, data.frequency_hz, data.response, band_hz=band)
    lower_errors = (
        None
        if lower is None
        else fit_errors(lower.model, data.frequency_hz, data.response, band_hz=band)
    )
    unc = model_uncertainty(
        fit.model, data.frequency_hz, stack if len(records) > 1 else data.response, band_hz=band
    )
    return Identification(
        data, fit, lower, errors, lower_errors, unc, (float(band[0]), float(band[1]))
    )


def noise_weight(relative_noise: ArrayLike, *, width: int = 9) -> NDArray[np.float64]:
    """Fit weights from a measurement's relative noise: ``1 / sigma`` per point, with
    ``sigma`` the running median over ``width`` neighbouring points (an estimate from a few
    periods scatters by tens of per cent; the noise itself varies slowly with frequency),
    floored at a tenth of its median so that no point dominates.

    Parameters
    ----------
    relative_noise:
        Standard deviation of the response relative to its magnitude, per point.
    width:
        Points in the running median (odd).

    Returns
    -------
    numpy.ndarray
        The weights (mean 1).
    """
    rn = np.asarray(relative_noise, dtype=float)
    if rn.ndim != 1 or not np.all(np.isfinite(rn) & (rn >= 0)):
        raise StickslipError("relative_noise must be a 1-D array of finite values >= 0")
    half = max(0, int(width) // 2)
    padded = np.pad(rn, half, mode="edge")
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1)
    sigma = np.median(windows, axis=1)
    floor = 0.1 * float(np.median(sigma))
    if not floor > 0:
        return np.ones_like(rn)
    w = 1.0 / np.maximum(sigma, floor)
    return np.asarray(w / np.mean(w))


def write_report(ident: Identification, out: str | os.PathLike[str]) -> list[str]:
    """``fit.json`` and ``bode.png`` into the (existing, empty or staged) folder ``out``.

    Without matplotlib the figure is skipped with one line on stderr. Returns the names of the
    files written.
    """
    from .._optional import skip_figure

    out = Path(out)
    (out / "fit.json").write_text(json.dumps(ident.summary(), indent=2) + "\n")
    if skip_figure("bode.png"):
        return ["fit.json"]
    models = {"fit": ident.model}
    if ident.lower_order is not None:
        models = {
            "lower-order fit (no fixed pairs)": ident.lower_order.model,
            "phase-compensated fit": ident.model,
        }
    bode_figure(
        out / "bode.png",
        ident.data.frequency_hz,
        ident.data.response,
        models,
        band_hz=ident.band_hz,
        title="Measured response and fitted models (Fig. 3)",
        force=True,
    )
    return ["fit.json", "bode.png"]


def parse_roots(text: str | None, what: str) -> list[complex]:
    """``"-94.248,-94.248"`` or ``"-0.12+2.92j,-0.12-2.92j"`` (in the model's s unit)."""
    if not text:
        return []
    try:
        return [complex(x.strip().replace(" ", "")) for x in text.split(",") if x.strip()]
    except ValueError:
        raise StickslipError(
            f"{what} must be comma-separated numbers such as -94.248 or -0.12+2.92j, got {text!r}"
        ) from None


def synthetic_measurement(
    model: ActuatorModel,
    frequency_hz: ArrayLike,
    *,
    noise: float = 0.01,
    extra_mode_hz: float | None = 4000.0,
    extra_damping: float = 0.02,
    seed: int = 0,
) -> FrequencyResponseData:
    """The response of ``model`` with complex relative noise and, optionally, an unmodeled
    mode above the band (unit DC gain), as a stand-in for an analyzer measurement."""
    f = np.asarray(frequency_hz, dtype=float)
    g = model.frequency_response(f)
    if extra_mode_hz is not None:
        wn = 2 * np.pi * extra_mode_hz
        s = 2j * np.pi * f
        g = g * wn**2 / (s**2 + 2 * extra_damping * wn * s + wn**2)
    rng = np.random.default_rng(seed)
    n = (rng.normal(size=f.size) + 1j * rng.normal(size=f.size)) / np.sqrt(2)
    return FrequencyResponseData(
        f, g * (1 + noise * n), None, model.input_unit, model.output_unit, source="synthetic"
    )


def random_actuator(
    rng: np.random.Generator, *, n_points: int = 600
) -> tuple[ActuatorModel, NDArray[np.float64]]:
    """A random actuator-like model and the frequencies to measure it at (for testing fits).

    Two or three lightly damped modes (damping ratio 0.01-0.05) log-uniform in 100 Hz-10 kHz
    and at least 25 % apart; one or two real poles between the lowest mode and three times the
    highest; relative degree 1-3; an antiresonance (damping 0.01-0.05) between consecutive
    modes with probability 0.8 while zeros remain, the other zeros real and in the left half
    plane, between the lowest mode and five times the highest; DC gain log-uniform in
    0.1-10 um/V; s in rad/ms. The frequencies are ``n_points`` log-spaced from a tenth of the
    lowest mode (at least 10 Hz) to 2.5 times the highest (at most 20 kHz).

    Parameters
    ----------
    rng:
        The random generator (seed it for a reproducible population).
    n_points:
        Number of frequencies.

    Returns
    -------
    tuple
        ``(model, frequency_hz)``.
    """
    n_pairs = int(rng.integers(2, 4))
    while True:
        modes = np.sort(np.exp(rng.uniform(np.log(100.0), np.log(10_000.0), n_pairs)))
        if np.all(modes[1:] / modes[:-1] > 1.25):
            break

    def pair(f_hz: float) -> list[complex]:
        zeta, w = rng.uniform(0.01, 0.05), 2 * np.pi * f_hz / 1e3
        p = complex(-zeta * w, w * np.sqrt(1 - zeta * zeta))
        return [p, p.conjugate()]

    n_real = int(rng.integers(1, 3))
    poles = [q for fm in modes for q in pair(fm)]
    poles += [
        -2 * np.pi * fr / 1e3
        for fr in np.exp(rng.uniform(np.log(modes[0]), np.log(3 * modes[-1]), n_real))
    ]
    m = len(poles) - int(rng.integers(1, 4))
    zeros: list[complex] = []
    for a, b in itertools.pairwise(modes):
        if len(zeros) + 2 > m:
            break
        if rng.uniform() < 0.8:
            zeros += pair(float(np.sqrt(a * b) * np.exp(rng.uniform(-0.05, 0.05))))
    while len(zeros) < m:
        zeros.append(
            -2 * np.pi * np.exp(rng.uniform(np.log(modes[0]), np.log(5 * modes[-1]))) / 1e3
        )
    unit = ActuatorModel.from_zpk(zeros, poles, 1.0, s_unit="rad/ms")
    dc = float(np.exp(rng.uniform(np.log(0.1), np.log(10.0))))
    model = ActuatorModel.from_zpk(
        zeros, poles, dc / unit.dc_gain, s_unit="rad/ms", name="random actuator"
    )
    f = np.geomspace(max(10.0, modes[0] / 10), min(2.5 * modes[-1], 20_000.0), n_points)
    return model, f


__all__ = [
    "Identification",
    "identify",
    "noise_weight",
    "parse_roots",
    "random_actuator",
    "synthetic_measurement",
    "write_report",
]
