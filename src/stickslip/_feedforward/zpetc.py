"""Zero-phase-error tracking control (Tomizuka, ASME JDSMC 109, 1987) and method comparison.

ZPETC inverts the zero-order-hold model G(z) = k Na(z) Nu(z) / D(z) (``model.discretize(fs)``):
``Na`` holds the *acceptable* zeros (strictly inside the unit circle and not near -1), ``Nu``
the unacceptable ones (on/outside the unit circle, or close to -1: the paper model's sampling
zero at -1.65 at 100 kHz). With ``Bu(z^-1) = prod(1 - zu z^-1)`` (so Nu(z) = z^nu Bu(z^-1)) the
feedforward is

    u[k] = A(q^-1) Bu(q) / (k Ba(q^-1) Bu(1)^2) y_d[k + d],   d = n - na - nu (relative degree),

i.e. the poles and acceptable zeros are inverted exactly and the unacceptable factor is replaced
by ``Bu(z) / Bu(1)^2``. The tracking transfer is then

    y / y_d = T(w) = |Bu(e^{-jw})|^2 / Bu(1)^2:

real (zero phase at every frequency), 1 at DC, and 1 - O(w^2) at low frequency.

Implementation: u[k] = v[k + P] with ``v = F(q^-1) y_d``, F causal and proper,

    F(z) = prod(-zu) / (k Bu(1)^2) * D(z) prod(z - 1/zu) / (z^(d + 2 nu) Na(z)),

and the preview P = d + nu samples (number of unacceptable zeros + relative degree). F is
filtered as second-order sections (``scipy.signal.zpk2sos`` / ``sosfilt``; no polynomial is
formed). Finite moves: F starts at rest on y_d[0] and y_d is held at y_d[-1] for the P preview
samples past the end. Periodic trajectories: circular filtering (each section started on its
exact periodic steady state), then a circular shift by P; when the record is not a whole
number of periods on the sample grid, the trajectory's Fourier series is filtered instead
(U_k = F(e^{jw_k}) e^{jw_k P} Y_k), which is the same periodic steady state.

The comparison helper :func:`compare_methods` (for ``stickslip compare``) simulates any set of
``(model, trajectory) -> input`` functions and tabulates tracking error and peak input.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

import numpy as np
import scipy.signal
from numpy.typing import ArrayLike, NDArray

from .._actuator.simulate import Hold, simulate
from .._errors import ModelError, StickslipError
from .._model.model import ActuatorModel, DiscreteModel
from .._waveform.spectral import sample_series
from .._waveform.waveform import Trajectory
from .base import MoveRest, SampledMethod
from .stable import noncausal_rest

__all__ = [
    "ZPETC",
    "ComparisonRow",
    "ZPETCFilter",
    "compare_methods",
    "split_zeros",
    "steady_state_output",
    "zpetc_filter",
    "zpetc_input",
]


@dataclass(frozen=True)
class ZPETC(SampledMethod):
    """ZPETC strategy on the ZOH model at the trajectory's sample rate.

    A zero ``z`` of G(z) is acceptable (inverted exactly) when ``|z| < max_radius`` and
    ``|z + 1| > minus_one_distance`` (zeros close to -1 would make the input ring at the
    Nyquist frequency); all others get the zero-phase treatment.

    Parameters
    ----------
    max_radius
        Zeros of G(z) at or beyond this radius are unacceptable, in (0, 1].
    minus_one_distance
        Zeros within this distance of -1 are unacceptable, in [0, 2).
    name
        The method's name in results (default ``"zpetc"``).
    hold
        The reconstruction the input is played with: ``"zoh"`` only (ZPETC is designed on the
        zero-order-hold model; for the first-order hold or the smooth reconstruction use the
        exact, periodic or noncausal inverse with that hold).
    """

    max_radius: float = 1.0
    minus_one_distance: float = 0.25
    name: str = "zpetc"
    hold: Hold = "zoh"  # designed for a DAC playing the samples

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.hold != "zoh":
            raise StickslipError(
                f"ZPETC is designed on the zero-order-hold model; hold must be 'zoh', not "
                f"{self.hold!r} (for {self.hold} use --method inverse --hold {self.hold})"
            )
        if not (0 < self.max_radius <= 1.0):
            raise StickslipError(f"max_radius must be in (0, 1], got {self.max_radius!r}")
        if not (0 <= self.minus_one_distance < 2):
            raise StickslipError(
                f"minus_one_distance must be in [0, 2), got {self.minus_one_distance!r}"
            )

    def input_for(self, model: ActuatorModel, trajectory: Trajectory) -> NDArray[np.float64]:
        """The ZPETC input at the trajectory's samples (see :func:`zpetc_input`)."""
        return zpetc_input(model, trajectory, self)

    def finite_move_rest(self, model: ActuatorModel) -> MoveRest:
        """The noncausal inverse's rest: ZPETC inverts the slow internal dynamics too, and
        starts ahead of the motion by its preview."""
        return noncausal_rest(model)


