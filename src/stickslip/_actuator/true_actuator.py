"""A simulated "true" actuator that differs from its model, to try iterative control on.

``TrueActuator`` plays a periodic input through

    u --> hysteresis (Prandtl-Ishlinskii, around an operating voltage) --> v
    v --> shifted linear dynamics G_true (ActuatorModel.perturbed) + creep --> y
    y --> + sensor noise --> measured output

- Hysteresis is rate independent: ``v = center + PI(u - center)``, the PI operator normalized to
  unit chord slope on its major loop (see :meth:`PrandtlIshlinskii.from_loop`).
- Creep is a parallel bank of slow first-order modes ``creep * G_true(0) * sum_i c_i / (1 + s
  tau_i)`` with log-spaced time constants (equal ``c_i``, sum 1), which approximates the
  logarithmic creep of piezo stacks over ``tau_min .. tau_max``: after a step the displacement
  grows by about ``creep`` of the step's linear response, roughly linearly in log time. With
  ``creep_age_s`` finite the modes have not settled: the drive started that long before the
  measurement, from rest, and the unsettled part drifts within the record.
- Noise is white Gaussian sensor noise of ``noise_rms`` (output unit) per sample, from a
  generator seeded by ``seed`` (every call draws new noise; the sequence is reproducible).

The response is the periodic steady state of the linear part to the periodic hysteresis output
(computed per harmonic, exact for the band-limited interpolation of the samples).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._actuator.hysteresis import (
    PrandtlIshlinskii,
    periodic_hysteresis,
    periodic_hysteresis_inverse,
)
from .._budget import check_size
from .._errors import StickslipError
from .._model.model import ActuatorModel

__all__ = ["PAPER_TRUE_ACTUATOR", "TrueActuator", "paper_true_actuator"]


@dataclass(frozen=True)
class _Calibration:
    """The calibrated paper-like actuator (see :func:`paper_true_actuator`)."""

    frequency_scale: float = 1.01
    damping_scale: float = 1.1
    gain_scale: float = 1.0
    hysteresis: float = 0.045  # major-loop width / output range
    hysteresis_half_range_v: float = 12.5
    hysteresis_center_v: float = 18.0
    n_plays: int = 10
    creep: float = 0.02
    creep_time_constants_s: tuple[float, ...] = (0.01, 0.1, 1.0, 10.0, 100.0)
    noise_rms: float = 0.02  # um per sample


#: The parameters of :func:`paper_true_actuator`.
PAPER_TRUE_ACTUATOR = _Calibration()


@dataclass(eq=False)
class TrueActuator:
    """An actuator that differs from ``model``: see the module docstring.

    ``hysteresis=None`` (or ``creep=0``, ``noise_rms=0``) leaves that effect out; with all three
    out and unit scales the actuator is the model itself.
    """

    model: ActuatorModel
    frequency_scale: float = 1.0
    damping_scale: float = 1.0
    gain_scale: float = 1.0
    hysteresis: PrandtlIshlinskii | None = None
    hysteresis_center: float = 0.0
    creep: float = 0.0
    creep_time_constants_s: tuple[float, ...] = (0.01, 0.1, 1.0, 10.0, 100.0)
    creep_age_s: float = math.inf
    noise_rms: float = 0.0
    seed: int | None = None
    linear: ActuatorModel = field(init=False, repr=False)
    _rng: np.random.Generator = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.linear = self.model.perturbed(
            frequency_scale=self.frequency_scale,
            damping_scale=self.damping_scale,
            gain_scale=self.gain_scale,
            name=f"{self.model.name} (true)",
        )
        if not (math.isfinite(self.creep) and self.creep >= 0):
            raise StickslipError(f"creep must be a fraction >= 0, got {self.creep!r}")
        if any(not (math.isfinite(t) and t > 0) for t in self.creep_time_constants_s):
            raise StickslipError("creep time constants must be positive numbers of seconds")
        if not (self.creep_age_s > 0):
            raise StickslipError(f"creep_age_s must be positive (or inf), got {self.creep_age_s}")
        if not (math.isfinite(self.noise_rms) and self.noise_rms >= 0):
            raise StickslipError(f"noise_rms must be >= 0, got {self.noise_rms!r}")
        self._rng = np.random.default_rng(self.seed)

    # ------------------------------------------------------------------ pieces
    def creep_response(self, frequency_hz: ArrayLike) -> NDArray[np.complex128]:
        """The creep modes' response at frequencies in Hz (added to the linear response)."""
        f = np.asarray(frequency_hz, dtype=float)
        out = np.zeros(f.shape, dtype=complex)
        if self.creep == 0 or not self.creep_time_constants_s:
            return out
        c = self.creep * self.linear.dc_gain / len(self.creep_time_constants_s)
        for tau in self.creep_time_constants_s:
            out += c / (1 + 2j * np.pi * f * tau)
        return out

    def frequency_response(self, frequency_hz: ArrayLike) -> NDArray[np.complex128]:
        """Small-signal response of the linear part (shifted model plus creep), Hz in."""
        return self.linear.frequency_response(frequency_hz) + self.creep_response(frequency_hz)

    def hysteresis_output(self, u_period: ArrayLike) -> NDArray[np.float64]:
        """``v``: one period of the periodic hysteresis output for one period of input."""
        u = np.asarray(u_period, dtype=float).ravel()
        if self.hysteresis is None:
            return u.copy()
        c = self.hysteresis_center
        return c + periodic_hysteresis(self.hysteresis, u - c)

    def hysteresis_compensation(self, v_period: ArrayLike) -> NDArray[np.float64]:
        """``u``: one period of input whose periodic hysteresis output is ``v_period`` (the
        Prandtl-Ishlinskii inverse, a feedforward stage in series with the linear inverse)."""
        v = np.asarray(v_period, dtype=float).ravel()
        if self.hysteresis is None:
            return v.copy()
        c = self.hysteresis_center
        return c + periodic_hysteresis_inverse(self.hysteresis, v - c)

    # ------------------------------------------------------------------ response
    def respond(
        self,
        u: ArrayLike,
        sample_rate_hz: float,
        periods: int = 1,
        *,
        noise: bool = True,
    ) -> NDArray[np.float64]:
        """The measured output to ``u`` (one period of samples, played periodically).

        Returns ``periods`` periods (``periods * len(u)`` samples) on the periodic steady state,
        the first sample at the start of an input period; with ``noise`` sensor noise is added.
        """
        x = np.asarray(u, dtype=float).ravel()
        if x.size < 4 or not np.all(np.isfinite(x)):
            raise StickslipError("the input must be one period of at least 4 finite samples")
        if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
            raise StickslipError(f"sample rate must be positive, got {sample_rate_hz!r}")
        if isinstance(periods, bool) or int(periods) != periods or periods < 1:
            raise StickslipError(f"periods must be a positive integer, got {periods!r}")
        n = x.size
        # the response, its time, the creep term and noise, and the caller's CSV text
        check_size(float(periods) * n, 8.0 * 12, what="this response needs", fix="lower --periods")
        v = self.hysteresis_output(x)
        spec = np.fft.rfft(v)
        f = np.arange(spec.size) * sample_rate_hz / n
        y_one = np.fft.irfft(spec * self.frequency_response(f), n)
        y = np.tile(y_one, int(periods))
        if self.creep > 0 and math.isfinite(self.creep_age_s):
            # modes started from rest creep_age_s before the record: unsettled part of the mean
            t = self.creep_age_s + np.arange(y.size) / sample_rate_hz
            c = self.creep * self.linear.dc_gain / len(self.creep_time_constants_s)
            mean_v = float(np.mean(v))
            for tau in self.creep_time_constants_s:
                y -= c * mean_v * np.exp(-t / tau)
        if noise and self.noise_rms > 0:
            y = y + self._rng.normal(0.0, self.noise_rms, y.size)
        return np.asarray(y)


