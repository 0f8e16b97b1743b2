"""The DC-gain drive, Eq. (1): u = y_d / K_dc (the actuator's dynamics ignored)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._model.model import ActuatorModel
from .._waveform.waveform import Trajectory
from .base import FeedforwardMethod, MethodOutput
from .normalform import periodic_state

__all__ = ["DCGain"]


@dataclass(frozen=True)
class DCGain(FeedforwardMethod):
    """u = y_d / K_dc (Eq. 1): ignores the actuator's dynamics.

    Parameters
    ----------
    name
        The method's name in results (default ``"dc-gain"``).
    """

    name: str = "dc-gain"

    def compute(self, model: ActuatorModel, trajectory: Trajectory) -> MethodOutput:
        """The scaled trajectory; on a periodic trajectory, with the state of the actuator's
        periodic steady state under it (rest for a finite move)."""
        n = model.state_space().order
        u = trajectory.y / model.dc_gain
        spectrum = trajectory.spectrum.scaled(1.0 / model.dc_gain)
        x0 = periodic_state(model, spectrum) if trajectory.periodic else np.zeros(n)
        return MethodOutput(u, x0, spectrum)