@dataclass(frozen=True, eq=False)
class ZPETCFilter:
    """The ZPETC of one discrete model: u[k] = v[k + preview], v = sosfilt(sos, y_d)."""

    sos: NDArray[np.float64]
    preview: int
    sample_rate_hz: float
    acceptable_zeros: NDArray[np.complex128]
    unacceptable_zeros: NDArray[np.complex128]
    relative_degree: int

    def frequency_response(self, frequency_hz: ArrayLike) -> NDArray[np.complex128]:
        """C(e^{jw}) of the noncausal feedforward (preview included), input per output unit."""
        w = 2 * np.pi * np.asarray(frequency_hz, dtype=float) / self.sample_rate_hz
        _, h = scipy.signal.sosfreqz(np.array(self.sos), worN=np.atleast_1d(w))
        h = h * np.exp(1j * np.atleast_1d(w) * self.preview)
        return np.asarray(h.reshape(np.shape(w)), dtype=complex)

    def tracking_response(self, frequency_hz: ArrayLike) -> NDArray[np.float64]:
        """T(w) = |Bu(e^{-jw})|^2 / Bu(1)^2: y / y_d in steady state through the ZOH model."""
        w = 2 * np.pi * np.asarray(frequency_hz, dtype=float) / self.sample_rate_hz
        zinv = np.exp(-1j * w)
        num = np.ones_like(zinv)
        den = 1.0 + 0j
        for zu in self.unacceptable_zeros:
            num = num * (1 - zu * zinv)
            den = den * (1 - zu)
        return np.asarray(np.abs(num) ** 2 / abs(den) ** 2)

    def apply(self, y: ArrayLike, *, periodic: bool) -> NDArray[np.float64]:
        """The ZPETC input for desired output samples ``y`` (circular when ``periodic``)."""
        y = np.asarray(y, dtype=float).ravel()
        p = self.preview
        if y.size == 0:
            raise StickslipError("the desired output has no samples")
        if periodic:
            v = _circular_sosfilt(self.sos, y)
            return np.asarray(np.roll(v, -p))
        sos = np.array(self.sos)  # sosfilt needs writable arrays
        zi = scipy.signal.sosfilt_zi(sos) * y[0]
        ext = np.concatenate([y, np.full(p, y[-1])])
        v, _ = scipy.signal.sosfilt(sos, ext, zi=zi)
        return np.asarray(v[p:])


