"""Stable inversion: noncausal (Devasia, Chen and Paden 1996) and preview-based (Zou and Devasia
1999), and the base of the methods solved into an :class:`InverseInput`.

:class:`StableMethod` is the base of these two methods and of the frequency-domain ones of
:mod:`~stickslip._feedforward.optimal`: each is a small frozen dataclass, solved by its
:meth:`~StableMethod.inverse` (or :func:`inverse_input`, or the function named after it) into an
:class:`InverseInput`: the input samples at ``trajectory.t_s``, the model state (of
``model.state_space()``) at t = 0 under which that input does what the method promises, and,
for the frequency-domain methods, the input's Fourier series.

``NoncausalInverse()`` -- stable inversion (Devasia, Chen and Paden, IEEE TAC 41(7), 1996)
    In the normal form of :class:`NormalForm` (time scaled by ``time_scale``), the internal
    dynamics ``eta' = a_eta eta + b_xi xi_d`` is split by an ordered real Schur form and a
    Sylvester block-diagonalization ``eta = V [z_s; z_u]`` into a stable part (the zeros in the
    left half plane) and an unstable part (the zeros in the right half plane). The bounded
    solution is

        z_s(t) = int_{-inf}^t e^{A_s (t - tau)} B_s xi_d(tau) dtau     (integrated forward)
        z_u(t) = -int_t^{inf} e^{A_u (t - tau)} B_u xi_d(tau) dtau     (integrated backward)

    each discretized exactly for a quintic Hermite hold on xi_d (values, first and second
    derivatives from the trajectory's exact derivatives), as :class:`InversePlan` does forward.
    The input ``u = (y_d^(r) - C A^r x_ref) / (C A^(r-1) B)`` then starts before the output moves
    (pre-actuation, decaying backwards like exp(Re(z_u) t)) and goes on after it stops
    (post-actuation, decaying like exp(Re(z_s) t)). A finite move (``trajectory.periodic`` False)
    must hold that much rest before and after the motion, else it is refused with the times
    needed (:func:`actuation_times`); :func:`with_lead_in` moves trailing rest (``settle_s`` of
    :func:`finite_move`) ahead of the motion. A periodic trajectory is inverted on its periodic
    steady state. For a minimum-phase model this is the causal exact inverse.

``PreviewInverse(preview_s)`` -- Zou and Devasia, ASME JDSMC 121(4), 1999
    The backward integral is truncated to [t, t + T_p], so the input at t needs the trajectory
    only up to t + T_p (computable online with that preview). With the full backward solution
    ``z_u``, the truncated one is exactly ``z_u(t) - e^{-A_u T_p} z_u(t + T_p)``; the preview is
    rounded to whole samples. The truncation error decays as exp(-Re(z_u) T_p):
    :func:`preview_needed_s` and :func:`preview_error_bound`.

The frequency-domain methods treat a finite move as one period of its record, so the record
must end with enough rest for the (noncausal) input to settle; it is refused otherwise. How much
rest a finite move needs for these methods: :func:`noncausal_rest`.

With a DAC's hold (``hold="zoh"`` or ``"foh"``) every method here inverts the held model on its
samples instead (:mod:`~stickslip._feedforward.held`): the zeros outside the unit circle (the
sampling zeros and the images of right-half-plane zeros) are integrated backward in time,
the others forward; the preview inverse truncates the backward part to ``preview_s`` (whole
samples). Periodic trajectories: the held periodic steady state (exactly, in the frequency
domain).
"""

from __future__ import annotations

import math
from abc import abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numba
import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from .._actuator.simulate import Hold, polynomial_hold, quintic_hermite_weights, simulate
from .._budget import check_size
from .._errors import ModelError, MoveRestError, StickslipError
from .._model.model import ActuatorModel
from .._waveform.spectral import Spectrum, sample_series
from .._waveform.waveform import Trajectory
from .base import FeedforwardMethod, MethodOutput, MoveRest, check_trajectory
from .held import HeldInverse, check_move_edges, held_periodic_inverse, held_periodic_state
from .normalform import NormalForm, periodic_internal_state

__all__ = [
    "ActuationTimes",
    "InternalSplit",
    "InverseInput",
    "NoncausalInverse",
    "PreviewError",
    "PreviewInverse",
    "StableMethod",
    "actuation_times",
    "held_preview_needed_s",
    "impulse_response_l1",
    "inverse_input",
    "noncausal_inverse",
    "noncausal_rest",
    "preview_error_bound",
    "preview_inverse",
    "preview_needed_s",
    "with_lead_in",
]

