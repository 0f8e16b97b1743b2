"""Feedforward inputs: DC-gain (Eq. 1), exact inversion (Eqs. 6-9), periodic inversion.

All three are strategies passed to :func:`feedforward`::

    ff = feedforward(model, trajectory, method=ExactInverse())

Exact inversion follows the paper: the state is split into normal-form coordinates
``xi = [y, y', ..., y^(r-1)]`` and internal coordinates ``eta``; the internal dynamics
``eta' = A_eta eta + B_xi xi_d`` (eigenvalues: the model's zeros) is integrated forward in time
(exactly, with a cubic Hermite hold on xi_d built from the trajectory's exact derivatives), and
the input follows from Eq. (7), ``u = (y_d^(r) - C A^r x_ref) / (C A^(r-1) B)``. It works block
by block with its state carried over (:func:`exact_inverse_blocks`).

The continuous-time model is inverted, never the zero-order-hold discretization: G(z) of the
paper's model has a sampling zero outside the unit circle, so 1/G(z) diverges.
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Literal, Protocol, Union, cast, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from .._actuator.kernels import (
    inverse_params,
    inverse_recursion,
    inverse_state,
    inverse_stream,
    slew_limit,
)
from .._actuator.simulate import (
    Hold,
    periodic_initial_state,
    polynomial_hold,
    quintic_hermite_weights,
)
from .._errors import InputLimitError, ModelError, StickslipError
from .._feedforward.shaping import InputShaping
from .._feedforward.zpetc import ZPETC
from .._model.model import ActuatorModel
from .._waveform.spectral import Spectrum, sample_series
from .._waveform.waveform import Trajectory


class StickslipWarning(UserWarning):
    """Something was changed to make a request work (e.g. an input was clipped)."""


# ---------------------------------------------------------------------------- methods
@dataclass(frozen=True)
class DCGain:
    """u = y_d / K_dc (Eq. 1): ignores the actuator's dynamics."""

    name: str = "dc-gain"


@dataclass(frozen=True)
class ExactInverse:
    """Causal exact inversion, Eqs. (6)-(9), for minimum-phase models.

    ``internal_state``: ``"zero"`` starts the internal dynamics at eta = 0 (with the trajectory
    starting at rest, the actuator starts at rest); ``"periodic"`` starts it on its periodic
    steady state (periodic trajectories only), which removes the start-up transient; ``"auto"``
    (default) is ``"periodic"`` for periodic trajectories and ``"zero"`` for finite moves.
    The trajectory must carry derivatives up to r + 1 (Remark 2; y_d^(3) in Eq. (9)).
    """

    internal_state: Literal["auto", "zero", "periodic"] = "auto"
    name: str = "inverse"


@dataclass(frozen=True)
class PeriodicInverse:
    """Inversion in the frequency domain: U_k = Y_k / G(j w_k) for each harmonic.

    Exact in periodic steady state and valid for non-minimum-phase models (the result is the
    bounded, noncausal periodic inverse). On a finite move the record is treated as one period,
    so it must end with enough rest for the inverse to settle.
    """

    name: str = "periodic"


@runtime_checkable
class SampledMethod(Protocol):
    """A feedforward method that maps the desired samples to input samples (e.g. ZPETC on the
    sampled model, input shaping). ``feedforward`` adds the initial state and, for periodic
    trajectories, the input's Fourier series."""

    @property
    def name(self) -> str: ...

    def input_for(self, model: ActuatorModel, trajectory: Trajectory) -> NDArray[np.float64]: ...


Method = Union[  # forward references to the stable-inversion strategies defined later
    DCGain,
    ExactInverse,
    PeriodicInverse,
    SampledMethod,
    "NoncausalInverse",
    "PreviewInverse",
    "OptimalInverse",
    "BandLimitedInverse",
]

# Imported here, after the strategies above exist: _stable_inverse imports this module.
from .._feedforward.stable import (  # noqa: E402
    BandLimitedInverse,
    NoncausalInverse,
    OptimalInverse,
    PreviewInverse,
)

METHODS: dict[str, Method] = {
    "dc-gain": DCGain(),
    "inverse": ExactInverse(),
    "periodic": PeriodicInverse(),
    "noncausal": NoncausalInverse(),
    "optimal": OptimalInverse(),
    "zpetc": ZPETC(),
    "input-shaping": InputShaping(),
}


