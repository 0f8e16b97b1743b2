"""The base of the feedforward methods: what every method declares and returns.

A method is a small frozen dataclass subclassing :class:`FeedforwardMethod`. It owns its solve
(:meth:`~FeedforwardMethod.compute`, giving a :class:`MethodOutput`) and says what it needs: the
trajectory derivatives (:meth:`~FeedforwardMethod.derivatives_needed`), a minimum-phase model
or not (``minimum_phase_only``), the rest a finite move must hold before and after the motion
(:meth:`~FeedforwardMethod.finite_move_rest`), the reconstruction between samples its input is
meant for (``hold``: ``"cubic"``, the ideal smooth reconstruction, inverts the continuous
model; ``"zoh"`` and ``"foh"`` invert the model held by a DAC, see
:mod:`~stickslip._feedforward.held`), its name (the ``name`` field) and how it is built from
command-line settings (:meth:`~FeedforwardMethod.from_settings`; the settings themselves are
listed in :mod:`~stickslip._feedforward.registry`).
:func:`~stickslip._feedforward.core.feedforward` checks the needs, calls ``compute``, applies
the amplifier limits and returns the :class:`~stickslip._feedforward.core.Feedforward` result.

:class:`SampledMethod` is the base of methods that map the desired samples to input samples
(ZPETC, input shaping, a given input): they implement ``input_for`` only; the initial state and,
for periodic trajectories, the input's Fourier series are added here.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from .._actuator.simulate import Hold, periodic_initial_state
from .._errors import StickslipError
from .._model.model import ActuatorModel
from .._waveform.spectral import Spectrum
from .._waveform.waveform import Trajectory
from .held import check_hold, periodic_state_for

__all__ = [
    "FeedforwardMethod",
    "MethodOutput",
    "MoveRest",
    "SampledMethod",
    "check_trajectory",
    "period_spectrum",
    "sampled_spectrum",
]


@dataclass(frozen=True, eq=False)
class MethodOutput:
    """What a method's :meth:`~FeedforwardMethod.compute` returns.

    Attributes
    ----------
    input
        Input samples at ``trajectory.t_s`` (model input unit).
    initial_state
        Model state (of ``model.state_space()``) at t = 0 under which the input tracks.
    spectrum
        The input's Fourier series when it is known (periodic trajectories), else None.
    hold
        The reconstruction between samples the input is computed for.
    """

    input: NDArray[np.float64]
    initial_state: NDArray[np.float64]
    spectrum: Spectrum | None
    hold: Hold = "cubic"


@dataclass(frozen=True)
class MoveRest:
    """Rest a finite move needs for a method: ``before_s`` ahead of the motion (pre-actuation)
    and ``after_s`` after it (post-actuation), in seconds."""

    before_s: float = 0.0
    after_s: float = 0.0


class FeedforwardMethod(ABC):
    """A feedforward method: a frozen dataclass whose fields are its options.

    Subclasses set ``name`` (a dataclass field defaulting to the method's registry name) and
    implement :meth:`compute`; the other members have defaults for a causal method that needs no
    derivatives and no rest.

    Attributes
    ----------
    name
        The method's name in the registry, the command line and the results.
    hold
        The reconstruction between samples the input is meant for: ``"cubic"`` (default for
        most methods), the ideal smooth one (the samples of the continuous inverse input);
        ``"zoh"``, a DAC's staircase, and ``"foh"``, linear interpolation (the model held by
        that reconstruction is inverted on its samples). Each method says what it does with it.
    minimum_phase_only
        True when the method refuses models with right-half-plane zeros (its causal inverse of
        them is unbounded).
    """

    name: str
    hold: Hold = "cubic"
    minimum_phase_only: ClassVar[bool] = False

    def __post_init__(self) -> None:
        check_hold(self.hold)

    @abstractmethod
    def compute(self, model: ActuatorModel, trajectory: Trajectory) -> MethodOutput:
        """The input that makes ``model`` follow ``trajectory`` by this method.

        Parameters
        ----------
        model
            The actuator model to invert.
        trajectory
            The desired output (already checked against :meth:`derivatives_needed` and the
            model's output unit).

        Returns
        -------
        MethodOutput
            Input samples, initial state, spectrum (or None) and hold.
        """

    def derivatives_needed(self, model: ActuatorModel) -> int:
        """The highest derivative of the trajectory this method reads (0: positions only)."""
        return 0

    def finite_move_rest(self, model: ActuatorModel) -> MoveRest:
        """Rest a finite move must hold for this method (none for a causal method)."""
        return MoveRest()

    @classmethod
    def from_settings(cls, model: ActuatorModel, settings: Mapping[str, Any]) -> FeedforwardMethod:
        """The method built from its command-line settings (see the registry's options).

        Parameters
        ----------
        model
            The model it will invert (defaults may depend on it).
        settings
            The given settings by option name (absent when not given); each names a field.

        Returns
        -------
        FeedforwardMethod
            The method; by default ``cls(**settings)``: a setting is the field of its name
            (a method overrides this where the command line's value needs converting).
        """
        return cls(**settings)


class SampledMethod(FeedforwardMethod):
    """A method that maps the desired samples to input samples (e.g. ZPETC on the sampled
    model, input shaping). :meth:`compute` adds the initial state and, for periodic trajectories
    of whole samples per period, the input's Fourier series."""

    @abstractmethod
    def input_for(self, model: ActuatorModel, trajectory: Trajectory) -> NDArray[np.float64]:
        """Input samples at ``trajectory.t_s`` (model input unit)."""

    def compute(self, model: ActuatorModel, trajectory: Trajectory) -> MethodOutput:
        """The samples of :meth:`input_for`, with the state the actuator is in when they start:
        rest for a finite move, the periodic steady state (under ``hold``) otherwise."""
        n = model.state_space().order
        fs = trajectory.sample_rate_hz
        u = np.asarray(self.input_for(model, trajectory), dtype=float)
        hold = self.hold
        spectrum = sampled_spectrum(u, trajectory)
        x0 = np.zeros(n)
        if spectrum is not None:
            per = round(trajectory.sample_rate_hz * trajectory.period_s)
            x0 = (
                periodic_initial_state(model, u[:per], fs, hold=hold)
                if hold != "cubic"
                else periodic_state_for(model, spectrum, fs, hold)
            )
        return MethodOutput(u, x0, spectrum, hold)


# ---------------------------------------------------------------------------- helpers
def check_trajectory(model: ActuatorModel, trajectory: Trajectory, need: int) -> None:
    """Refuse a trajectory in another unit than the model's output, or without derivatives up
    to order ``need``."""
    if trajectory.unit != model.output_unit:
        raise StickslipError(
            f"trajectory is in {trajectory.unit} but the model's output is in "
            f"{model.output_unit}; give the amplitude in {model.output_unit}"
        )
    if trajectory.max_order < need:
        raise StickslipError(
            f"inverting a model of relative degree {model.relative_degree} needs the trajectory's "
            f"derivatives up to order {need}; build it with derivatives={need}"
        )


def sampled_spectrum(u: NDArray[np.float64], trajectory: Trajectory) -> Spectrum | None:
    """The Fourier series of a sampled periodic input (one period of whole samples), or None."""
    if not trajectory.periodic:
        return None
    n = trajectory.sample_rate_hz * trajectory.period_s
    if abs(n - round(n)) > 1e-9 * n or round(n) > u.size:
        return None
    return period_spectrum(u[: round(n)], trajectory.period_s)


def period_spectrum(u_period: NDArray[np.float64], period_s: float) -> Spectrum:
    """The Fourier series of one period of samples (read as band-limited and periodic)."""
    n = u_period.size
    c = np.fft.rfft(u_period) / n
    k_max = (n - 1) // 2  # drop a Nyquist bin: it is not a one-sided coefficient
    c = np.array(c[: k_max + 1])
    c.setflags(write=False)
    return Spectrum(period_s, c)
