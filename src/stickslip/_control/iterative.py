"""Inversion-based iterative control on periodic drives, one harmonic of the period at a time.

Two update laws on the Fourier coefficients of one period (harmonic k at f_k = k / T):

- ``"model"`` (Tien, Zou and Devasia, IEEE TCST 13(6), 2005)::

      U_{i+1}(f_k) = U_i(f_k) + rho G_hat^{-1}(f_k) (Y_d - Y_i)(f_k)

  which, on a linear actuator G, leaves the error ``(1 - rho G / G_hat) E_i``: it converges at
  f_k iff ``|1 - rho G/G_hat| < 1`` (for rho = 1: phase error below 90 deg and magnitude ratio
  below 2 cos(phase error)). The factor is checked per harmonic before the first iteration, with
  a given estimate of the actuator (``estimate``) or a relative uncertainty bound ``|dG/G| <=
  delta`` (``uncertainty``: worst case ``|1 - rho| + rho delta``), and reported.
- ``"model-free"`` (Kim and Zou, IEEE/ASME TMech 2013)::

      U_{i+1}(f_k) = U_i(f_k) + rho (U_i / Y_i)(f_k) (Y_d - Y_i)(f_k)    (rho = 1: U_i Y_d / Y_i)

  on the harmonics where the desired output has content (``|Y_d| >= significance * max |Y_d|``)
  and the measured output is above its noise; elsewhere the ratio ``Y_d / Y_i`` is undefined and
  the model-based law is used (reported as ``fallback_harmonics``).

The first input (iteration 0) is the model inverse (``start="inverse"``) or the DC-gain drive.
Only harmonics up to ``band_hz`` are updated (the rest keep the first input's value).

Convergence is monitored per harmonic: a harmonic whose error grows (beyond the measurement's
noise) for ``freeze_after`` successive iterations, or where the convergence condition fails, is
*frozen*: its input goes back to the value that gave its smallest error (or stays at the first
input) and is not updated again; it is reported with the reason. Input limits are respected by
scaling the update step down until the next input fits (never by clipping, which would put
content outside the iterated harmonics).

The hold (``IterationSettings.hold``): with a DAC's ``"zoh"`` or ``"foh"`` the model's response
in the first input, the convergence check and the model-based update is that of the held model,
H(e^{jwT}) (:mod:`~stickslip._feedforward.held`), so the iteration starts from the exact
inverse of what the DAC plays; ``"cubic"`` (default) keeps the continuous G.

Files (:func:`iterate_step`): a state folder holds ``state.json`` (settings, desired spectrum,
the model file text, every input's and measurement's spectrum, per-iteration errors, frozen
harmonics, the hold, the DAC and format of the code files) and ``input_K.csv``
(``time_s,input``, one period), with a :class:`~stickslip._output.formats.CodeFile` also
``input_K_codes.EXT`` and its sidecar (the period as DAC codes). Every call does one
iteration.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import tomllib
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._actuator.simulate import Hold
from .._errors import InputLimitError, StickslipError
from .._feedforward.core import InputLimits
from .._feedforward.held import check_hold, inversion_response
from .._io import atomic_write_text, write_files_atomically
from .._model.model import ActuatorModel
from .._model.modelfile import model_from_dict, model_to_toml
from .._output.dac import quantize
from .._output.formats import CodeFile
from .._waveform.spectral import Spectrum, sample_series
from .._waveform.waveform import Trajectory

__all__ = [
    "IterationReport",
    "IterationSettings",
    "IterationSetup",
    "IterationState",
    "iterate_step",
    "read_measured",
    "run_iterations",
    "start_iteration",
]

UpdateLaw = Literal["model", "model-free"]
STATE_FILE = "state.json"
_STATE_VERSION = 1


@dataclass(frozen=True)
class IterationSettings:
    """How to iterate.

    law:
        ``"model"`` (Tien-Zou-Devasia) or ``"model-free"`` (Kim-Zou).
    gain:
        The iteration gain rho (0 < rho <= 1 typically; 1 is the plain inverse step).
    band_hz:
        Highest harmonic frequency updated; None: 2.5 times the trajectory's smoothing cutoff (or
        25 harmonics without smoothing), below 0.4 times the sample rate. Wider bands let sensor
        noise through G_hat^-1 into the input (and, through hysteresis, into every harmonic).
    start:
        First input: ``"inverse"`` (the model's periodic inverse) or ``"dc-gain"``.
    significance:
        Model-free law: harmonics with ``|Y_d| < significance * max_k>0 |Y_d|`` use the
        model-based law instead of the ratio.
    freeze_after:
        Successive error growths after which a harmonic is frozen.
    growth_factor, noise_margin, error_floor:
        A growth counts when a harmonic's error exceeds ``growth_factor`` times the previous
        one plus ``noise_margin`` standard deviations of the measurement noise (estimated from
        the spread between the measured periods), and ``error_floor`` times the largest desired
        harmonic (errors below it are at the noise floor). A harmonic whose error has doubled
        since its first measurement (same margins) is frozen too (slow divergence).
    limits:
        Amplifier limits the inputs must respect (the update step is scaled down to fit).
    hold:
        The reconstruction between the input's samples: ``"cubic"`` (default; the continuous
        model's G is inverted) or a DAC's ``"zoh"`` / ``"foh"`` (the held model's response
        H(e^{jwT}) is, in the first input, the convergence check and the model-based update).
    """

    law: UpdateLaw = "model"
    gain: float = 1.0
    band_hz: float | None = None
    start: Literal["inverse", "dc-gain"] = "inverse"
    significance: float = 1e-4
    freeze_after: int = 2
    growth_factor: float = 1.1
    noise_margin: float = 3.0
    error_floor: float = 1e-4
    limits: InputLimits | None = None
    hold: Hold = "cubic"

    def __post_init__(self) -> None:
        check_hold(self.hold)
        if self.law not in ("model", "model-free"):
            raise StickslipError(f"unknown update law {self.law!r}; use 'model' or 'model-free'")
        if not (math.isfinite(self.gain) and 0 < self.gain < 2):
            raise StickslipError(f"iteration gain must be in (0, 2), got {self.gain!r}")
        if self.band_hz is not None and not (math.isfinite(self.band_hz) and self.band_hz > 0):
            raise StickslipError(f"band_hz must be a positive number of Hz, got {self.band_hz!r}")
        if self.start not in ("inverse", "dc-gain"):
            raise StickslipError(f"unknown start {self.start!r}; use 'inverse' or 'dc-gain'")
        if not (0 <= self.significance < 1):
            raise StickslipError(f"significance must be in [0, 1), got {self.significance!r}")
        if isinstance(self.freeze_after, bool) or self.freeze_after < 1:
            raise StickslipError(f"freeze_after must be >= 1, got {self.freeze_after!r}")
        if not (self.noise_margin >= 0):
            raise StickslipError(f"noise_margin must be >= 0, got {self.noise_margin!r}")
        if not (math.isfinite(self.growth_factor) and self.growth_factor >= 1):
            raise StickslipError(f"growth_factor must be >= 1, got {self.growth_factor!r}")
        if not (0 <= self.error_floor < 1):
            raise StickslipError(f"error_floor must be in [0, 1), got {self.error_floor!r}")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["limits"] = None if self.limits is None else asdict(self.limits)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> IterationSettings:
        d = dict(d)
        lim = d.pop("limits", None)
        return cls(**d, limits=None if lim is None else InputLimits(**lim))


@dataclass(frozen=True)
class IterationReport:
    """What one iteration did.

    ``iteration`` is the index of the input just written (0 for the first). The errors are those
    of the measurement just read (None for the first input): ``max_error`` and ``rms_error`` in
    the output unit over the averaged period, ``harmonic_error`` per iterated harmonic.
    ``newly_frozen`` / ``frozen`` map harmonic index -> reason. ``condition_failed`` lists the
    harmonics where the convergence condition fails. ``step_scale`` < 1 when the update was
    scaled down to respect the input limits.
    """

    iteration: int
    input_file: Path | None
    max_error: float | None
    rms_error: float | None
    harmonic_error: NDArray[np.float64] | None
    newly_frozen: dict[int, str]
    frozen: dict[int, str]
    condition_failed: tuple[int, ...]
    frozen_bands_hz: tuple[tuple[float, float], ...]
    fallback_harmonics: tuple[int, ...]
    step_scale: float
    unit: str

    def summary(self) -> str:
        """One line for a terminal."""
        parts = [f"input {self.iteration}"]
        if self.input_file is not None:
            parts[0] += f" -> {self.input_file}"
        if self.max_error is not None:
            parts.append(
                f"measured max error {self.max_error:.4g} {self.unit}, "
                f"rms {self.rms_error:.4g} {self.unit}"
            )
        if self.frozen:
            bands = ", ".join(
                f"{lo:g} Hz" if lo == hi else f"{lo:g}-{hi:g} Hz" for lo, hi in self.frozen_bands_hz
            )
            parts.append(f"frozen harmonics at {bands}")
        if self.newly_frozen:
            parts.append(f"{len(self.newly_frozen)} newly frozen")
        if self.step_scale < 1:
            parts.append(f"step scaled by {self.step_scale:.3g} to respect the input limits")
        return "; ".join(parts)


def _bands(freqs: list[float], df: float) -> tuple[tuple[float, float], ...]:
    out: list[tuple[float, float]] = []
    for f in sorted(freqs):
        if out and abs(f - out[-1][1] - df) < 1e-6 * df:
            out[-1] = (out[-1][0], f)
        else:
            out.append((f, f))
    return tuple(out)


# ---------------------------------------------------------------------------- state
def _c2j(a: NDArray[np.complex128]) -> dict[str, list[float]]:
    return {"re": [float(x) for x in a.real], "im": [float(x) for x in a.imag]}


def _j2c(d: dict[str, list[float]]) -> NDArray[np.complex128]:
    return np.asarray(d["re"], dtype=float) + 1j * np.asarray(d["im"], dtype=float)


def _bad_state(source: str, what: str) -> StickslipError:
    return StickslipError(
        f"{source} is not a valid iteration state: {what}; restore the file or start a new run "
        "in an empty folder"
    )


def _coefficients(d: Any, source: str, key: str) -> NDArray[np.complex128]:
    """Fourier coefficients from ``{"re": [...], "im": [...]}``: equal lengths, finite."""
    if not isinstance(d, dict):
        raise _bad_state(source, f"{key} is not an object with re and im")
    re, im = np.asarray(d["re"], dtype=float), np.asarray(d["im"], dtype=float)
    if re.ndim != 1 or re.shape != im.shape:
        raise _bad_state(source, f"{key} has re and im of different lengths")
    if not (np.all(np.isfinite(re)) and np.all(np.isfinite(im))):
        raise _bad_state(source, f"{key} holds a non-finite number")
    return re + 1j * im


@dataclass(eq=False)
class IterationState:
    """The whole history of an iterative-control run (serializable to JSON).

    ``desired`` are the Fourier coefficients Y_d (k = 0..K, one period ``period_s``);
    ``inputs[i]`` the coefficients of input i; ``measured[i]`` those of the averaged response to
    input i, with ``noise[i]`` the standard deviation of each coefficient (0 when one period was
    measured). ``condition`` is the per-harmonic factor |1 - rho G/G_hat| (NaN: not checked).
    """

    settings: IterationSettings
    model_text: str
    period_s: float
    sample_rate_hz: float
    n_samples: int
    desired: NDArray[np.complex128]
    band: int  # harmonics 0..band are iterated
    condition: NDArray[np.float64]
    condition_source: str
    trajectory_settings: dict[str, Any] = field(default_factory=dict)
    inputs: list[NDArray[np.complex128]] = field(default_factory=list)
    measured: list[NDArray[np.complex128]] = field(default_factory=list)
    noise: list[NDArray[np.float64]] = field(default_factory=list)
    errors: list[dict[str, float]] = field(default_factory=list)
    frozen: dict[int, dict[str, Any]] = field(default_factory=dict)
    step_scales: list[float] = field(default_factory=list)
    measured_files: list[dict[str, Any]] = field(default_factory=list)
    code_file: CodeFile | None = None
    _model: ActuatorModel | None = field(default=None, repr=False)

    # ------------------------------------------------------------------ facts
    @property
    def model(self) -> ActuatorModel:
        if self._model is None:
            self._model = model_from_dict(tomllib.loads(self.model_text), source="iteration state")
        return self._model

    @property
    def iteration(self) -> int:
        """Index of the latest input."""
        return len(self.inputs) - 1

    @property
    def frequencies_hz(self) -> NDArray[np.float64]:
        return np.arange(self.desired.size) / self.period_s

    @property
    def unit(self) -> str:
        return self.model.output_unit

    def input_samples(self, iteration: int | None = None) -> NDArray[np.float64]:
        """One period of samples of input ``iteration`` (default: the latest)."""
        i = self.iteration if iteration is None else iteration
        return _samples(self.inputs[i], self.period_s, self.sample_rate_hz, self.n_samples)

    def desired_samples(self) -> NDArray[np.float64]:
        return _samples(self.desired, self.period_s, self.sample_rate_hz, self.n_samples)

    def harmonic_errors(self) -> NDArray[np.float64]:
        """|Y_d - Y_i| per iterated harmonic, one row per measurement."""
        b = self.band + 1
        if not self.measured:
            return np.zeros((0, b))
        return np.array([np.abs(self.desired[:b] - y[:b]) for y in self.measured])

    # ------------------------------------------------------------------ JSON
    def to_json(self) -> str:
        data = {
            "version": _STATE_VERSION,
            "kind": "stickslip iterative control",
            "settings": self.settings.to_dict(),
            "model_text": self.model_text,
            "period_s": self.period_s,
            "sample_rate_hz": self.sample_rate_hz,
            "n_samples": self.n_samples,
            "unit": self.unit,
            "trajectory": self.trajectory_settings,
            "desired": _c2j(self.desired),
            "band": self.band,
            "band_hz": self.band / self.period_s,
            "condition": {
                "source": self.condition_source,
                "factor": [None if not math.isfinite(x) else float(x) for x in self.condition],
            },
            "inputs": [_c2j(u) for u in self.inputs],
            "input_files": [f"input_{i}.csv" for i in range(len(self.inputs))],
            "step_scales": self.step_scales,
            "measured": [_c2j(y) for y in self.measured],
            "noise": [[float(x) for x in s] for s in self.noise],
            "measured_files": self.measured_files,
            "code_file": None if self.code_file is None else self.code_file.to_dict(),
            "errors": self.errors,
            "frozen": {str(k): v for k, v in sorted(self.frozen.items())},
        }
        return json.dumps(data, indent=1) + "\n"

    @classmethod
    def from_json(cls, text: str, *, source: str = "iteration state") -> IterationState:
        """Read a state written by :meth:`to_json`, checked as a whole (types, lengths,
        finiteness, the model text) so that a damaged file is refused in one line naming what
        is wrong, never used."""
        try:
            d = json.loads(text)
        except (ValueError, RecursionError) as exc:
            raise _bad_state(source, f"it is not JSON ({exc})") from None
        if not isinstance(d, dict):
            raise _bad_state(source, "it is not a JSON object")
        if d.get("version") != _STATE_VERSION:
            raise StickslipError(
                f"{source} has version {d.get('version')!r}, not {_STATE_VERSION}; "
                "start a new run in an empty folder"
            )
        try:
            state = cls._from_dict(d, source)
        except StickslipError:
            raise
        except (KeyError, TypeError, ValueError, AttributeError, OverflowError) as exc:
            what = f"key {exc.args[0]!r} is missing" if isinstance(exc, KeyError) else str(exc)
            raise _bad_state(source, what) from None
        return state

    @classmethod
    def _from_dict(cls, d: dict[str, Any], source: str) -> IterationState:
        def number(key: str, *, positive: bool = True) -> float:
            v = d[key]
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise _bad_state(source, f"{key} is not a finite number ({v!r})")
            if positive and v <= 0:
                raise _bad_state(source, f"{key} must be positive, got {v!r}")
            return float(v)

        period, fs = number("period_s"), number("sample_rate_hz")
        n = d["n_samples"]
        if isinstance(n, bool) or not isinstance(n, int) or n < 8:
            raise _bad_state(source, f"n_samples must be a whole number >= 8, got {n!r}")
        if abs(n - period * fs) > 1e-6 * period * fs:
            raise _bad_state(
                source, f"n_samples {n} does not match period_s x sample_rate_hz {period * fs:.6g}"
            )
        desired = _coefficients(d["desired"], source, "desired")
        kk = desired.size
        if kk < 2 or kk > n // 2 + 1:
            raise _bad_state(source, f"desired has {kk} harmonics, not 2..{n // 2 + 1}")
        band = d["band"]
        if isinstance(band, bool) or not isinstance(band, int) or not (0 <= band < kk):
            raise _bad_state(source, f"band must be a harmonic index in 0..{kk - 1}, got {band!r}")

        def series(key: str) -> list[NDArray[np.complex128]]:
            items = d[key]
            if not isinstance(items, list):
                raise _bad_state(source, f"{key} is not a list")
            out = [_coefficients(x, source, f"{key}[{i}]") for i, x in enumerate(items)]
            for i, x in enumerate(out):
                if x.size != kk:
                    raise _bad_state(source, f"{key}[{i}] has {x.size} harmonics, not {kk}")
            return out

        inputs, measured = series("inputs"), series("measured")
        if not inputs:
            raise _bad_state(source, "inputs is empty (a run has at least its first input)")
        if len(measured) != len(inputs) - 1:
            raise _bad_state(
                source, f"{len(measured)} measurements for {len(inputs)} inputs (need one fewer)"
            )
        noise = [np.asarray(s, dtype=float) for s in d["noise"]]
        if len(noise) != len(measured) or any(
            s.shape != (kk,) or not np.all(np.isfinite(s)) or np.any(s < 0) for s in noise
        ):
            raise _bad_state(source, f"noise needs {len(measured)} lists of {kk} numbers >= 0")
        factor = d["condition"]["factor"]
        condition = np.array([math.nan if x is None else float(x) for x in factor])
        if condition.size != band + 1:
            raise _bad_state(source, f"condition has {condition.size} factors, not {band + 1}")
        scales = [float(x) for x in d["step_scales"]]
        if len(scales) != len(inputs) or not all(0.0 <= x <= 1.0 for x in scales):
            raise _bad_state(source, f"step_scales needs {len(inputs)} numbers in [0, 1]")
        frozen = {int(k): dict(v) for k, v in d["frozen"].items()}
        if any(not (0 <= k <= band) for k in frozen):
            raise _bad_state(source, f"frozen names a harmonic outside 0..{band}")
        errors = list(d["errors"])
        if len(errors) != len(measured) or not all(isinstance(e, dict) for e in errors):
            raise _bad_state(source, f"errors needs {len(measured)} entries")
        model_text = d["model_text"]
        if not isinstance(model_text, str):
            raise _bad_state(source, "model_text is not text")
        try:
            model = model_from_dict(tomllib.loads(model_text), source=f"{source} model_text")
        except tomllib.TOMLDecodeError as exc:
            raise _bad_state(source, f"model_text is not a TOML model file ({exc})") from None
        cf = d.get("code_file")
        try:
            code_file = None if cf is None else CodeFile.from_dict(cf)
        except (KeyError, TypeError, ValueError) as exc:
            raise _bad_state(source, f"code_file is not a DAC and format ({exc})") from None
        files = d.get("measured_files", [])
        if not isinstance(files, list) or not all(isinstance(f, dict) for f in files):
            raise _bad_state(source, "measured_files is not a list of records")
        return cls(
            settings=IterationSettings.from_dict(d["settings"]),
            model_text=model_text,
            period_s=period,
            sample_rate_hz=fs,
            n_samples=n,
            desired=desired,
            band=band,
            condition=condition,
            condition_source=str(d["condition"]["source"]),
            trajectory_settings=dict(d.get("trajectory", {})),
            inputs=inputs,
            measured=measured,
            noise=noise,
            errors=errors,
            frozen=frozen,
            step_scales=scales,
            measured_files=files,
            code_file=code_file,
            _model=model,
        )

    # ------------------------------------------------------------------ one iteration
    def update(self, y_period: ArrayLike, noise_std: ArrayLike | None = None) -> IterationReport:
        """Take the averaged measured period of the response to the latest input; append the
        next input. ``noise_std``: standard deviation of each measured coefficient (k = 0..K)."""
        y = np.asarray(y_period, dtype=float).ravel()
        if y.size != self.n_samples:
            raise StickslipError(
                f"a measured period must have {self.n_samples} samples, got {y.size}"
            )
        if not np.all(np.isfinite(y)):
            raise StickslipError("the measured output has non-finite samples; remove NaN/inf")
        kk = self.desired.size
        ym = np.fft.rfft(y)[:kk] / self.n_samples
        sig = np.zeros(kk) if noise_std is None else np.asarray(noise_std, float).ravel()[:kk]
        yd_t = self.desired_samples()
        e_t = y - yd_t
        b = self.band + 1
        self.measured.append(ym)
        self.noise.append(sig)
        self.errors.append(
            {
                "iteration": self.iteration,
                "max_error": float(np.max(np.abs(e_t))),
                "rms_error": float(np.sqrt(np.mean(e_t**2))),
                "band_error": float(np.sqrt(np.sum(np.abs(self.desired[:b] - ym[:b]) ** 2))),
            }
        )
        newly = self._monitor()
        u_old = self.inputs[-1]
        u_new, fallback = self._proposal()
        scale = self._fit_limits(u_old, u_new)
        self.inputs.append(u_old + scale * (u_new - u_old))
        self.step_scales.append(scale)
        err = self.errors[-1]
        return self._report(newly, fallback, scale, err["max_error"], err["rms_error"])

    def _monitor(self) -> dict[int, str]:
        """Freeze harmonics whose error grew for ``freeze_after`` successive iterations (or
        doubled since the first measurement)."""
        s = self.settings
        h = self.harmonic_errors()  # (n_measured, band+1)
        newly: dict[int, str] = {}
        m = h.shape[0]
        if m < 2:
            return newly
        ref = float(np.max(np.abs(self.desired[1:]))) if self.desired.size > 1 else 0.0
        floor = max(s.error_floor * ref, 1e-9 * max(ref, abs(self.desired[0])))
        sig = np.array([n[: self.band + 1] for n in self.noise])
        for k in range(self.band + 1):
            if k in self.frozen:
                continue

            def above(j: int, i: int, factor: float, k: int = k) -> bool:
                margin = s.noise_margin * math.hypot(sig[j, k], sig[i, k])
                return bool(h[j, k] > factor * h[i, k] + margin and h[j, k] > floor)

            reason = ""
            if m > s.freeze_after and all(
                above(j, j - 1, s.growth_factor) for j in range(m - s.freeze_after, m)
            ):
                seq = " -> ".join(f"{x:.3g}" for x in h[m - s.freeze_after - 1 :, k])
                reason = (
                    f"error grew for {s.freeze_after} successive iterations ({seq} {self.unit})"
                )
            elif above(m - 1, 0, 2.0):
                reason = (
                    f"error doubled since the first measurement ({h[0, k]:.3g} -> "
                    f"{h[m - 1, k]:.3g} {self.unit})"
                )
            if reason:
                best = int(np.argmin(h[:, k]))
                reason += f"; input kept at iteration {best}'s"
                self.frozen[k] = {
                    "iteration": self.iteration,
                    "frequency_hz": k / self.period_s,
                    "reason": reason,
                    "kept_input_of": best,
                }
                self.inputs[-1] = self.inputs[-1].copy()
                self.inputs[-1][k] = self.inputs[best][k]
                newly[k] = reason
        return newly

    def _proposal(self) -> tuple[NDArray[np.complex128], tuple[int, ...]]:
        s = self.settings
        b = self.band + 1
        u = self.inputs[-1].copy()
        ym = self.measured[-1]
        sig = self.noise[-1]
        e = self.desired[:b] - ym[:b]
        ghat = inversion_response(
            self.model, self.frequencies_hz[:b], self.sample_rate_hz, self.settings.hold
        )
        step = s.gain * e / ghat
        fallback: list[int] = []
        if s.law == "model-free":
            yd = np.abs(self.desired[:b])
            ref = float(np.max(yd[1:])) if b > 1 else float(yd[0])
            ok = (yd >= s.significance * ref) & (np.abs(ym[:b]) > 10 * sig[:b]) & (ym[:b] != 0)
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(ok, u[:b] / np.where(ok, ym[:b], 1.0), 0.0)
            step = np.where(ok, s.gain * ratio * e, step)
            fallback = [k for k in range(b) if not ok[k] and k not in self.frozen]
        for k in range(b):
            if k not in self.frozen:
                u[k] = u[k] + step[k]
        u[0] = u[0].real
        return u, tuple(fallback)

    def _fit_limits(self, u_old: NDArray[np.complex128], u_new: NDArray[np.complex128]) -> float:
        lim = self.settings.limits
        if lim is None:
            return 1.0
        a = _samples(u_old, self.period_s, self.sample_rate_hz, self.n_samples)
        d = _samples(u_new, self.period_s, self.sample_rate_hz, self.n_samples) - a
        fs = self.sample_rate_hz

        def fits(x: float) -> bool:
            v = a + x * d
            if np.any(v > lim.high) or np.any(v < lim.low):
                return False
            if lim.slew_per_s is not None:
                dv = np.diff(np.concatenate([v, v[:1]])) * fs
                return bool(np.all(np.abs(dv) <= lim.slew_per_s))
            return True

        if fits(1.0):
            return 1.0
        if not fits(0.0):
            return 0.0
        lo, hi = 0.0, 1.0
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if fits(mid) else (lo, mid)
        return lo

    def _report(
        self,
        newly: dict[int, str],
        fallback: tuple[int, ...],
        scale: float,
        max_error: float | None,
        rms_error: float | None,
        input_file: Path | None = None,
    ) -> IterationReport:
        df = 1.0 / self.period_s
        herr = self.harmonic_errors()
        return IterationReport(
            iteration=self.iteration,
            input_file=input_file,
            max_error=max_error,
            rms_error=rms_error,
            harmonic_error=herr[-1] if herr.shape[0] else None,
            newly_frozen=newly,
            frozen={k: str(v["reason"]) for k, v in sorted(self.frozen.items())},
            condition_failed=tuple(int(k) for k in np.nonzero(self.condition >= 1.0)[0]),
            frozen_bands_hz=_bands([k * df for k in self.frozen], df),
            fallback_harmonics=fallback,
            step_scale=scale,
            unit=self.unit,
        )


def _samples(
    coeffs: NDArray[np.complex128], period_s: float, fs: float, n: int
) -> NDArray[np.float64]:
    return np.asarray(sample_series(Spectrum(period_s, coeffs), fs, n)[0])


# ---------------------------------------------------------------------------- start
def _default_band(traj: Trajectory, n_harm: int) -> float:
    sm = traj.settings.get("smoothing", {})
    if sm.get("kind", "none") != "none":
        top = 2.5 * float(sm["cutoff_hz"])
    else:
        top = 25.0 * traj.frequency_hz
    return min(top, 0.4 * traj.sample_rate_hz, n_harm * traj.frequency_hz)


def _condition(
    model: ActuatorModel,
    f: NDArray[np.float64],
    rho: float,
    law: UpdateLaw,
    estimate: ActuatorModel | Callable[[NDArray[np.float64]], ArrayLike] | None,
    uncertainty: Any,
    sample_rate_hz: float,
    hold: Hold,
) -> tuple[NDArray[np.float64], str]:
    if law == "model-free":
        # exact on a linear actuator: the error is multiplied by |1 - rho| per iteration
        return np.full(f.size, abs(1 - rho)), "model-free law on a linear actuator"
    ghat = inversion_response(model, f, sample_rate_hz, hold)
    if estimate is not None:
        g = (
            inversion_response(estimate, f, sample_rate_hz, hold)
            if isinstance(estimate, ActuatorModel)
            else np.asarray(estimate(f), dtype=complex)
        )
        return np.asarray(np.abs(1 - rho * g / ghat)), "estimate"
    if uncertainty is not None:
        if hasattr(uncertainty, "relative_uncertainty"):
            fu = np.asarray(uncertainty.frequency_hz, float)
            du = np.asarray(uncertainty.relative_uncertainty, float)
        else:
            fu, du = (np.asarray(x, float) for x in uncertainty)
        order = np.argsort(fu)
        fu, du = fu[order], du[order]
        inside = (f >= fu[0]) & (f <= fu[-1])
        delta = np.interp(f, fu, du)
        q = np.where(inside, abs(1 - rho) + rho * delta, np.nan)
        return np.asarray(q), "uncertainty bound |1 - rho| + rho |dG/G|"
    return np.full(f.size, np.nan), "not checked (give an estimate or an uncertainty)"


def start_iteration(
    model: ActuatorModel,
    trajectory: Trajectory,
    settings: IterationSettings | None = None,
    *,
    estimate: ActuatorModel | Callable[[NDArray[np.float64]], ArrayLike] | None = None,
    uncertainty: Any = None,
    model_text: str | None = None,
) -> tuple[IterationState, IterationReport]:
    """The state of a new run and its first input (iteration 0).

    ``estimate``: the actuator as best known (a model, or a function of frequency in Hz giving
    its complex response) to check the convergence condition; or ``uncertainty``: a
    :class:`ModelUncertainty` or ``(frequency_hz, relative_bound)``. Harmonics where the
    condition fails are frozen at the first input from the start.
    """
    s = IterationSettings() if settings is None else settings
    if not trajectory.periodic:
        raise StickslipError(
            "iterative control needs a periodic trajectory; build it with periodic_trajectory"
        )
    if trajectory.unit != model.output_unit:
        raise StickslipError(
            f"trajectory is in {trajectory.unit} but the model's output is in "
            f"{model.output_unit}; give the amplitude in {model.output_unit}"
        )
    fs = trajectory.sample_rate_hz
    period = trajectory.spectrum.period_s
    n = round(period * fs)
    if n < 8 or abs(n - period * fs) > 1e-6 * period * fs:
        raise StickslipError(
            f"one period ({period:.6g} s) is not a whole number of samples at {fs:g} Hz; choose a "
            "sample rate that is a whole multiple of the driving frequency"
        )
    desired = np.array(trajectory.spectrum.coefficients, dtype=complex)
    f = np.arange(desired.size) / period
    band_hz = s.band_hz if s.band_hz is not None else _default_band(trajectory, desired.size - 1)
    band = int(min(desired.size - 1, math.floor(band_hz * period + 1e-9)))
    g = inversion_response(model, f, fs, s.hold)
    u0 = desired / model.dc_gain if s.start == "dc-gain" else desired / g
    if model_text is None:
        model_text = model_to_toml(model)
    else:
        try:
            parsed = model_from_dict(tomllib.loads(model_text), source="model file text")
        except tomllib.TOMLDecodeError as exc:
            raise StickslipError(f"the model file text is not valid TOML: {exc}") from None
        probe = np.array([0.0, 10.0, 100.0, 1000.0])
        if not np.allclose(
            parsed.frequency_response(probe), model.frequency_response(probe), rtol=1e-9
        ):
            raise StickslipError(
                "the model file text does not describe the model given; pass the text of the "
                "file the model was loaded from"
            )
    cond, source = _condition(
        model, f[: band + 1], s.gain, s.law, estimate, uncertainty, fs, s.hold
    )
    state = IterationState(
        settings=s,
        model_text=model_text,
        period_s=period,
        sample_rate_hz=fs,
        n_samples=n,
        desired=desired,
        band=band,
        condition=cond,
        condition_source=source,
        trajectory_settings=dict(trajectory.settings),
        _model=model,
    )
    state.inputs.append(np.asarray(u0, dtype=complex))
    state.step_scales.append(1.0)
    for kf in np.nonzero(cond >= 1.0)[0]:
        state.frozen[int(kf)] = {
            "iteration": 0,
            "frequency_hz": float(kf / period),
            "reason": f"convergence condition fails: |1 - rho G/G_hat| = {cond[kf]:.3g} >= 1 "
            f"({source}); input kept at the first input's",
            "kept_input_of": 0,
        }
    if s.limits is not None:
        u = state.input_samples(0)
        over = np.maximum(u - s.limits.high, s.limits.low - u)
        if np.max(over) > 0:
            k = int(np.argmax(over))
            raise InputLimitError(
                f"the first input reaches {u[k]:.4g} {model.input_unit}, outside the amplifier "
                f"range [{s.limits.low:g}, {s.limits.high:g}]; lower the amplitude or raise the "
                "range",
                size=float(over[k]),
                time_s=k / fs,
            )
    return state, state._report({}, (), 1.0, None, None)


def run_iterations(
    state: IterationState,
    respond: Callable[[NDArray[np.float64]], ArrayLike],
    iterations: int,
    *,
    periods: int = 1,
) -> list[IterationReport]:
    """Iterate in memory: ``respond(u_period)`` returns ``periods`` measured periods."""
    reports = []
    for _ in range(iterations):
        y = np.asarray(respond(state.input_samples()), dtype=float).ravel()
        y_avg, sig = average_periods(y, state.n_samples, len(state.desired))
        reports.append(state.update(y_avg, sig))
    return reports


def average_periods(
    y: NDArray[np.float64], n: int, n_coeffs: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Mean period of a record of whole periods, and the std of each mean coefficient."""
    m = y.size // n
    per = y[: m * n].reshape(m, n)
    mean = per.mean(axis=0)
    if m < 2:
        return mean, np.zeros(n_coeffs)
    c = np.fft.rfft(per, axis=1)[:, :n_coeffs] / n
    sd = np.sqrt(np.sum(np.abs(c - c.mean(axis=0)) ** 2, axis=0) / (m - 1)) / math.sqrt(m)
    return mean, sd


# ---------------------------------------------------------------------------- files
@dataclass(frozen=True)
class IterationSetup:
    """What an init call needs: the model (and its file text, kept verbatim in the state), the
    desired periodic trajectory, the settings and optionally an estimate or uncertainty for the
    convergence check (see :func:`start_iteration`)."""

    model: ActuatorModel
    trajectory: Trajectory
    settings: IterationSettings = field(default_factory=IterationSettings)
    estimate: ActuatorModel | None = None
    uncertainty: Any = None
    model_text: str | None = None
    code_file: CodeFile | None = None


def _within_dac(limits: InputLimits | None, code_file: CodeFile | None) -> InputLimits | None:
    """The amplifier limits narrowed to the inputs the DAC can play (through the gain)."""
    if code_file is None:
        return limits
    lo, hi = code_file.dac.input_range()
    if limits is None:
        return InputLimits(lo, hi)
    return replace(limits, low=max(limits.low, lo), high=min(limits.high, hi))


def _code_path(d: Path, i: int, code_file: CodeFile) -> Path:
    return d / f"input_{i}_codes{code_file.extension}"


def _input_files(state: IterationState, i: int, d: Path) -> dict[Path, bytes]:
    """``input_i.csv`` and, with the state's code file, ``input_i_codes.EXT`` and its sidecar."""
    files = {d / f"input_{i}.csv": _input_csv(state, i).encode()}
    cf = state.code_file
    if cf is not None:
        u = state.input_samples(i)
        q = quantize(u, cf.dac)
        files.update(
            cf.files(
                _code_path(d, i, cf),
                codes=q.codes,
                played=q.played,
                desired=state.desired_samples(),
                sample_rate_hz=state.sample_rate_hz,
                frequency_hz=1.0 / state.period_s,
                hold=state.settings.hold,
                extra={
                    "command": "iterate",
                    "iteration": i,
                    "state": STATE_FILE,
                    "input_csv": f"input_{i}.csv",
                    "results": {"quantization_max_input_error": q.max_error},
                },
            )
        )
    return files


def _input_csv(state: IterationState, i: int) -> str:
    u = state.input_samples(i)
    t = np.arange(u.size) / state.sample_rate_hz
    buf = io.StringIO()
    buf.write("time_s,input\n")
    for ti, ui in zip(t, u, strict=True):
        buf.write(f"{ti:.10g},{ui:.12g}\n")
    return buf.getvalue()


def read_measured(
    path: str | os.PathLike[str], n_samples: int, sample_rate_hz: float
) -> tuple[NDArray[np.float64], int]:
    """Read ``time_s,output`` (whole periods at the input's rate); returns (samples, periods)
    with the record rotated so that its first sample is at the start of an input period."""
    p = Path(path)
    if not p.is_file():
        raise StickslipError(f"measured file {p} not found; give the CSV with time_s,output")
    try:
        with p.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except UnicodeDecodeError:
        raise StickslipError(f"measured file {p} is not a text CSV; write time_s,output") from None
    rows = [r for r in rows if r and not r[0].lstrip().startswith("#")]
    if not rows:
        raise StickslipError(f"measured file {p} is empty; write a header time_s,output and data")
    header = [h.strip() for h in rows[0]]
    if "time_s" not in header or "output" not in header:
        raise StickslipError(
            f"measured file {p} needs the columns time_s,output (got {','.join(header)}); "
            "rename its columns"
        )
    it, io_ = header.index("time_s"), header.index("output")
    try:
        data = np.array([[float(r[it]), float(r[io_])] for r in rows[1:]], dtype=float)
    except (ValueError, IndexError):
        raise StickslipError(
            f"measured file {p} has a row that is not two numbers time_s,output; fix or remove it"
        ) from None
    if data.shape[0] < 2 or not np.all(np.isfinite(data)):
        raise StickslipError(
            f"measured file {p} needs at least one period of finite samples ({n_samples})"
        )
    t, y = data[:, 0], data[:, 1]
    dt = np.diff(t)
    want = 1.0 / sample_rate_hz
    if np.any(np.abs(dt - want) > 1e-6 * want + 1e-9 * np.abs(t[1:])):
        rate = 1.0 / float(np.median(dt)) if np.median(dt) > 0 else float("nan")
        raise StickslipError(
            f"measured file {p} is sampled at {rate:.6g} Hz (or unevenly), not at the input's "
            f"{sample_rate_hz:.6g} Hz; record at the input's sample rate"
        )
    if y.size % n_samples:
        raise StickslipError(
            f"measured file {p} has {y.size} samples, not a whole number of input periods of "
            f"{n_samples} samples; record whole periods (e.g. "
            f"{n_samples * max(1, y.size // n_samples)})"
        )
    offset = t[0] * sample_rate_hz
    if abs(offset - round(offset)) > 1e-3:
        raise StickslipError(
            f"measured file {p} starts at t = {t[0]:.9g} s, between input samples; record on the "
            "input's sample clock"
        )
    shift = round(offset) % n_samples
    if shift:  # y[j] is at input phase (shift + j) mod n
        y = np.roll(y, shift)
    return y, y.size // n_samples


def iterate_step(
    state_dir: str | os.PathLike[str],
    measured_csv: str | os.PathLike[str] | None = None,
    *,
    init: IterationSetup | None = None,
    force: bool = False,
) -> IterationReport:
    """One iteration through files (the ``stickslip iterate`` command).

    With ``init`` (and no measured file): start a run in ``state_dir`` (created if missing, must
    not hold a run; an ``input_0.csv`` there is replaced only with ``force``), write
    ``input_0.csv`` and ``state.json``. With ``measured_csv``: read the
    response measured to the latest input, write ``input_{K+1}.csv`` and update the state.
    With the setup's ``code_file`` (kept in the state), each input is also written as DAC
    codes, ``input_K_codes.EXT`` with its sidecar ``input_K_codes.EXT.json`` (one period: a
    loop that closes seamlessly), and the amplifier limits are narrowed to what the DAC plays.
    Files are written atomically; the state is written last, so an interrupted call can simply
    be repeated.
    """
    d = Path(state_dir)
    sp = d / STATE_FILE
    if init is not None:
        if measured_csv is not None:
            raise StickslipError(
                "give either init settings (to start) or --measured (to iterate), not both"
            )
        if sp.exists():
            raise StickslipError(
                f"{d} already holds an iteration run ({sp}); continue it with --measured, or "
                "choose an empty --state folder"
            )
        if d.exists() and not d.is_dir():
            raise StickslipError(f"{d} is not a folder; choose a folder for --state")
        if not d.absolute().parent.exists():
            raise StickslipError(f"folder {d.absolute().parent} does not exist; create it first")
        firsts = [d / "input_0.csv"]
        if init.code_file is not None:
            firsts.append(_code_path(d, 0, init.code_file))
        for first in firsts:
            if first.exists() and not force:
                raise StickslipError(
                    f"{first} already exists; pass --force to overwrite it, or choose an "
                    "empty --state folder"
                )
        settings = replace(init.settings, limits=_within_dac(init.settings.limits, init.code_file))
        state, rep = start_iteration(
            init.model,
            init.trajectory,
            settings,
            estimate=init.estimate,
            uncertainty=init.uncertainty,
            model_text=init.model_text,
        )
        state.code_file = init.code_file
        files = _input_files(state, 0, d)  # quantized (and checked) before anything is written
        d.mkdir(exist_ok=True)
        write_files_atomically(files, force=True)
        atomic_write_text(sp, state.to_json(), force=True)
        return _with_file(rep, d / "input_0.csv")
    if not sp.is_file():
        raise StickslipError(
            f"{d} holds no iteration run ({STATE_FILE} missing); start one first (without "
            "--measured, with the model and waveform options)"
        )
    if measured_csv is None:
        raise StickslipError(
            f"{d} already holds a run at input {_peek_iteration(sp)}; pass --measured y.csv with "
            "the response to that input"
        )
    state = IterationState.from_json(sp.read_text(encoding="utf-8"), source=str(sp))
    y, m = read_measured(measured_csv, state.n_samples, state.sample_rate_hz)
    y_avg, sig = average_periods(y, state.n_samples, len(state.desired))
    # a measurement is recognised by its numbers, not its bytes (a file saved again with other
    # line ends or number formats is the same measurement)
    digest = hashlib.sha256(np.ascontiguousarray(y, dtype="<f8").tobytes()).hexdigest()
    coeffs = np.fft.rfft(y_avg)[: len(state.desired)] / state.n_samples
    scale = max(float(np.max(np.abs(state.desired))), 1e-300)
    used = [
        i
        for i, old in enumerate(state.measured)
        if float(np.max(np.abs(old - coeffs))) <= 1e-9 * scale
    ]
    if any(f.get("sha256") == digest for f in state.measured_files) or used:
        raise StickslipError(
            f"{measured_csv} holds a measurement already used for an earlier iteration; measure "
            f"the response to input_{state.iteration}.csv and pass that file"
        )
    rep = state.update(y_avg, sig)
    state.measured_files.append(
        {
            "iteration": state.iteration - 1,
            "file": str(Path(measured_csv).absolute()),
            "sha256": digest,
            "periods": m,
        }
    )
    write_files_atomically(_input_files(state, state.iteration, d), force=True)
    atomic_write_text(sp, state.to_json(), force=True)
    return _with_file(rep, d / f"input_{state.iteration}.csv")


def _peek_iteration(sp: Path) -> int:
    try:
        return len(json.loads(sp.read_text(encoding="utf-8"))["inputs"]) - 1
    except (KeyError, ValueError, TypeError):
        return -1


def _with_file(rep: IterationReport, path: Path) -> IterationReport:
    from dataclasses import replace

    return replace(rep, input_file=path)


def load_state(state_dir: str | os.PathLike[str]) -> IterationState:
    """The state of the run in ``state_dir`` (to inspect it)."""
    sp = Path(state_dir) / STATE_FILE
    if not sp.is_file():
        raise StickslipError(f"{state_dir} holds no iteration run ({STATE_FILE} missing)")
    return IterationState.from_json(sp.read_text(encoding="utf-8"), source=str(sp))