#: relative size of the input at a finite move's record ends above which it is refused
_EDGE_TOL = 1e-6
#: relative level below which a trajectory counts as at rest
_REST_TOL = 1e-9


# ---------------------------------------------------------------------------- strategies
class StableMethod(FeedforwardMethod):
    """A method solved into an :class:`InverseInput` (noncausal, preview, optimal,
    band-limited). Its input may start before the motion and go on after it: a finite move gets
    the rest of :func:`noncausal_rest`."""

    @abstractmethod
    def inverse(self, model: ActuatorModel, trajectory: Trajectory) -> InverseInput:
        """The method's :class:`InverseInput` for ``trajectory``."""

    def compute(self, model: ActuatorModel, trajectory: Trajectory) -> MethodOutput:
        """The input, initial state and spectrum of :meth:`inverse`."""
        inv = self.inverse(model, trajectory)
        return MethodOutput(inv.input, inv.initial_state, inv.spectrum, self.hold)

    def finite_move_rest(self, model: ActuatorModel) -> MoveRest:
        """Pre- and post-actuation rest (:func:`noncausal_rest`)."""
        return noncausal_rest(model)


@dataclass(frozen=True)
class NoncausalInverse(StableMethod):
    """Noncausal stable inversion (Devasia, Chen, Paden 1996): bounded for any zeros off the
    imaginary axis.

    Parameters
    ----------
    tolerance
        A finite move is refused when the input at either end of its record exceeds this
        fraction of its peak (not enough rest for pre-/post-actuation).
    name
        The method's name in results (default ``"noncausal"``).
    hold
        ``"cubic"`` (default): the continuous model; ``"zoh"`` / ``"foh"``: the held model, its
        zeros outside the unit circle (the sampling zeros too) backward in time.
    """

    tolerance: float = _EDGE_TOL
    name: str = "noncausal"
    hold: Hold = "cubic"

    def derivatives_needed(self, model: ActuatorModel) -> int:
        """r + 1, as the exact inverse; none with a DAC's hold (the samples are inverted)."""
        return model.relative_degree + 1 if self.hold == "cubic" else 0

    def inverse(self, model: ActuatorModel, trajectory: Trajectory) -> InverseInput:
        """:func:`noncausal_inverse` with this method."""
        return noncausal_inverse(model, trajectory, self)


@dataclass(frozen=True)
class PreviewInverse(StableMethod):
    """Preview-based stable inversion (Zou and Devasia 1999).

    Parameters
    ----------
    preview_s
        Preview time in seconds (rounded to whole samples); :func:`preview_needed_s` gives
        what an accuracy needs. With a DAC's hold the preview also covers the sampling zeros
        (:func:`held_preview_needed_s`); None there means what an accuracy of 1e-6 needs at the
        trajectory's sample rate.
    tolerance
        As for :class:`NoncausalInverse`.
    name
        The method's name in results (default ``"preview"``).
    hold
        ``"cubic"`` (default): the continuous model; ``"zoh"`` / ``"foh"``: the held model, its
        backward part (sampling zeros, right-half-plane zeros) truncated to the preview.
    """

    preview_s: float | None
    tolerance: float = _EDGE_TOL
    name: str = "preview"
    hold: Hold = "cubic"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.preview_s is None:
            if self.hold == "cubic":
                raise StickslipError(
                    "preview_s=None (what 1e-6 needs at the sample rate) is for a DAC's hold; "
                    "give the preview time, e.g. preview_needed_s(model, 1e-6)"
                )
            return
        if not (math.isfinite(self.preview_s) and self.preview_s >= 0):
            raise StickslipError(
                f"preview_s must be a non-negative number of seconds, got {self.preview_s!r}"
            )

    def derivatives_needed(self, model: ActuatorModel) -> int:
        """r + 1, as the exact inverse; none with a DAC's hold (the samples are inverted)."""
        return model.relative_degree + 1 if self.hold == "cubic" else 0

    def inverse(self, model: ActuatorModel, trajectory: Trajectory) -> InverseInput:
        """:func:`preview_inverse` with this method."""
        return preview_inverse(model, trajectory, self)

    @classmethod
    def from_settings(cls, model: ActuatorModel, settings: Mapping[str, Any]) -> PreviewInverse:
        """``preview_s`` as given, else what an accuracy of 1e-6 needs on ``model`` (with a
        DAC's hold: at the trajectory's sample rate, the sampling zeros included)."""
        hold = settings.get("hold", "cubic")
        t = settings.get("preview_s")
        if t is None and hold != "cubic":
            return cls(None, hold=hold)
        t = preview_needed_s(model, 1e-6) if t is None else t
        if not (math.isfinite(t) and t >= 0):
            raise StickslipError(f"--preview-s must be a non-negative time, got {t}")
        return cls(t, hold=hold)


