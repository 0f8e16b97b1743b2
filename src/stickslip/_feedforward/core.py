"""The entry point of the feedforward family: :func:`feedforward` and its :class:`Feedforward`.

Every method is a strategy passed to :func:`feedforward`::

    ff = feedforward(model, trajectory, method=ExactInverse())

The methods live one module each (:mod:`~stickslip._feedforward.dcgain`,
:mod:`~stickslip._feedforward.exact`, :mod:`~stickslip._feedforward.periodic`,
:mod:`~stickslip._feedforward.stable`, :mod:`~stickslip._feedforward.optimal`,
:mod:`~stickslip._feedforward.zpetc`, :mod:`~stickslip._feedforward.shaping`) on the base of
:mod:`~stickslip._feedforward.base`; :mod:`~stickslip._feedforward.registry` names them.
:func:`feedforward` checks what the method needs (the trajectory's unit and derivatives, a
minimum-phase model), calls its ``compute`` and applies the amplifier limits.

This module also re-exports the names other modules have imported from it (the methods of the
paper, the limits, the normal form and the periodic helpers).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from .._actuator.simulate import Hold
from .._errors import ModelError, StickslipError
from .._model.model import ActuatorModel, as_model
from .._waveform.spectral import Spectrum
from .._waveform.waveform import Trajectory
from .base import FeedforwardMethod, SampledMethod, check_trajectory, period_spectrum
from .dcgain import DCGain
from .exact import ExactInverse, exact_inverse_blocks
from .limits import InputLimits, StickslipWarning, apply_limits
from .normalform import (
    NON_MINIMUM_PHASE,
    InversePlan,
    NormalForm,
    periodic_internal_state,
    periodic_state,
)
from .periodic import PeriodicInverse
from .registry import METHOD_ENTRIES

__all__ = [
    "METHODS",
    "DCGain",
    "ExactInverse",
    "Feedforward",
    "FeedforwardMethod",
    "InputLimits",
    "InversePlan",
    "Method",
    "NormalForm",
    "PeriodicInverse",
    "SampledMethod",
    "StickslipWarning",
    "apply_limits",
    "exact_inverse_blocks",
    "feedforward",
    "period_spectrum",
    "periodic_internal_state",
    "periodic_state",
]

#: Any feedforward method (the base class; kept under its old name for type hints).
Method = FeedforwardMethod


def _default_methods() -> dict[str, FeedforwardMethod]:
    out = {}
    for entry in METHOD_ENTRIES:
        cls = entry.load()
        fields = dataclasses.fields(cls)  # type: ignore[arg-type]
        if all(
            f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
            for f in fields
        ):
            out[entry.name] = cls()
    return out


#: The methods that need no settings, as default instances by name (methods with a required
#: setting, e.g. the preview time or the band, are built by ``registry.method_for``).
METHODS: dict[str, FeedforwardMethod] = _default_methods()


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class Feedforward:
    """A feedforward input for a desired trajectory.

    Attributes
    ----------
    t_s
        Sample times (s), those of ``desired``.
    input
        The input at ``t_s`` (model input unit), read-only.
    desired
        The trajectory it makes the model follow.
    method
        The method's name.
    model
        The model it was computed for.
    initial_state
        The model state (of ``model.state_space()``) at t = 0 under which the input tracks
        exactly; zero when the trajectory starts at rest.
    spectrum
        The input's Fourier series when it was computed in the frequency domain (or is periodic
        on whole samples), else None.
    clipped
        True when the amplifier limits clipped or rate-limited the input.
    hold
        The reconstruction between samples the input is meant for (``"cubic"``, ``"zoh"``):
        simulate with ``simulate(model, ff.input, fs, x0=ff.initial_state, hold=ff.hold)``.
    """

    t_s: NDArray[np.float64]
    input: NDArray[np.float64]
    desired: Trajectory
    method: str
    model: ActuatorModel
    initial_state: NDArray[np.float64]
    spectrum: Spectrum | None
    clipped: bool = False
    hold: Hold = "cubic"

    @property
    def input_unit(self) -> str:
        return self.model.input_unit

    @property
    def output_unit(self) -> str:
        return self.model.output_unit

    def __repr__(self) -> str:
        n = self.input.size
        fs = self.desired.sample_rate_hz
        peak = float(np.max(np.abs(self.input))) if n else 0.0
        kind = "periodic" if self.desired.periodic else "finite move"
        return (
            f"Feedforward(method={self.method!r}, {n} samples at {fs:g} Hz ({n / fs:.6g} s, "
            f"{kind}), peak |input| {peak:.4g} {self.input_unit}, hold={self.hold!r}"
            + (", clipped" if self.clipped else "")
            + ")"
        )


def feedforward(
    model: ActuatorModel,
    trajectory: Trajectory,
    method: FeedforwardMethod | None = None,
    *,
    limits: InputLimits | None = None,
) -> Feedforward:
    """The input that makes ``model`` follow ``trajectory`` by the given method.

    Parameters
    ----------
    model
        The actuator model (input V, output um as its file says); a python-control or
        :mod:`scipy.signal` continuous-time system is converted (s in rad/s, V -> um).
    trajectory
        The desired output, in the model's output unit, with the derivatives the method needs
        (``derivatives=model.relative_degree + 1`` serves every method).
    method
        A feedforward method (:class:`DCGain`, :class:`ExactInverse` (default),
        :class:`PeriodicInverse`, the stable, optimal and band-limited inverses, ZPETC, input
        shaping, or any :class:`FeedforwardMethod`).
    limits
        Amplifier limits: an input beyond them is refused (:class:`InputLimitError`) or, with
        ``limits.clip``, clipped with a :class:`StickslipWarning`.

    Returns
    -------
    Feedforward
        The input at ``trajectory.t_s``, the initial state it tracks from, its spectrum (or
        None) and the hold it is meant for.

    Raises
    ------
    StickslipError
        A trajectory in another unit or without the derivatives the method needs; an unknown
        method.
    ModelError
        A model the method cannot invert (e.g. right-half-plane zeros for the causal exact
        inverse).

    Examples
    --------
    >>> import numpy as np
    >>> import stickslip as ss
    >>> model = ss.paper_model()
    >>> traj = ss.periodic_trajectory(
    ...     ss.Sawtooth(duty=0.8), frequency_hz=200.0, amplitude=50.0,
    ...     sample_rate_hz=100_000.0, cycles=4,
    ... )
    >>> ff = ss.feedforward(model, traj, ss.ExactInverse(), limits=ss.InputLimits(-150, 150))
    >>> ff  # doctest: +ELLIPSIS
    Feedforward(method='inverse', 2000 samples at 100000 Hz (0.02 s, periodic), ...)
    >>> y = ss.simulate(model, ff.input, traj.sample_rate_hz, x0=ff.initial_state).y
    >>> bool(np.max(np.abs(y - traj.y)) < 1e-4)  # um; the DC-gain drive misses by ~19 um
    True
    """
    model = as_model(model)
    method = ExactInverse() if method is None else method
    if not isinstance(method, FeedforwardMethod):
        raise StickslipError(f"unknown feedforward method {method!r}")
    fs = trajectory.sample_rate_hz
    check_trajectory(model, trajectory, method.derivatives_needed(model))
    if method.minimum_phase_only and not model.is_minimum_phase:
        raise ModelError(NON_MINIMUM_PHASE)
    out = method.compute(model, trajectory)
    u = np.asarray(out.input, dtype=float)
    clipped = False
    if limits is not None:
        u, clipped = apply_limits(u, fs, limits)
    u.setflags(write=False)
    return Feedforward(
        t_s=trajectory.t_s,
        input=u,
        desired=trajectory,
        method=method.name,
        model=model,
        initial_state=np.asarray(out.initial_state, dtype=float),
        spectrum=out.spectrum,
        clipped=clipped,
        hold=out.hold,
    )