@dataclass(frozen=True)
class InputLimits:
    """Amplifier limits: output range [low, high] (input unit) and optional slew rate (unit/s).

    With ``clip`` an input beyond the limits is clipped (and rate-limited) with a warning;
    otherwise it raises :class:`InputLimitError`.
    """

    low: float = -150.0
    high: float = 150.0
    slew_per_s: float | None = None
    clip: bool = False

    def __post_init__(self) -> None:
        if not (self.low < self.high):  # also refuses NaN; +-inf means no limit on that side
            raise StickslipError(f"input range must have low < high, got [{self.low}, {self.high}]")
        if self.slew_per_s is not None and not (
            math.isfinite(self.slew_per_s) and self.slew_per_s > 0
        ):
            raise StickslipError(f"slew-rate limit must be positive, got {self.slew_per_s!r}")


@dataclass(frozen=True, eq=False)
class Feedforward:
    """A feedforward input for a desired trajectory.

    ``input`` (model input unit) at ``t_s``; ``initial_state`` is the model state (of
    ``model.state_space()``) at t = 0 under which the input tracks exactly — zero when the
    trajectory starts at rest. ``spectrum`` is the input's Fourier series when it was computed
    in the frequency domain, else None.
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


# ---------------------------------------------------------------------------- normal form
@dataclass(frozen=True)
class NormalForm:
    """The normal-form coordinates of Eq. (8) and the internal dynamics of Eq. (9).

    Time is scaled by ``time_scale`` (rad/s, the geometric mean of the pole magnitudes) so that
    all matrices are of order one: with tau = time_scale * t and
    xi = [y, dy/dtau, ..., d^(r-1)y/dtau^(r-1)] = [C; CA_n; ...; CA_n^(r-1)] x, eta = N x
    (N B = 0, A_n = A / time_scale), the internal dynamics is
    ``d eta/dtau = a_eta eta + b_xi xi`` and Eq. (7) reads ``u = (d^r y/dtau^r - ca_r x) / cab``.
    The eigenvalues of ``a_eta * time_scale`` are the model's zeros (rad/s).

    Accuracy note: a zero that nearly cancels a pole makes T ill-conditioned, and the time-domain
    inverse then loses digits in proportion to cond(T); the periodic inverse does not.
    """

    r: int
    time_scale: float
    t: NDArray[np.float64]
    t_inv: NDArray[np.float64]
    a_eta: NDArray[np.float64]
    b_xi: NDArray[np.float64]
    ca_r: NDArray[np.float64]
    cab: float

    @classmethod
    def of(cls, model: ActuatorModel) -> NormalForm:
        ss = model.state_space()
        r = model.relative_degree
        if r == 0:
            raise ModelError(
                "exact inversion in the time domain needs relative degree >= 1; this model is "
                "biproper (u = (y - C x)/D): use the periodic inverse"
            )
        w0 = float(np.exp(np.mean(np.log(np.abs(model.poles_rad_s())))))
        a, b, c = ss.a / w0, ss.b / w0, ss.c
        rows = [c]
        for _ in range(r - 1):
            rows.append(rows[-1] @ a)
        xi_rows = np.vstack(rows)  # (r, n)
        cab = float((rows[-1] @ b)[0, 0])
        # N: n - r orthonormal rows orthogonal to B and to C, ..., CA^(r-2) (each normalized
        # first, so that their scales do not decide what counts as independent)
        vecs = np.hstack([b, xi_rows[:-1].T]) if r > 1 else b
        vecs = vecs / np.linalg.norm(vecs, axis=0)
        _, _, vt = np.linalg.svd(vecs.T)
        nmat = vt[r:]  # (n - r, n)
        t = np.vstack([xi_rows, nmat])
        t_inv = np.linalg.inv(t)
        ca_r = rows[-1] @ a
        nat = nmat @ a @ t_inv
        return cls(
            r=r,
            time_scale=w0,
            t=t,
            t_inv=t_inv,
            a_eta=nat[:, r:],
            b_xi=nat[:, :r],
            ca_r=ca_r,
            cab=cab,
        )

    @property
    def n_internal(self) -> int:
        return int(self.a_eta.shape[0])

    def scale_derivatives(self, derivatives: NDArray[np.float64]) -> NDArray[np.float64]:
        """Rows d^k y/dt^k -> d^k y/dtau^k."""
        k = np.arange(derivatives.shape[0]).reshape(-1, 1)
        return np.asarray(derivatives / self.time_scale**k)


@dataclass(frozen=True)
class InversePlan:
    """Precomputed exact discretization of the internal dynamics at one sample rate."""

    model: ActuatorModel
    sample_rate_hz: float
    form: NormalForm
    phi: NDArray[np.float64]
    weights: tuple[NDArray[np.float64], ...]

    @classmethod
    def build(cls, model: ActuatorModel, sample_rate_hz: float) -> InversePlan:
        if not model.is_minimum_phase:
            raise ModelError(
                "the model has zeros in the right half plane (non-minimum phase), so its causal "
                "exact inverse is unbounded; use the periodic inverse (--method periodic) or a "
                "noncausal stable inverse"
            )
        form = NormalForm.of(model)
        h = form.time_scale / sample_rate_hz  # step in scaled time
        if form.n_internal:
            phi, gammas = polynomial_hold(form.a_eta, form.b_xi, h, degree=5)
            weights = quintic_hermite_weights(gammas, h)
        else:
            phi, weights = np.zeros((0, 0)), tuple(np.zeros((0, form.r)) for _ in range(6))
        return cls(model, sample_rate_hz, form, phi, tuple(weights))

    def run(
        self, derivatives: NDArray[np.float64], eta0: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Input over one block and the internal state at its last sample.

        ``derivatives`` has rows y_d, y_d', ..., y_d^(r+1) (at least r + 2 rows, time in s):
        the internal dynamics is integrated with a quintic Hermite hold on
        xi_d = [y_d, ..., y_d^(r-1)] (6th-order accurate), and Eq. (7) gives the input.
        """
        r = self.form.r
        if self.stream_params is not None:  # the same recursion, bit for bit, faster
            state = inverse_state(eta0, r)
            u = inverse_stream(derivatives[: r + 2], self.stream_params, r, state)
            return u, state[: self.form.n_internal].copy()
        d = self.form.scale_derivatives(derivatives[: r + 2])
        k = self.form.ca_r[0] @ self.form.t_inv  # u = (y^(r) - k [xi; eta]) / cab
        weights = np.stack(self.weights) if self.form.n_internal else np.zeros((6, 0, r))
        return inverse_recursion(self.phi, weights, k[:r], k[r:], self.form.cab, d, eta0)

    @functools.cached_property
    def stream_params(self) -> NDArray[np.float64] | None:
        """The plan packed for the stream kernel (``kernels.inverse_params``), or None when it
        does not fit (more than four internal states, or relative degree above 3)."""
        r = self.form.r
        k = self.form.ca_r[0] @ self.form.t_inv
        weights = np.stack(self.weights) if self.form.n_internal else np.zeros((6, 0, r))
        return inverse_params(self.phi, weights, k[:r], k[r:], self.form.cab, self.form.time_scale)

    def reference_state(
        self, derivatives_at_0: NDArray[np.float64], eta0: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Model state at the first sample: x_ref = T^-1 [xi_d(0); eta(0)]."""
        xi = self.form.scale_derivatives(derivatives_at_0.reshape(-1, 1))[: self.form.r, 0]
        return np.asarray(self.form.t_inv @ np.concatenate([xi, eta0]))


def _periodic_solution(
    a: NDArray[np.float64], drive: NDArray[np.complex128], omega: NDArray[np.float64]
) -> NDArray[np.float64]:
    """x(0) of the periodic solution of x' = a x + sum_k 2 Re[drive_k e^{j omega_k t}]."""
    n = a.shape[0]
    mats = 1j * omega[:, None, None] * np.eye(n)[None] - a[None]
    v = np.linalg.solve(mats, drive[..., None])[..., 0]  # (K, n)
    weights = np.where(omega == 0, 1.0, 2.0)
    return np.asarray(np.real(weights @ v))


def periodic_internal_state(form: NormalForm, spectrum: Spectrum) -> NDArray[np.float64]:
    """eta(0) on the periodic steady state of the internal dynamics driven by xi_d."""
    if not form.n_internal:
        return np.zeros(0)
    w = 2 * np.pi * spectrum.frequencies_hz / form.time_scale  # per unit of scaled time
    xi = np.stack(
        [spectrum.derivative_coefficients(m) / form.time_scale**m for m in range(form.r)], axis=1
    )  # (K, r)
    return _periodic_solution(form.a_eta, xi @ form.b_xi.T, w)


def exact_inverse_blocks(
    model: ActuatorModel,
    blocks: Iterable[NDArray[np.float64]],
    sample_rate_hz: float,
    *,
    eta0: NDArray[np.float64] | None = None,
) -> Iterator[NDArray[np.float64]]:
    """Stream the exact inverse input block by block (state carried over between blocks).

    Each block is an array of rows y_d, y_d', ..., y_d^(r+1) (shape (>= r + 2, n_k)) of
    consecutive samples; the input samples of each block are yielded in turn, so an endless
    drive never has to be held in memory.
    """
    plan = InversePlan.build(model, sample_rate_hz)
    eta = np.zeros(plan.form.n_internal) if eta0 is None else np.asarray(eta0, dtype=float)
    params = plan.stream_params
    r = plan.form.r
    state = inverse_state(eta, r) if params is not None else None
    last: NDArray[np.float64] | None = None
    for block in blocks:
        block = np.asarray(block, dtype=float)
        if block.shape[0] < r + 2:
            raise StickslipError(
                f"each block needs derivatives up to order {r + 1} ({r + 2} rows), "
                f"got {block.shape[0]}"
            )
        if block.shape[1] == 0:
            continue
        if params is not None and state is not None:  # state carried in place
            u = inverse_stream(block[: r + 2], params, r, state)
        elif last is None:
            u, eta = plan.run(block, eta)
            last = block[:, -1:]
        else:
            u, eta = plan.run(np.hstack([last, block]), eta)
            u = u[1:]
            last = block[:, -1:]
        yield u


# ---------------------------------------------------------------------------- entry point
def _check_trajectory(model: ActuatorModel, trajectory: Trajectory, need: int) -> None:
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


def feedforward(
    model: ActuatorModel,
    trajectory: Trajectory,
    method: Method | None = None,
    *,
    limits: InputLimits | None = None,
) -> Feedforward:
    """The input that makes ``model`` follow ``trajectory`` by the given method."""
    method = ExactInverse() if method is None else method
    n = model.state_space().order
    spectrum: Spectrum | None = None
    hold: Hold = "cubic"
    fs = trajectory.sample_rate_hz
    if isinstance(method, DCGain):
        _check_trajectory(model, trajectory, 0)
        u = trajectory.y / model.dc_gain
        spectrum = trajectory.spectrum.scaled(1.0 / model.dc_gain)
        x0 = periodic_state(model, spectrum) if trajectory.periodic else np.zeros(n)
    elif isinstance(method, ExactInverse):
        r = model.relative_degree
        _check_trajectory(model, trajectory, r + 1)
        plan = InversePlan.build(model, fs)
        start = method.internal_state
        if start == "auto":
            start = "periodic" if trajectory.periodic else "zero"
        if start == "periodic":
            if not trajectory.periodic:
                raise StickslipError(
                    "internal_state='periodic' needs a periodic trajectory; use 'zero' for moves"
                )
            eta0 = periodic_internal_state(plan.form, trajectory.spectrum)
        elif start == "zero":
            eta0 = np.zeros(plan.form.n_internal)
        else:
            raise StickslipError(
                f"unknown internal_state {start!r}; use 'auto', 'zero' or 'periodic'"
            )
        u, _ = plan.run(trajectory.derivatives[: r + 2], eta0)
        x0 = plan.reference_state(trajectory.derivatives[:, 0], eta0)
    elif isinstance(method, PeriodicInverse):
        _check_trajectory(model, trajectory, 0)
        spec = trajectory.spectrum
        g = model.frequency_response(spec.frequencies_hz)
        if np.any(np.abs(g) == 0):
            raise ModelError(
                "the model has a zero on the imaginary axis at a harmonic; "
                "it cannot be inverted there"
            )
        spectrum = spec.scaled(1.0 / g)
        u = sample_series(spectrum, fs, trajectory.n_samples)[0]
        x0 = periodic_state(model, spectrum)
        if not trajectory.periodic:
            edge = max(abs(u[0]), abs(u[-1]))
            if edge > 1e-6 * max(np.max(np.abs(u)), 1e-300):
                tail = 14 * max(model.internal_time_constant_s(), 1 / (2 * np.pi * 1e3))
                raise StickslipError(
                    "the finite move is too short for the periodic inverse to settle "
                    f"(input {edge:.3g} {model.input_unit} at the ends); add rest: settle_s >= "
                    f"{tail:.3g} s"
                )
    elif isinstance(
        method, NoncausalInverse | PreviewInverse | OptimalInverse | BandLimitedInverse
    ):
        from .._feedforward.stable import inverse_input

        inv = inverse_input(model, trajectory, method)
        u, x0, spectrum = inv.input, inv.initial_state, inv.spectrum
    elif hasattr(method, "input_for"):
        u = np.asarray(method.input_for(model, trajectory), dtype=float)
        hold = cast(Hold, getattr(method, "hold", "cubic"))
        spectrum = _sampled_spectrum(u, trajectory)
        x0 = np.zeros(n)
        if spectrum is not None:
            per = round(trajectory.sample_rate_hz * trajectory.period_s)
            x0 = (
                periodic_initial_state(model, u[:per], fs, hold=hold)
                if hold != "cubic"
                else periodic_state(model, spectrum)
            )
    else:
        raise StickslipError(f"unknown feedforward method {method!r}")
    u = np.asarray(u, dtype=float)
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
        initial_state=np.asarray(x0, dtype=float),
        spectrum=spectrum,
        clipped=clipped,
        hold=hold,
    )