# ---------------------------------------------------------------------------- results
@dataclass(frozen=True, eq=False)
class InverseInput:
    """What a method produced: ``input`` at ``t_s`` (model input unit), ``initial_state`` (of
    ``model.state_space()`` at t = 0; about zero for a finite move with enough rest) and, for
    frequency-domain methods, the input's Fourier series ``spectrum`` (else None).

    ``preview_samples`` is the preview used (whole samples; 0 unless a preview inverse)."""

    t_s: NDArray[np.float64]
    input: NDArray[np.float64]
    initial_state: NDArray[np.float64]
    spectrum: Spectrum | None
    method: str
    preview_samples: int = 0


@dataclass(frozen=True)
class ActuationTimes:
    """How long the noncausal input runs before (``pre_s``, set by the unstable zeros) and
    after (``post_s``, set by the stable zeros) the motion, to a relative ``tolerance``."""

    pre_s: float
    post_s: float
    tolerance: float


@dataclass(frozen=True)
class PreviewError:
    """The cost of a finite preview on one trajectory.

    ``input_error``: max |u_preview - u_noncausal| (input unit), computed exactly.
    ``tracking_error_bound``: ``impulse_l1 * input_error`` (output unit), a bound on
    max |y - y_d| with the model started from the noncausal inverse's initial state (rest for a
    finite move with enough pre-actuation room); ``impulse_l1`` = int |g(t)| dt (output/input).
    """

    preview_s: float
    input_error: float
    tracking_error_bound: float
    impulse_l1: float


# ---------------------------------------------------------------------------- the split
@dataclass(frozen=True)
class InternalSplit:
    """The internal dynamics split into stable and unstable parts, ``eta = v @ [z_s; z_u]``.

    ``v = Z [[I, X], [0, I]]`` with ``Z`` the orthogonal factor of the real Schur form ordered
    stable-first and ``X`` the Sylvester solution that removes the coupling block. In scaled
    time (``form.time_scale``): ``z_s' = a_s z_s + b_s xi``, ``z_u' = a_u z_u + b_u xi``;
    ``u = (y^(r) - k_xi xi - k_s z_s - k_u z_u) / form.cab``. ``condition`` is cond(v).
    """

    form: NormalForm
    v: NDArray[np.float64]
    v_inv: NDArray[np.float64]
    a_s: NDArray[np.float64]
    b_s: NDArray[np.float64]
    a_u: NDArray[np.float64]
    b_u: NDArray[np.float64]
    k_xi: NDArray[np.float64]
    k_s: NDArray[np.float64]
    k_u: NDArray[np.float64]
    condition: float

    @classmethod
    def of(cls, model: ActuatorModel) -> InternalSplit:
        form = NormalForm.of(model)
        r, ni = form.r, form.n_internal
        k = (form.ca_r[0] @ form.t_inv).astype(float)
        if ni == 0:
            empty = np.zeros((0, 0))
            return cls(
                form, empty, empty, empty, np.zeros((0, r)), empty, np.zeros((0, r)),
                k[:r], np.zeros(0), np.zeros(0), 1.0,
            )  # fmt: skip
        eig = np.linalg.eigvals(form.a_eta)
        scale = max(1.0, float(np.max(np.abs(eig))))
        on_axis = np.abs(eig.real) <= 1e-9 * scale
        if np.any(on_axis):
            z = eig[on_axis][0] * form.time_scale
            raise ModelError(
                f"the model has a zero on the imaginary axis ({z:.6g} rad/s); no bounded "
                "inverse exists: use the optimal or band-limited inverse"
            )
        t_mat, z_mat, ns = scipy.linalg.schur(form.a_eta, output="real", sort="lhp")
        ns = int(ns)
        t11, t12, t22 = t_mat[:ns, :ns], t_mat[:ns, ns:], t_mat[ns:, ns:]
        x = (
            scipy.linalg.solve_sylvester(t11, -t22, -t12)
            if 0 < ns < ni
            else np.zeros((ns, ni - ns))
        )
        # eta = Z W S z with W = [[I, X], [0, I]] and S scaling the columns of Z W to unit
        # length (a large X makes W alone ill-conditioned; Z W S is not, unless the stable and
        # unstable invariant subspaces are nearly parallel)
        w = np.eye(ni)
        w[:ns, ns:] = x
        sc = np.linalg.norm(w, axis=0)
        w_inv = np.eye(ni)
        w_inv[:ns, ns:] = -x
        v = (z_mat @ w) / sc
        v_inv = (w_inv @ z_mat.T) * sc[:, None]
        a_z = (t_mat * sc[:, None]) / sc[None, :]
        a_z[:ns, ns:] = 0.0
        b = v_inv @ form.b_xi
        kz = k[r:] @ v
        return cls(
            form=form,
            v=v,
            v_inv=v_inv,
            a_s=a_z[:ns, :ns].copy(),
            b_s=b[:ns],
            a_u=a_z[ns:, ns:].copy(),
            b_u=b[ns:],
            k_xi=k[:r],
            k_s=kz[:ns],
            k_u=kz[ns:],
            condition=float(np.linalg.cond(v)),
        )

    @property
    def n_stable(self) -> int:
        return int(self.a_s.shape[0])

    @property
    def n_unstable(self) -> int:
        return int(self.a_u.shape[0])


