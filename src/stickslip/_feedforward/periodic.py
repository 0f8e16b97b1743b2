"""The periodic inverse: U_k = Y_k / G(j w_k) for each harmonic of the trajectory."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._actuator.simulate import Hold
from .._errors import ModelError, StickslipError
from .._model.model import ActuatorModel
from .._waveform.spectral import sample_series
from .._waveform.waveform import Trajectory
from .base import FeedforwardMethod, MethodOutput, MoveRest
from .held import inversion_response, periodic_state_for
from .stable import noncausal_rest

__all__ = ["PeriodicInverse"]


@dataclass(frozen=True)
class PeriodicInverse(FeedforwardMethod):
    """Inversion in the frequency domain: U_k = Y_k / G(j w_k) for each harmonic.

    Exact in periodic steady state and valid for non-minimum-phase models (the result is the
    bounded, noncausal periodic inverse). On a finite move the record is treated as one period,
    so it must end with enough rest for the inverse to settle.

    Parameters
    ----------
    name
        The method's name in results (default ``"periodic"``).
    hold
        ``"cubic"`` (default): divide by G(j w_k) of the continuous model; ``"zoh"`` /
        ``"foh"``: divide by the held model's response H(e^{j w_k T}) (the exact periodic inverse
        of the sampled model: the output samples equal the desired ones).
    """

    name: str = "periodic"
    hold: Hold = "cubic"

    def finite_move_rest(self, model: ActuatorModel) -> MoveRest:
        """The rest of the noncausal inverse (the same bounded input)."""
        return noncausal_rest(model)

    def compute(self, model: ActuatorModel, trajectory: Trajectory) -> MethodOutput:
        """The trajectory's series divided by G(j w_k), sampled; the state at t = 0 of the
        periodic steady state. A finite move without enough rest at its ends is refused."""
        fs = trajectory.sample_rate_hz
        spec = trajectory.spectrum
        g = inversion_response(model, spec.frequencies_hz, fs, self.hold)
        if np.any(np.abs(g) == 0):
            raise ModelError(
                "the model has a zero on the imaginary axis at a harmonic; "
                "it cannot be inverted there"
            )
        spectrum = spec.scaled(1.0 / g)
        u = sample_series(spectrum, fs, trajectory.n_samples)[0]
        x0 = periodic_state_for(model, spectrum, fs, self.hold)
        if not trajectory.periodic:
            edge = max(abs(u[0]), abs(u[-1]))
            if edge > 1e-6 * max(np.max(np.abs(u)), 1e-300):
                tail = 14 * max(model.internal_time_constant_s(), 1 / (2 * np.pi * 1e3))
                raise StickslipError(
                    "the finite move is too short for the periodic inverse to settle "
                    f"(input {edge:.3g} {model.input_unit} at the ends); add rest: settle_s >= "
                    f"{tail:.3g} s"
                )
        return MethodOutput(u, x0, spectrum, self.hold)