def paper_true_actuator(
    model: ActuatorModel | None = None,
    *,
    noise_rms: float | None = None,
    seed: int | None = 0,
    hysteresis: float | None = None,
) -> TrueActuator:
    """The paper's model made "true": calibrated so that plain inversion at 200 Hz (sawtooth,
    duty 0.8, 50 um, 500 Hz smoothing) leaves a maximum error near the paper's measured 1.6 um.

    Resonances 1 % higher and 10 % more damped than the model, a 4.5 % Prandtl-Ishlinskii loop
    (10 plays, over +-12.5 V around 18 V, the inverse input's range), 2 % creep (modes of 10 ms to
    100 s) and 0.02 um rms sensor noise (:data:`PAPER_TRUE_ACTUATOR`).
    """
    from .._model.paper import paper_model

    cal = PAPER_TRUE_ACTUATOR
    m = paper_model() if model is None else model
    h = cal.hysteresis if hysteresis is None else hysteresis
    pi = PrandtlIshlinskii.from_loop(
        input_half_range=cal.hysteresis_half_range_v, hysteresis=h, n_plays=cal.n_plays
    )
    return TrueActuator(
        m,
        frequency_scale=cal.frequency_scale,
        damping_scale=cal.damping_scale,
        gain_scale=cal.gain_scale,
        hysteresis=pi,
        hysteresis_center=cal.hysteresis_center_v,
        creep=cal.creep,
        creep_time_constants_s=cal.creep_time_constants_s,
        noise_rms=cal.noise_rms if noise_rms is None else noise_rms,
        seed=seed,
    )