@numba.njit(cache=True, nogil=True)
def _recursion(phi, forcing, z0, out):
    # out[0] = z0; out[k + 1] = phi @ out[k] + forcing[k]
    n = phi.shape[0]
    for i in range(n):
        out[0, i] = z0[i]
    for k in range(forcing.shape[0]):
        for i in range(n):
            a = forcing[k, i]
            for m in range(n):
                a += phi[i, m] * out[k, m]
            out[k + 1, i] = a


def _integrate(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    h: float,
    v: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]],
    z0: NDArray[np.float64],
) -> NDArray[np.float64]:
    """States (N, n) of z' = a z + b v(t) at the samples, exact for a quintic Hermite hold.

    ``v`` = (v, v', v'') at the samples, each of shape (N, m), derivatives per unit of time of
    ``a``; ``h`` the sample step in that time.
    """
    n_samples = v[0].shape[0]
    out = np.empty((n_samples, a.shape[0]))
    if a.shape[0] == 0:
        return out
    phi, gammas = polynomial_hold(a, b, h, degree=5)
    w = quintic_hermite_weights(gammas, h)
    forcing = np.zeros((max(n_samples - 1, 0), a.shape[0]))
    for j in range(3):
        forcing += v[j][:-1] @ w[j].T + v[j][1:] @ w[3 + j].T
    _recursion(
        np.ascontiguousarray(phi),
        np.ascontiguousarray(forcing),
        np.ascontiguousarray(z0, dtype=np.float64),
        out,
    )
    return out


def _periodic_z(split: InternalSplit, spectrum: Spectrum, t: float) -> NDArray[np.float64]:
    """[z_s; z_u] at time t on the periodic steady state driven by the series."""
    f = spectrum.frequencies_hz
    shifted = spectrum.scaled(np.exp(2j * np.pi * f * t))
    eta = periodic_internal_state(split.form, shifted)
    return np.asarray(split.v_inv @ eta)


# ---------------------------------------------------------------------------- time domain
def _check(model: ActuatorModel, trajectory: Trajectory, need: int) -> None:
    check_trajectory(model, trajectory, need)


def _rest_s(trajectory: Trajectory) -> tuple[float, float]:
    """Rest (s) before the first and after the last sample where the trajectory moves."""
    d = trajectory.derivatives[:2]  # position and velocity: rest means not moving
    dev = np.abs(d - d[:, :1])
    scale = np.max(np.abs(d), axis=1, keepdims=True)
    moving = np.any(dev > _REST_TOL * np.maximum(scale, 1e-300), axis=0)
    idx = np.nonzero(moving)[0]
    fs = trajectory.sample_rate_hz
    if idx.size == 0:
        return math.inf, math.inf
    return idx[0] / fs, (trajectory.n_samples - 1 - idx[-1]) / fs