def _sampled_spectrum(u: NDArray[np.float64], trajectory: Trajectory) -> Spectrum | None:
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


def periodic_state(model: ActuatorModel, input_spectrum: Spectrum) -> NDArray[np.float64]:
    """Model state at t = 0 on the periodic steady state driven by the input series."""
    ss = model.state_space()
    w = 2 * np.pi * input_spectrum.frequencies_hz
    drive = input_spectrum.coefficients[:, None] * ss.b[:, 0][None, :]
    return _periodic_solution(ss.a, drive, w)


def apply_limits(
    u: NDArray[np.float64], sample_rate_hz: float, limits: InputLimits
) -> tuple[NDArray[np.float64], bool]:
    """Check (or clip) an input against amplifier limits; returns (input, clipped)."""
    clipped = False
    over = np.maximum(u - limits.high, limits.low - u)
    k = int(np.argmax(over))
    if over[k] > 0:
        msg = (
            f"input reaches {u[k]:.4g} at t = {k / sample_rate_hz:.6g} s, outside the amplifier "
            f"range [{limits.low:g}, {limits.high:g}] by {over[k]:.4g}"
        )
        if not limits.clip:
            raise InputLimitError(
                msg + "; lower the amplitude, raise the range, or allow clipping (--clip)",
                size=float(over[k]),
                time_s=k / sample_rate_hz,
            )
        warnings.warn(msg + "; clipped", StickslipWarning, stacklevel=3)
        u = np.clip(u, limits.low, limits.high)
        clipped = True
    if limits.slew_per_s is not None and u.size > 1:
        rate = np.abs(np.diff(u)) * sample_rate_hz
        k = int(np.argmax(rate))
        if rate[k] > limits.slew_per_s * (1 + 1e-12):
            msg = (
                f"input slews at {rate[k]:.4g} per s at t = {k / sample_rate_hz:.6g} s, above the "
                f"limit {limits.slew_per_s:g} per s"
            )
            if not limits.clip:
                raise InputLimitError(
                    msg + "; lower the amplitude or frequency, or allow clipping (--clip)",
                    size=float(rate[k] - limits.slew_per_s),
                    time_s=k / sample_rate_hz,
                )
            warnings.warn(msg + "; rate-limited", StickslipWarning, stacklevel=3)
            u = slew_limit(u, limits.slew_per_s / sample_rate_hz)
            clipped = True
    return u, clipped
