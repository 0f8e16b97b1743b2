"""The DC-gain drive, Eq. (1): u = y_d / K_dc (the actuator's dynamics ignored)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._actuator.simulate import Hold
from .._model.model import ActuatorModel
from .._waveform.waveform import Trajectory
from .base import FeedforwardMethod, MethodOutput
from .held import periodic_state_for

__all__ = ["DCGain"]


@dataclass(frozen=True)
class DCGain(FeedforwardMethod):
    """u = y_d / K_dc (Eq. 1): ignores the actuator's dynamics.

    Parameters
    ----------
    name
        The method's name in results (default ``"dc-gain"``).
    hold
        Hold-agnostic: the input is the same for every reconstruction; ``hold`` only says how
        it is played, so the initial state is the periodic steady state under that hold.
    """

    name: str = "dc-gain"
    hold: Hold = "cubic"

    def compute(self, model: ActuatorModel, trajectory: Trajectory) -> MethodOutput:
        """The scaled trajectory; on a periodic trajectory, with the state of the actuator's
        periodic steady state under it (rest for a finite move)."""
        n = model.state_space().order
        u = trajectory.y / model.dc_gain
        spectrum = trajectory.spectrum.scaled(1.0 / model.dc_gain)
        fs = trajectory.sample_rate_hz
        x0 = (
            periodic_state_for(model, spectrum, fs, self.hold)
            if trajectory.periodic
            else np.zeros(n)
        )
        return MethodOutput(u, x0, spectrum, self.hold)