def _decay_time(a: NDArray[np.float64], time_scale: float, tolerance: float) -> float:
    """Smallest t (s) with ||expm(a * time_scale * t')||_2 <= tolerance for all t' >= t
    (a stable, in scaled time), by bisection from the slowest eigenvalue's estimate."""
    if a.shape[0] == 0:
        return 0.0
    rate = float(np.min(-np.linalg.eigvals(a).real))  # per unit scaled time
    t0 = math.log(1.0 / tolerance) / rate

    def norm(tau: float) -> float:
        return float(np.linalg.norm(scipy.linalg.expm(a * tau), 2))

    lo, hi = 0.0, t0
    while norm(hi) > tolerance:
        lo, hi = hi, 2 * hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if norm(mid) > tolerance else (lo, mid)
    return hi / time_scale


def actuation_times(model: ActuatorModel, tolerance: float = _EDGE_TOL) -> ActuationTimes:
    """Pre-actuation time (unstable zeros) and post-actuation time (stable zeros) of the
    noncausal inverse: the times over which the respective internal transients fall to
    ``tolerance`` (in the 2-norm of their state transition; for one real zero z it is
    ln(1/tolerance) / |Re z|)."""
    if not (0 < tolerance < 1):
        raise StickslipError(f"tolerance must lie in (0, 1), got {tolerance!r}")
    split = InternalSplit.of(model)
    w0 = split.form.time_scale
    return ActuationTimes(
        pre_s=_decay_time(-split.a_u, w0, tolerance),
        post_s=_decay_time(split.a_s, w0, tolerance),
        tolerance=tolerance,
    )


def noncausal_rest(model: ActuatorModel, *, post_factor: float = 1.0) -> MoveRest:
    """The rest a finite move needs for a noncausal input (periodic, noncausal, preview,
    optimal, band-limited inverses; ZPETC): after the motion, the post-actuation time of
    :func:`actuation_times` but at least 14 internal time constants (times ``post_factor``);
    before it, the pre-actuation time for a model with right-half-plane zeros (else none)."""
    times = actuation_times(model)
    post = max(times.post_s, 14 * model.internal_time_constant_s())
    if post_factor != 1.0:
        post *= post_factor
    pre = times.pre_s if not model.is_minimum_phase else 0.0
    return MoveRest(before_s=pre, after_s=post)


def _scaled_series(trajectory: Trajectory, split: InternalSplit, extra: int) -> NDArray[np.float64]:
    """Rows y, ..., y^(r+1) in scaled time; ``extra`` samples appended past the record (the
    periodic continuation, or rest for a finite move)."""
    r = split.form.r
    d = np.asarray(trajectory.derivatives[: r + 2], dtype=float)
    if extra:
        if trajectory.periodic:
            d = sample_series(
                trajectory.spectrum,
                trajectory.sample_rate_hz,
                trajectory.n_samples + extra,
                tuple(range(r + 2)),
            )
        else:
            pad = np.repeat(d[:, -1:], extra, axis=1)
            pad[1:] = 0.0
            d = np.hstack([d, pad])
    return split.form.scale_derivatives(d)


def _solve_time_domain(
    model: ActuatorModel, trajectory: Trajectory, preview_samples: int | None
) -> tuple[InternalSplit, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], int]:
    """Scaled derivatives, z_s, z_u (noncausal, or truncated to the preview) at the samples."""
    split = InternalSplit.of(model)
    r = split.form.r
    _check(model, trajectory, r + 1)
    n = trajectory.n_samples
    fs = trajectory.sample_rate_hz
    h = split.form.time_scale / fs
    p = 0 if preview_samples is None else preview_samples
    d = _scaled_series(trajectory, split, p)
    xi = (d[0:r].T, d[1 : r + 1].T, d[2 : r + 2].T)
    # stable part forward
    if trajectory.periodic:
        zs0 = _periodic_z(split, trajectory.spectrum, 0.0)[: split.n_stable]
    else:
        zs0 = np.zeros(split.n_stable)
    z_s = _integrate(split.a_s, split.b_s, h, tuple(x[:n] for x in xi), zs0)  # type: ignore[arg-type]
    # unstable part backward: w(sigma) = z_u(t_end - sigma), w' = -a_u w - b_u xi(t_end - sigma)
    m = d.shape[1]
    if trajectory.periodic:
        zu_end = _periodic_z(split, trajectory.spectrum, (m - 1) / fs)[split.n_stable :]
    else:
        zu_end = np.zeros(split.n_unstable)
    rev = (xi[0][::-1], -xi[1][::-1], xi[2][::-1])
    z_u = _integrate(-split.a_u, -split.b_u, h, rev, zu_end)[::-1]
    if preview_samples is not None and split.n_unstable:
        e = scipy.linalg.expm(-split.a_u * (p * h))
        z_u = z_u[:n] - z_u[p : p + n] @ e.T
    return split, d[:, :n], z_s, np.asarray(z_u[:n]), p