def _circular_sosfilt(sos: NDArray[np.float64], x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Periodic steady state of the cascade driven by the N-periodic sequence x (one period)."""
    n = x.size
    x = np.array(x, dtype=float)
    for sec in sos:
        s = np.array(sec, dtype=float).reshape(1, 6)  # sosfilt needs writable arrays
        _, zf0 = scipy.signal.sosfilt(s, x, zi=np.zeros((1, 2)))
        # state transition over n samples, from free responses
        phi = np.empty((2, 2))
        for j in range(2):
            e = np.zeros((1, 2))
            e[0, j] = 1.0
            _, zf = scipy.signal.sosfilt(s, np.zeros(n), zi=e)
            phi[:, j] = zf[0]
        zi = np.linalg.solve(np.eye(2) - phi, zf0[0])
        x, _ = scipy.signal.sosfilt(s, x, zi=zi.reshape(1, 2))
    return np.asarray(x)


def split_zeros(
    zeros: ArrayLike, strategy: ZPETC | None = None
) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    """(acceptable, unacceptable) zeros of G(z) by the strategy's criterion."""
    strategy = ZPETC() if strategy is None else strategy
    z = np.asarray(zeros, dtype=complex).ravel()
    ok = (np.abs(z) < strategy.max_radius) & (np.abs(z + 1) > strategy.minus_one_distance)
    return z[ok], z[~ok]


def zpetc_filter(
    model: ActuatorModel | DiscreteModel,
    sample_rate_hz: float | None = None,
    strategy: ZPETC | None = None,
) -> ZPETCFilter:
    """The ZPETC of ``model`` (discretized with ZOH at ``sample_rate_hz``, or already discrete)."""
    strategy = ZPETC() if strategy is None else strategy
    if isinstance(model, DiscreteModel):
        dm = model
    else:
        if sample_rate_hz is None:
            raise StickslipError("give sample_rate_hz to discretize a continuous-time model")
        dm = model.discretize(sample_rate_hz)
    acc, unacc = split_zeros(dm.zeros, strategy)
    n = dm.poles.size
    d = n - dm.zeros.size
    if d < 0:
        raise ModelError("the discrete model is improper")
    nu = unacc.size
    if np.any(unacc == 0):  # pragma: no cover - a zero at the origin is always acceptable
        raise ModelError("a zero at the origin cannot be unacceptable")
    bu1 = np.prod(1 - unacc)
    gain = np.prod(-unacc) / (dm.gain * bu1**2)
    sos_zeros = np.concatenate([dm.poles, 1 / unacc])
    sos_poles = np.concatenate([acc, np.zeros(d + 2 * nu)])
    sos = scipy.signal.zpk2sos(sos_zeros, sos_poles, float(np.real(gain)))
    sos.setflags(write=False)
    return ZPETCFilter(
        sos=sos,
        preview=d + nu,
        sample_rate_hz=dm.sample_rate_hz,
        acceptable_zeros=acc,
        unacceptable_zeros=unacc,
        relative_degree=d,
    )


def _whole_periods(trajectory: Trajectory) -> bool:
    """True when the record is a whole number of periods on the sample grid."""
    cycles = trajectory.n_samples * trajectory.frequency_hz / trajectory.sample_rate_hz
    return abs(cycles - round(cycles)) < 1e-9 and round(cycles) >= 1


def zpetc_input(
    model: ActuatorModel, trajectory: Trajectory, strategy: ZPETC | None = None
) -> NDArray[np.float64]:
    """ZPETC input samples at ``trajectory.t_s`` for the ZOH-sampled ``model``.

    Meant to be played with a zero-order hold (``simulate(..., hold="zoh")``): then the
    sampled output is ``T(w) y_d`` with zero phase (see :class:`ZPETCFilter`). Periodic
    trajectories give the periodic steady-state input; finite moves start from rest.
    """
    if trajectory.unit != model.output_unit:
        raise StickslipError(
            f"trajectory is in {trajectory.unit} but the model's output is in "
            f"{model.output_unit}; give the amplitude in {model.output_unit}"
        )
    filt = zpetc_filter(model, trajectory.sample_rate_hz, strategy)
    if trajectory.periodic and not _whole_periods(trajectory):
        spec = trajectory.spectrum
        c = filt.frequency_response(spec.frequencies_hz)
        u = sample_series(spec.scaled(c), trajectory.sample_rate_hz, trajectory.n_samples)[0]
        return np.asarray(u)
    return filt.apply(trajectory.y, periodic=trajectory.periodic)


# ---------------------------------------------------------------------------- comparison
InputFunction = Callable[[ActuatorModel, Trajectory], NDArray[np.float64]]


@dataclass(frozen=True)
class ComparisonRow:
    """One method on one trajectory. Errors are ``y - y_d`` (output unit); for a periodic
    trajectory on the periodic steady state, for a finite move over the whole record from
    rest. ``peak_input`` is max |u| (input unit)."""

    method: str
    frequency_hz: float
    periodic: bool
    max_error: float
    rms_error: float
    peak_input: float
    output_unit: str
    input_unit: str


def steady_state_output(
    model: ActuatorModel,
    u: ArrayLike,
    sample_rate_hz: float,
    *,
    hold: Hold = "zoh",
    tolerance: float = 1e-10,
) -> NDArray[np.float64]:
    """Output on the periodic steady state for the N-periodic input ``u`` (one record).

    The input is repeated until the slowest pole's transient has decayed to ``tolerance``
    and the last repetition is returned (works with every hold).
    """
    u = np.asarray(u, dtype=float).ravel()
    record = u.size / sample_rate_hz
    reps = 1 + math.ceil(model.settling_time_s(tolerance) / record)
    y = simulate(model, np.tile(u, reps), sample_rate_hz, hold=hold).y
    return np.asarray(y[-u.size :])


def compare_methods(
    model: ActuatorModel,
    trajectories: Iterable[Trajectory],
    methods: Mapping[str, InputFunction],
    *,
    hold: Hold = "zoh",
    plant: ActuatorModel | None = None,
) -> list[ComparisonRow]:
    """Max and RMS tracking error and peak input of each method on each trajectory.

    ``methods`` maps a name to a function ``(model, trajectory) -> input samples at
    trajectory.t_s``. Inputs are played with ``hold`` (default ``"zoh"``, what a DAC does)
    into ``plant`` (default: the model itself; pass a perturbed model for model error).
    Periodic trajectories must be whole numbers of periods (steady state by repetition).
    """
    plant = model if plant is None else plant
    rows = []
    for tr in trajectories:
        fs = tr.sample_rate_hz
        if tr.periodic and not _whole_periods(tr):
            raise StickslipError(
                "a periodic trajectory to compare must hold a whole number of periods on the "
                f"sample grid ({tr.frequency_hz:g} Hz at {fs:g} Hz); change cycles or the rate"
            )
        for name, fn in methods.items():
            u = np.asarray(fn(model, tr), dtype=float)
            if u.shape != tr.t_s.shape:
                raise StickslipError(
                    f"method {name!r} returned {u.shape} samples, expected {tr.t_s.shape}"
                )
            if tr.periodic:
                y = steady_state_output(plant, u, fs, hold=hold)
            else:
                y = simulate(plant, u, fs, hold=hold).y
            e = y - tr.y
            rows.append(
                ComparisonRow(
                    method=name,
                    frequency_hz=float(tr.frequency_hz),
                    periodic=bool(tr.periodic),
                    max_error=float(np.max(np.abs(e))),
                    rms_error=float(np.sqrt(np.mean(e**2))),
                    peak_input=float(np.max(np.abs(u))),
                    output_unit=model.output_unit,
                    input_unit=model.input_unit,
                )
            )
    return rows
