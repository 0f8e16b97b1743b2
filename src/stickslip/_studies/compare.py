"""``stickslip compare``: the feedforward methods users know, side by side.

For each method and driving frequency: the tracking error on the periodic steady state (max and
rms, output unit), the peak input, and the mean speed of the device. The drive is the device
file's (by default the calibrated paper device's: sawtooth, ramp fraction 0.8, 50 um, 500 Hz
smoothing). Methods:

- ``dc-gain``: Eq. (1);
- ``input-shaping``: the DC-gain drive convolved with ZVD shapers for the dominant modes;
- ``zpetc``: Tomizuka's zero-phase-error tracking controller on the sampled model, played
  through a zero-order hold;
- ``inverse``: the exact inverse, Eqs. (6)-(9);
- ``optimal``: optimal inversion with a constant input weight ``Q = optimal_weight * K_dc^2``
  (:func:`optimal_method`): it backs off where the model gain falls below
  ``sqrt(optimal_weight) * K_dc``;
- ``iterative``: inversion-based iterative control (model-based update, Tien, Zou, Devasia
  2005): 5 iterations against the model itself, started from the exact inverse (on a perfect
  model it stays at the exact inverse; on a real device use ``stickslip iterate``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._actuator.simulate import simulate
from .._errors import StickslipError
from .._feedforward.base import FeedforwardMethod, SampledMethod
from .._feedforward.core import feedforward
from .._feedforward.limits import InputLimits
from .._feedforward.optimal import OptimalInverse
from .._feedforward.registry import COMPARE_METHODS, NAMES, method_entry, method_for
from .._model.model import ActuatorModel
from .._motor.motor import Device, Drive, motor_speed
from .._summary import summary_repr
from .._waveform.waveform import periodic_trajectory

__all__ = [
    "COMPARE_METHODS",
    "CompareRow",
    "GivenInput",
    "compare",
    "iterative_input",
    "optimal_method",
    "plot_compare",
]

#: compare's own method: model-based iterations from the exact inverse (not a registry method).
ITERATIVE = "iterative"


def optimal_method(model: ActuatorModel, weight: float = 1e-2) -> OptimalInverse:
    """Optimal inversion with a constant input weight Q = weight * |G(0)|^2 (error weight 1):
    |U/Y_d| = |G| / (|G|^2 + Q), so the model is inverted where |G| >> sqrt(Q) and the input is
    held back where the gain falls below sqrt(weight) times the DC gain."""
    return OptimalInverse(input_weight=weight * model.dc_gain**2)


@dataclass(frozen=True)
class CompareRow:
    method: str
    frequency_hz: float
    max_error: float
    rms_error: float
    peak_input: float
    speed: float | None
    speed_unit: str
    output_unit: str
    input_unit: str
    note: str = ""

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)

    def __repr__(self) -> str:
        return summary_repr(self)


def _method(
    name: str, model: ActuatorModel, optimal_weight: float, settings: Mapping[str, Any]
) -> FeedforwardMethod:
    """The registry's method ``name`` with the settings it takes (``optimal_weight`` is the
    optimal inverse's ``input_weight``)."""
    if name not in NAMES:
        raise StickslipError(
            f"unknown method {name!r}; use any of {', '.join([*NAMES, ITERATIVE])}"
        )
    given = {"input_weight": optimal_weight, **settings}
    takes = {o.name for o in method_entry(name).options}
    return method_for(name, model, {k: v for k, v in given.items() if k in takes})