def _assemble(
    split: InternalSplit,
    d: NDArray[np.float64],
    z_s: NDArray[np.float64],
    z_u: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(u, u from z_s, u from z_u, x(0))."""
    r, cab = split.form.r, split.form.cab
    u_s = -(z_s @ split.k_s) / cab
    u_u = -(z_u @ split.k_u) / cab
    u = (d[r] - split.k_xi @ d[:r]) / cab + u_s + u_u
    eta0 = split.v @ np.concatenate([z_s[0], z_u[0]])
    x0 = split.form.t_inv @ np.concatenate([d[:r, 0], eta0])
    return u, u_s, u_u, np.asarray(x0)


def _refuse_short_record(
    model: ActuatorModel,
    trajectory: Trajectory,
    u: NDArray[np.float64],
    u_s: NDArray[np.float64],
    u_u: NDArray[np.float64],
    tolerance: float,
    what: str,
    pre_needed_s: float | None = None,
) -> None:
    peak = max(float(np.max(np.abs(u))), 1e-300)
    before, after = _rest_s(trajectory)
    times = actuation_times(model, tolerance)
    fs = trajectory.sample_rate_hz
    if abs(u_u[0]) > tolerance * peak or abs(u[0] - u_s[0] - u_u[0]) > tolerance * peak:
        need = times.pre_s if pre_needed_s is None else pre_needed_s
        if need <= before + 1.0 / fs:
            # the rest is there: the desired motion itself is not at rest at t = 0 to the
            # tolerance (its smoothed content reaches the sample rate: a floor more rest leaves)
            found = (
                f"the {what} does not start at rest (input {u[0]:.3g} {model.input_unit} at "
                f"t = 0, {abs(u[0]) / peak:.2g} of its peak, above the tolerance {tolerance:g}) "
                f"with {before:.3g} s of rest before the motion, more than the {need:.3g} s of "
                "pre-actuation the model needs"
            )
            raise MoveRestError(
                f"{found}: the smoothed waveform's content reaches the sample rate; smooth it "
                "more (Smoothing('gaussian', cutoff_hz), a lower cutoff, or a duty below 1)",
                diagnosis=found,
            )
        found = (
            f"the {what} needs about {need:.3g} s of pre-actuation before the motion (input "
            f"{u[0]:.3g} {model.input_unit} at t = 0) but the record has {before:.3g} s of rest "
            "before it"
        )
        add = math.ceil(need * 1e4) / 1e4
        raise MoveRestError(
            f"{found}; lengthen the pre-roll: add {add:g} s to "
            f"stickslip.finite_move(..., settle_s=...) and move that rest ahead with "
            f"stickslip.with_lead_in(trajectory, {add:g})",
            diagnosis=found,
        )
    if abs(u_s[-1]) > tolerance * peak:
        found = (
            f"the {what} needs about {times.post_s:.3g} s of post-actuation after the motion "
            f"(input {u[-1]:.3g} {model.input_unit} at the end) but the record has {after:.3g} s "
            "of rest after it"
        )
        if times.post_s <= after:
            raise MoveRestError(
                f"{found}: the smoothed waveform's content reaches the sample rate; smooth it "
                "more (Smoothing('gaussian', cutoff_hz), a lower cutoff, or a duty below 1)",
                diagnosis=found,
            )
        raise MoveRestError(
            f"{found}; add rest: finite_move(..., settle_s >= "
            f"{math.ceil(times.post_s * 1e4) / 1e4:g})",
            diagnosis=found,
        )


def noncausal_inverse(
    model: ActuatorModel, trajectory: Trajectory, method: NoncausalInverse | None = None
) -> InverseInput:
    """Bounded (noncausal) stable inverse input; see the module docstring."""
    method = NoncausalInverse() if method is None else method
    if method.hold != "cubic":
        return _held_inverse(model, trajectory, method.hold, None, method.tolerance, method.name)
    split, d, z_s, z_u, _ = _solve_time_domain(model, trajectory, None)
    u, u_s, u_u, x0 = _assemble(split, d, z_s, z_u)
    if not trajectory.periodic:
        _refuse_short_record(model, trajectory, u, u_s, u_u, method.tolerance, "noncausal inverse")
    return _result(trajectory, u, x0, None, method.name)


def preview_inverse(
    model: ActuatorModel, trajectory: Trajectory, method: PreviewInverse
) -> InverseInput:
    """Preview-based stable inverse (backward integral truncated to the preview window)."""
    fs = trajectory.sample_rate_hz
    if method.preview_s is not None:  # the record and the preview window past it
        check_size(
            trajectory.n_samples + method.preview_s * fs,
            8.0 * 4 * (model.relative_degree + 2),
            what="this preview inverse needs",
            fix="lower --preview-s",
        )
    if method.hold != "cubic":
        t = (
            held_preview_needed_s(model, fs, method.hold, 1e-6)
            if method.preview_s is None
            else method.preview_s
        )
        return _held_inverse(
            model, trajectory, method.hold, round(t * fs), method.tolerance, method.name
        )
    assert method.preview_s is not None
    p = round(method.preview_s * trajectory.sample_rate_hz)
    split, d, z_s, z_u, p = _solve_time_domain(model, trajectory, p)
    u, u_s, u_u, x0 = _assemble(split, d, z_s, z_u)
    if not trajectory.periodic:
        pre = min(p / trajectory.sample_rate_hz, actuation_times(model, method.tolerance).pre_s)
        _refuse_short_record(
            model, trajectory, u, u_s, u_u, method.tolerance, "preview inverse", pre
        )
    return _result(trajectory, u, x0, None, method.name, p)


def _held_inverse(
    model: ActuatorModel,
    trajectory: Trajectory,
    hold: Hold,
    preview: int | None,
    tolerance: float,
    name: str,
) -> InverseInput:
    """The noncausal (``preview`` None) or preview inverse of the held model."""
    _check(model, trajectory, 0)
    fs = trajectory.sample_rate_hz
    inv = HeldInverse.of(model, fs, hold)  # type: ignore[arg-type]
    if trajectory.periodic:
        desired = trajectory.spectrum
        if preview is not None:
            desired = desired.scaled(inv.periodic_factor(desired.frequencies_hz, preview))
        spec = held_periodic_inverse(model, desired, fs, hold)
        u = sample_series(spec, fs, trajectory.n_samples)[0]
        x0 = held_periodic_state(model, spec, fs, hold)
        return _result(trajectory, u, x0, spec, name, preview or 0)
    sol = inv.move(trajectory.y, preview)
    check_move_edges(
        model, trajectory.y, sol.u, hold=hold, what=f"{name} inverse", tolerance=tolerance,
        post=True,
    )  # fmt: skip
    return _result(trajectory, sol.u, sol.x0, None, name, preview or 0)


def held_preview_needed_s(
    model: ActuatorModel, sample_rate_hz: float, hold: Hold, accuracy: float
) -> float:
    """The preview (s, whole samples) the held model needs for ``accuracy``: the backward
    part's truncation (sampling zeros and right-half-plane zeros) leaves at most ``accuracy``
    of the desired output's scale (:meth:`~stickslip._feedforward.held.HeldInverse.preview_needed`).

    Parameters
    ----------
    model
        The continuous model.
    sample_rate_hz
        The DAC rate.
    hold
        ``"zoh"`` or ``"foh"``.
    accuracy
        In (0, 1).

    Returns
    -------
    float
        The preview time in seconds.
    """
    if not (0 < accuracy < 1):
        raise StickslipError(f"accuracy must lie in (0, 1), got {accuracy!r}")
    inv = HeldInverse.of(model, sample_rate_hz, hold)  # type: ignore[arg-type]
    return inv.preview_needed(accuracy) / sample_rate_hz


def preview_needed_s(model: ActuatorModel, accuracy: float) -> float:
    """Preview time (s) after which the truncation of the unstable internal dynamics leaves
    at most ``accuracy`` of it: the smallest T_p with ||exp(-A_u T_p)||_2 <= accuracy, i.e.
    ln(1/accuracy) / Re(z_u) for the slowest (real, simple) unstable zero z_u. 0 for a
    minimum-phase model.

    Parameters
    ----------
    model
        The model to invert.
    accuracy
        The share of the unstable internal transient left after the preview, in (0, 1).

    Returns
    -------
    float
        The preview time in seconds.
    """
    if not (0 < accuracy < 1):
        raise StickslipError(f"accuracy must lie in (0, 1), got {accuracy!r}")
    split = InternalSplit.of(model)
    return _decay_time(-split.a_u, split.form.time_scale, accuracy)


def impulse_response_l1(model: ActuatorModel) -> float:
    """int_0^inf |g(t)| dt (output/input unit), from the exactly sampled impulse response."""
    fast = float(np.max(np.abs(model.poles_rad_s())))
    fs = 40.0 * fast
    n = math.ceil(model.settling_time_s(1e-12) * fs) + 1
    b = model.state_space().b[:, 0]
    if model.relative_degree == 0:
        raise ModelError("a biproper model has an impulse in g(t); its L1 norm is unbounded")
    g = np.abs(simulate(model, np.zeros(n), fs, x0=b, hold="zoh").y)
    return float((np.sum(g) - 0.5 * (g[0] + g[-1])) / fs)


def preview_error_bound(
    model: ActuatorModel, trajectory: Trajectory, preview_s: float
) -> PreviewError:
    """What a preview of ``preview_s`` costs on ``trajectory`` (see :class:`PreviewError`)."""
    PreviewInverse(preview_s)  # validates (the continuous model's preview)
    p = round(preview_s * trajectory.sample_rate_hz)
    split, _, _, z_u_p, p = _solve_time_domain(model, trajectory, p)
    z_u = _solve_time_domain(model, trajectory, None)[3]
    du = ((z_u - z_u_p) @ split.k_u) / split.form.cab
    err = float(np.max(np.abs(du))) if du.size else 0.0
    l1 = impulse_response_l1(model)
    return PreviewError(
        preview_s=p / trajectory.sample_rate_hz,
        input_error=err,
        tracking_error_bound=l1 * err,
        impulse_l1=l1,
    )


# ---------------------------------------------------------------------------- helpers
def _result(
    trajectory: Trajectory,
    u: NDArray[np.float64],
    x0: NDArray[np.float64],
    spectrum: Spectrum | None,
    name: str,
    preview_samples: int = 0,
) -> InverseInput:
    u = np.asarray(u, dtype=float)
    x0 = np.asarray(x0, dtype=float)
    u.setflags(write=False)
    x0.setflags(write=False)
    return InverseInput(trajectory.t_s, u, x0, spectrum, name, preview_samples)


def inverse_input(
    model: ActuatorModel, trajectory: Trajectory, method: StableMethod
) -> InverseInput:
    """The :class:`InverseInput` of ``method`` (its :meth:`~StableMethod.inverse`)."""
    if not isinstance(method, StableMethod):
        raise StickslipError(f"unknown inversion method {method!r}")
    return method.inverse(model, trajectory)


def with_lead_in(trajectory: Trajectory, lead_in_s: float) -> Trajectory:
    """The finite move delayed by ``lead_in_s`` (whole samples): that much of its trailing rest
    is moved before the motion (a circular shift of its exact Fourier series), giving room for
    pre-actuation. Build the move with ``finite_move(..., settle_s=...)`` long enough."""
    if trajectory.periodic:
        raise StickslipError("with_lead_in applies to finite moves, not periodic trajectories")
    fs = trajectory.sample_rate_hz
    k = round(lead_in_s * fs)
    if not (math.isfinite(lead_in_s) and k >= 0):
        raise StickslipError(f"lead_in_s must be a non-negative number, got {lead_in_s!r}")
    _, after = _rest_s(trajectory)
    if k / fs > after:
        raise StickslipError(
            f"the move has only {after:.3g} s of rest after the motion, less than the lead-in "
            f"{k / fs:.3g} s; build it with finite_move(..., settle_s >= "
            f"{math.ceil((k / fs - after) * 1e4) / 1e4:g} s more than now)"
        )
    delay = k / fs
    spec = trajectory.spectrum.scaled(
        np.exp(-2j * np.pi * trajectory.spectrum.frequencies_hz * delay)
    )
    samples = sample_series(spec, fs, trajectory.n_samples, tuple(range(trajectory.max_order + 1)))
    samples.setflags(write=False)
    settings = dict(trajectory.settings)
    settings["pre_roll_s"] = float(settings.get("pre_roll_s", 0.0)) + delay
    settings["lead_in_s"] = float(settings.get("lead_in_s", 0.0)) + delay
    return replace(trajectory, derivatives=samples, spectrum=spec, settings=settings)