@dataclass(frozen=True)
class GivenInput(SampledMethod):
    """A feedforward 'method' that plays a fixed one-period input (the result of iterations)."""

    period_input: tuple[float, ...]
    name: str = ITERATIVE

    def input_for(self, model: ActuatorModel, trajectory: Any) -> Any:
        u = np.asarray(self.period_input)
        reps = -(-trajectory.n_samples // u.size)
        return np.tile(u, reps)[: trajectory.n_samples]


def iterative_input(model: ActuatorModel, trajectory: Any, iterations: int = 5) -> GivenInput:
    """Model-based iterative control on the model itself, from the exact inverse."""
    from .._control.iterative import run_iterations, start_iteration
    from .._feedforward.base import period_spectrum
    from .._feedforward.normalform import periodic_state

    state, _ = start_iteration(model, trajectory)
    fs = trajectory.sample_rate_hz

    def respond(u: Any) -> Any:
        x0 = periodic_state(model, period_spectrum(np.asarray(u), len(u) / fs))
        return simulate(model, u, fs, x0=x0).y

    run_iterations(state, respond, iterations)
    return GivenInput(tuple(float(x) for x in state.input_samples()))


def compare(
    model: ActuatorModel,
    device: Device,
    drive: Drive,
    *,
    frequencies_hz: Sequence[float] = (50.0, 100.0, 200.0),
    methods: Sequence[str] = COMPARE_METHODS,
    limits: InputLimits | None = None,
    optimal_weight: float = 1e-2,
    settings: Mapping[str, Any] | None = None,
    speed: bool = True,
) -> list[CompareRow]:
    """Tracking error, peak input and device speed per method and frequency.

    Parameters
    ----------
    model
        The actuator model the inputs are computed for and played into.
    device, drive
        The stick-slip device and its drive (waveform, amplitude, smoothing, sample rate).
    frequencies_hz
        Driving frequencies.
    methods
        Names of the registry's methods (``stickslip._feedforward.registry.NAMES``) and
        ``"iterative"``.
    limits
        Amplifier limits for every input.
    optimal_weight
        The optimal inverse's input weight relative to |G(0)|^2 (:func:`optimal_method`).
    settings
        The other methods' settings by option name (e.g. ``{"band_hz": (0.0, 800.0)}`` for
        ``"band-limited"``, ``{"preview_s": 1e-3}``); each method takes the ones it has.
    speed
        Also simulate the device's mean speed (slower).

    Returns
    -------
    list of CompareRow
        One row per method and frequency, methods in the order given.
    """
    settings = {} if settings is None else settings
    methods = list(methods)
    if not methods:
        raise StickslipError(
            f"no method to compare; name one or more of {', '.join(NAMES)}, {ITERATIVE}"
        )
    unknown = [m for m in methods if m != ITERATIVE and m not in NAMES]
    if unknown:
        raise StickslipError(
            f"unknown method {unknown[0]!r}; use any of {', '.join(NAMES)}, {ITERATIVE}"
        )
    rows = []
    for name in methods:
        for f in frequencies_hz:
            traj = periodic_trajectory(
                drive.waveform,
                frequency_hz=f,
                amplitude=drive.amplitude,
                sample_rate_hz=drive.sample_rate_hz,
                cycles=1,
                smoothing=drive.smoothing,
                derivatives=model.relative_degree + 1,
                unit=model.output_unit,
            )
            note = ""
            if name == ITERATIVE:
                method: FeedforwardMethod = iterative_input(model, traj)
                note = "5 model-based iterations on the model, started from the exact inverse"
            else:
                method = _method(name, model, optimal_weight, settings)
            ff = feedforward(model, traj, method, limits=limits)
            y = simulate(model, ff.input, drive.sample_rate_hz, x0=ff.initial_state, hold=ff.hold).y
            err = y - traj.y
            v = None
            if speed:
                v = motor_speed(device, model, f, method, drive, limits=limits).speed
            rows.append(
                CompareRow(
                    method=name,
                    frequency_hz=float(f),
                    max_error=float(np.max(np.abs(err))),
                    rms_error=float(np.sqrt(np.mean(err**2))),
                    peak_input=float(np.max(np.abs(ff.input))),
                    speed=v,
                    speed_unit=device.speed_unit,
                    output_unit=model.output_unit,
                    input_unit=model.input_unit,
                    note=note,
                )
            )
    return rows


def plot_compare(rows: Sequence[CompareRow], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = list(dict.fromkeys(r.method for r in rows))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    for m in methods:
        rs = [r for r in rows if r.method == m]
        f = [r.frequency_hz for r in rs]
        a1.semilogy(f, [max(r.max_error, 1e-12) for r in rs], "o-", label=m)
        if all(r.speed is not None for r in rs):
            a2.plot(f, [r.speed for r in rs], "o-", label=m)
    a1.set_xlabel("driving frequency (Hz)")
    a1.set_ylabel(f"max tracking error ({rows[0].output_unit})")
    a1.set_title("Tracking (periodic steady state)")
    a2.set_xlabel("driving frequency (Hz)")
    a2.set_ylabel(f"mean speed ({rows[0].speed_unit})")
    a2.set_title("Device speed")
    for a in (a1, a2):
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
