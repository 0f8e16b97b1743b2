"""Inversion for the hold a DAC plays: the continuous model sampled with its reconstruction.

A DAC holds each sample until the next (zero-order hold, ``"zoh"``); some generators
interpolate linearly between samples (``"foh"``, the convention of
``control.forced_response``). With such a hold the map from the input samples ``u[k]`` to the
output samples ``y[k]`` is, exactly (the same recursion :func:`~stickslip.simulate` runs),

    x[k+1] = Phi x[k] + sum_j W_j u[k - lag + j],    y[k] = C x[k] + D u[k],

with ``Phi = e^{A T}`` and the weights ``W_j`` of the hold from one matrix exponential of the
continuous model (:func:`~stickslip._actuator.simulate.polynomial_hold`): the continuous model
stays the source of truth, nothing is fitted or approximated. Its response at frequency f is
``H(z) = C (z I - Phi)^-1 W(z) + D`` at ``z = e^{j 2 pi f T}``, ``W(z) = sum_j W_j z^(j - lag)``
(:class:`HeldModel`).

Periodic drives (:func:`held_periodic_inverse`): each harmonic of the desired output is divided
by H at its frequency, ``U_k = Y_k / H(e^{j w_k T})``; the input samples are those of the series
of the ``U_k`` and the sampled output equals the desired samples exactly on the periodic steady
state. The sampling zero outside the unit circle (z = -1.65 at 100 kHz, -3.84 at 10 kHz for the
paper's model) is harmless there: H has no zero on the unit circle below the Nyquist frequency.

Finite moves and streams (:class:`HeldInverse`): the held model's zeros outside the unit
circle (the sampling zeros, and the images ``e^{z T}`` of right-half-plane zeros) are divided
out of it exactly, ``H(z) = H_mp(z) B(z)`` with ``B(z) = prod (z - z_o) / (1 - z_o)``; the input
is ``u = H_mp^-1 (B^-1 y)``, where ``B^-1`` runs backward in time (stable, unit DC gain) and
``H_mp^-1`` forward (its zeros are the images of the model's left-half-plane zeros): the
discrete analogue of the stable inversion of :mod:`~stickslip._feedforward.stable`, in the
model's own states (no ill-conditioned split of the zero dynamics). The backward part is what
the sampling zero costs: a preview of a few tens of samples (its taps fall below 1e-12 of the
output's scale after 59 samples at 100 kHz, 21 at 10 kHz). Truncating it to P samples gives
the preview inverse; the full one is the noncausal (exact) inverse.

The ideal smooth reconstruction (``"cubic"``) is not handled here: the methods invert the
continuous model for it (the samples of the exact continuous input).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numba
import numpy as np
import scipy.linalg
import scipy.signal
from numpy.typing import ArrayLike, NDArray

from .._actuator.simulate import Hold, _hold_weights, polynomial_hold
from .._errors import ModelError, MoveRestError, StickslipError
from .._model.model import ActuatorModel
from .._waveform.spectral import Spectrum
from .normalform import periodic_state

__all__ = [
    "HOLDS",
    "HeldInverse",
    "HeldModel",
    "HeldSolution",
    "check_hold",
    "check_move_edges",
    "held_periodic_inverse",
    "held_periodic_state",
    "inversion_response",
    "periodic_state_for",
]

#: The reconstructions between samples, as the command line spells them.
HOLDS: tuple[Hold, ...] = ("zoh", "foh", "cubic")

SampledHold = Literal["zoh", "foh"]


def check_hold(hold: object, what: str = "hold") -> Hold:
    """``hold`` if it is one of :data:`HOLDS`, else a one-line refusal."""
    if hold not in HOLDS:
        raise StickslipError(f"unknown {what} {hold!r}; use 'zoh', 'foh' or 'cubic'")
    return hold


# ---------------------------------------------------------------------------- the held model
@dataclass(frozen=True, eq=False)
class HeldModel:
    """The model sampled at ``sample_rate_hz`` with a hold between its input samples.

    ``x[k+1] = phi x[k] + sum_j weights[j] u[k - lag + j]``, ``y[k] = c x[k] + d u[k]``, in the
    states of ``model.state_space()`` (those :func:`~stickslip.simulate` reports).

    Attributes
    ----------
    model
        The continuous model.
    sample_rate_hz
        The DAC rate.
    hold
        ``"zoh"``, ``"foh"`` or ``"cubic"`` (the 4-point Lagrange cubic of ``simulate``).
    phi, weights, lag, c, d
        The recursion above (``weights[j]`` has shape (n,)).
    """

    model: ActuatorModel
    sample_rate_hz: float
    hold: Hold
    phi: NDArray[np.float64]
    weights: tuple[NDArray[np.float64], ...]
    lag: int
    c: NDArray[np.float64]
    d: float

    @classmethod
    def of(cls, model: ActuatorModel, sample_rate_hz: float, hold: Hold) -> HeldModel:
        """The model held with ``hold`` at ``sample_rate_hz``.

        Parameters
        ----------
        model
            The continuous actuator model.
        sample_rate_hz
            The rate the samples are played at (Hz).
        hold
            The reconstruction between samples.

        Returns
        -------
        HeldModel
            The exact discrete recursion of the chain.
        """
        check_hold(hold)
        if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
            raise StickslipError(f"sample rate must be positive, got {sample_rate_hz!r}")
        ss = model.state_space()
        phi, gammas = polynomial_hold(ss.a, ss.b, 1.0 / sample_rate_hz)
        weights, lag = _hold_weights(hold, gammas)
        return cls(
            model=model,
            sample_rate_hz=float(sample_rate_hz),
            hold=hold,
            phi=phi,
            weights=tuple(np.asarray(w[:, 0], dtype=float) for w in weights),
            lag=lag,
            c=np.asarray(ss.c[0], dtype=float),
            d=float(ss.d),
        )

    @property
    def order(self) -> int:
        return int(self.phi.shape[0])

    def _z(self, frequency_hz: ArrayLike) -> NDArray[np.complex128]:
        f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
        return np.asarray(np.exp(2j * np.pi * f / self.sample_rate_hz))

    def input_weights(self, z: NDArray[np.complex128]) -> NDArray[np.complex128]:
        """W(z) = sum_j W_j z^(j - lag), shape (len(z), n)."""
        out = np.zeros((z.size, self.order), dtype=complex)
        for j, w in enumerate(self.weights):
            out += np.outer(z ** (j - self.lag), w)
        return out

    def state_response(self, frequency_hz: ArrayLike) -> NDArray[np.complex128]:
        """(z I - Phi)^-1 W(z): the steady-state state per unit input harmonic, shape (m, n)."""
        z = self._z(frequency_hz)
        n = self.order
        mat = z[:, None, None] * np.eye(n)[None] - self.phi[None]
        rhs = self.input_weights(z)[..., None]
        try:
            return np.asarray(np.linalg.solve(mat, rhs)[..., 0])
        except np.linalg.LinAlgError:  # pragma: no cover - a pole on the unit circle
            raise ModelError("the held model has a pole on the unit circle") from None

    def frequency_response(self, frequency_hz: ArrayLike) -> NDArray[np.complex128]:
        """H(e^{j 2 pi f T}) at frequencies in Hz: input samples to output samples through the
        hold (output unit / input unit); the shape of ``frequency_hz``."""
        shape = np.shape(frequency_hz)
        h = self.state_response(frequency_hz) @ self.c + self.d
        return np.asarray(h.reshape(shape))

    def periodic_state(self, input_spectrum: Spectrum, t_s: float = 0.0) -> NDArray[np.float64]:
        """The state at ``t_s`` (a sample time) on the periodic steady state under the input
        samples of ``input_spectrum`` (any period; whole samples per period not needed)."""
        f = input_spectrum.frequencies_hz
        c = np.asarray(input_spectrum.coefficients) * np.exp(2j * np.pi * f * t_s)
        x = self.state_response(f) * c[:, None]
        out = x[0].real + 2.0 * np.sum(x[1:], axis=0).real
        return np.asarray(out, dtype=float)


def inversion_response(
    model: ActuatorModel, frequency_hz: ArrayLike, sample_rate_hz: float, hold: Hold
) -> NDArray[np.complex128]:
    """The response a method inverts for ``hold``: G(j w) of the continuous model for the ideal
    smooth reconstruction (``"cubic"``), H(e^{j w T}) of the held model otherwise."""
    check_hold(hold)
    if hold == "cubic":
        return model.frequency_response(frequency_hz)
    return HeldModel.of(model, sample_rate_hz, hold).frequency_response(frequency_hz)


def held_periodic_state(
    model: ActuatorModel, input_spectrum: Spectrum, sample_rate_hz: float, hold: Hold
) -> NDArray[np.float64]:
    """The state at t = 0 on the periodic steady state of ``model`` under the input samples of
    ``input_spectrum`` played with ``hold`` (zoh/foh; exact on any sample grid).

    Parameters
    ----------
    model
        The continuous model.
    input_spectrum
        The input's series; the samples played are its values at k / sample_rate_hz.
    sample_rate_hz
        The DAC rate.
    hold
        The reconstruction between samples.

    Returns
    -------
    numpy.ndarray
        The state (of ``model.state_space()``) at t = 0.
    """
    return HeldModel.of(model, sample_rate_hz, hold).periodic_state(input_spectrum)


def held_periodic_inverse(
    model: ActuatorModel, desired: Spectrum, sample_rate_hz: float, hold: Hold
) -> Spectrum:
    """The series ``U_k = Y_k / H(e^{j w_k T})`` whose samples, played with ``hold``, give the
    desired samples exactly on the periodic steady state.

    Parameters
    ----------
    model
        The continuous model.
    desired
        The desired output's series (harmonics below the Nyquist frequency).
    sample_rate_hz
        The DAC rate.
    hold
        ``"zoh"`` or ``"foh"``.

    Returns
    -------
    Spectrum
        The input's series (of its samples).
    """
    h = HeldModel.of(model, sample_rate_hz, hold).frequency_response(desired.frequencies_hz)
    small = np.abs(h) <= 1e-12 * max(float(np.max(np.abs(h))), 1e-300)
    if np.any(small):
        f = desired.frequencies_hz[np.nonzero(small)[0][0]]
        raise ModelError(
            f"the model held with {hold} has a zero on the unit circle at {f:.6g} Hz; "
            "it cannot be inverted there: lower the smoothing cutoff or change the sample rate"
        )
    return desired.scaled(1.0 / h)


# ---------------------------------------------------------------------------- time domain
@numba.njit(cache=True, nogil=True)
def _causal_kernel(phi, gam, k, cg, w, shift, x0, u):  # pragma: no cover - compiled
    # u[j] = (w[j + shift] - k . x) / cg; x <- phi x + gam u[j]; returns the state after
    n = phi.shape[0]
    x = x0.copy()
    xn = np.empty(n)
    for j in range(u.shape[0]):
        acc = w[j + shift]
        for i in range(n):
            acc -= k[i] * x[i]
        uj = acc / cg
        u[j] = uj
        for i in range(n):
            a = gam[i] * uj
            for m in range(n):
                a += phi[i, m] * x[m]
            xn[i] = a
        for i in range(n):
            x[i] = xn[i]
    return x


@dataclass(frozen=True, eq=False)
class HeldInverse:
    """The stable inverse of the held model as a causal part and an anticausal factor.

    The held model's zeros outside the unit circle ``z_o`` (the sampling zeros, and the images
    of right-half-plane zeros) are divided out of it: ``H(z) = H_mp(z) B(z)`` with
    ``B(z) = prod (z - z_o) / (1 - z_o)`` (unit DC gain). Then ``u = H_mp^-1 (B^-1 y)``:

    - ``w = B^-1 y`` is anticausal and stable: for each z_o, ``v[k] = (v[k+1] - (1 - z_o) y[k])
      / z_o`` backward in time; ``w[k] = sum_m taps[m] y[k + m]`` decays like ``|z_o|^-m``;
    - ``H_mp(z) = C (z I - Phi)^-1 gamma_mp`` has all its zeros inside the unit circle (same
      poles and states as the held model; ``gamma_mp = prod (1 - z_o) (Phi - z_o I)^-1 Gamma``,
      exact because ``H(z_o) = 0``), relative degree ``shift``; its causal inverse is
      ``u[k] = (w[k + shift] - k x[k]) / cg``, ``x[k+1] = Phi x[k] + gamma_mp u[k]``.

    Attributes
    ----------
    held
        The held model.
    outside_zeros
        The zeros of H outside the unit circle.
    shift
        The relative degree of ``H_mp`` (samples the causal part looks ahead in ``w``).
    phi, gamma_mp, k, cg
        The causal recursion above.
    """

    held: HeldModel
    outside_zeros: NDArray[np.complex128]
    shift: int
    phi: NDArray[np.float64]
    gamma_mp: NDArray[np.float64]
    k: NDArray[np.float64]
    cg: float
    d_mp: float = 0.0

    @classmethod
    def of(cls, model: ActuatorModel, sample_rate_hz: float, hold: SampledHold) -> HeldInverse:
        """The inverse of ``model`` held with ``hold`` (``"zoh"`` or ``"foh"``).

        Parameters
        ----------
        model
            The continuous model.
        sample_rate_hz
            The DAC rate.
        hold
            ``"zoh"`` or ``"foh"``.

        Returns
        -------
        HeldInverse
            The factored inverse.
        """
        if hold not in ("zoh", "foh"):
            raise StickslipError(
                f"the held inverse is for a DAC's hold ('zoh' or 'foh'), not {hold!r}"
            )
        hm = HeldModel.of(model, sample_rate_hz, hold)
        n = hm.order
        phi, c = hm.phi, hm.c
        if hold == "zoh":
            gam = hm.weights[0]
            dd = hm.d
        else:  # x[k+1] = phi x + w0 u[k] + w1 u[k+1]; xi = x - w1 u has no input lead
            w0, w1 = hm.weights
            gam = phi @ w1 + w0
            dd = float(c @ w1 + hm.d)
        zeros = _zeros(phi, gam, c, dd)
        near = np.abs(np.abs(zeros) - 1.0) <= 1e-9
        if np.any(near):
            raise ModelError(
                f"the model held with {hold} at {sample_rate_hz:g} Hz has a zero on the unit "
                f"circle (z = {zeros[near][0]:.6g}); no bounded inverse exists: change the "
                "sample rate"
            )
        outside = zeros[np.abs(zeros) > 1.0]
        g = gam.astype(complex)
        for z in outside:  # divide H by (z - z_o) / (1 - z_o): exact, since H(z_o) = 0
            g = (1 - z) * np.linalg.solve(phi - z * np.eye(n), g)
        gamma_mp = np.asarray(g.real, dtype=float)
        d_mp = dd if outside.size == 0 else 0.0
        scale = float(np.linalg.norm(c) * np.linalg.norm(gamma_mp))
        shift, v = 0, gamma_mp.copy()
        if abs(d_mp) > 1e-12 * max(scale, 1e-300):
            cg, kk = d_mp, c.copy()
        else:
            shift = 1
            while abs(float(c @ v)) <= 1e-10 * np.linalg.norm(c) * np.linalg.norm(v):
                v = phi @ v
                shift += 1
                if shift > n + 1:
                    raise ModelError(
                        "the held model's input does not reach its output; it cannot be "
                        "inverted sample by sample"
                    )
            cg = float(c @ v)
            kk = c @ np.linalg.matrix_power(phi, shift)
        return cls(
            held=hm,
            outside_zeros=np.asarray(outside, dtype=complex),
            shift=shift,
            phi=phi,
            gamma_mp=gamma_mp,
            k=np.asarray(kk, dtype=float),
            cg=float(cg),
            d_mp=float(d_mp) if shift == 0 else 0.0,
        )

    # ------------------------------------------------------------------ the anticausal factor
    def factor_response(self, frequency_hz: ArrayLike) -> NDArray[np.complex128]:
        """B(e^{j w T}) = prod (z - z_o) / (1 - z_o)."""
        z = np.exp(2j * np.pi * np.asarray(frequency_hz, dtype=float) / self.held.sample_rate_hz)
        out = np.ones_like(z)
        for zo in self.outside_zeros:
            out = out * (z - zo) / (1 - zo)
        return np.asarray(out)

    def taps(self, count: int) -> NDArray[np.float64]:
        """The first ``count`` taps of ``B^-1``: ``w[k] = sum_m taps[m] y[k + m]``."""
        imp = np.zeros(count)
        if count == 0:
            return imp
        imp[0] = 1.0  # y = an impulse at the last sample: w[count - 1 - m] = taps[m]
        return _backward(self.outside_zeros, imp, end=0.0)

    def preview_needed(self, tolerance: float = 1e-12) -> int:
        """The preview in samples after which the truncated taps of ``B^-1`` leave at most
        ``tolerance`` of the desired output's scale (their tail's absolute sum; the taps sum
        to 1); 0 without zeros outside the unit circle."""
        if self.outside_zeros.size == 0:
            return 0
        rho = float(np.max(1.0 / np.abs(self.outside_zeros)))
        count = 64
        while True:
            h = np.abs(self.taps(count))
            tail = np.cumsum(h[::-1])[::-1]
            # the tail past ``count`` is at most about h[-1] * rho / (1 - rho)^(#zeros)
            beyond = h[-1] * rho / (1 - rho) ** self.outside_zeros.size
            if beyond <= 0.01 * tolerance or count > 50_000_000:
                above = np.nonzero(tail + beyond > tolerance)[0]
                return int(above[-1] + 1) if above.size else 0
            count *= 4

    # ------------------------------------------------------------------ solves
    def rest_input(self, y_value: float) -> float:
        """The input at rest with the output at ``y_value``."""
        return float(y_value / self.held.model.dc_gain)

    def causal_rest_state(self, u_rest: float) -> NDArray[np.float64]:
        """The causal part's state at rest under the input ``u_rest``."""
        n = self.held.order
        return np.asarray(np.linalg.solve(np.eye(n) - self.phi, self.gamma_mp * u_rest))

    def model_rest_state(self, u_rest: float) -> NDArray[np.float64]:
        """The model's state (of ``model.state_space()``) at rest under ``u_rest``."""
        n = self.held.order
        x = np.linalg.solve(np.eye(n) - self.held.phi, sum(self.held.weights))
        return np.asarray(x * u_rest)

    def anticausal(
        self, y: NDArray[np.float64], count: int, preview: int | None
    ) -> NDArray[np.float64]:
        """``w = B^-1 y`` at samples ``0..count-1``: the full backward solution (``preview``
        None; ``y`` is continued past its end by its last value, rest) or the taps truncated to
        ``preview`` samples (``y`` must hold ``count + preview - 1`` samples)."""
        y = np.asarray(y, dtype=float)
        if self.outside_zeros.size == 0:
            return np.asarray(y[:count], dtype=float)
        if preview is None:
            if y.size < count:
                y = np.concatenate([y, np.full(count - y.size, y[-1])])
            return _backward(self.outside_zeros, y[::-1], end=float(y[-1]))[::-1][:count]
        if y.size < count + preview - 1:
            raise StickslipError(
                f"the preview inverse needs {count + preview - 1} desired samples, got {y.size}"
            )
        h = self.taps(preview)
        return np.asarray(scipy.signal.correlate(y[: count + preview - 1], h, mode="valid"))

    def causal(
        self, w: NDArray[np.float64], count: int, x0: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``count`` input samples from ``w`` (at least ``count + shift`` samples) and the
        causal part's state ``x0`` at sample 0; returns the input and the state after."""
        w = np.ascontiguousarray(w, dtype=np.float64)
        if w.size < count + self.shift:
            raise StickslipError(
                f"the causal part needs {count + self.shift} samples of w, got {w.size}"
            )
        u = np.empty(count)
        x_end = _causal_kernel(
            self.phi,
            self.gamma_mp,
            self.k,
            self.cg,
            w,
            self.shift,
            np.ascontiguousarray(x0, dtype=np.float64),
            u,
        )
        return u, np.asarray(x_end)

    def move(self, y: NDArray[np.float64], preview: int | None = None) -> HeldSolution:
        """The input for a finite move ``y`` that starts and ends at rest (continued past its
        end by its last value).

        Parameters
        ----------
        y
            The desired output samples of the record.
        preview
            None: the full backward solution (exact on the samples); P: the anticausal factor
            truncated to P samples.

        Returns
        -------
        HeldSolution
            The input, the model state at sample 0 (rest) and ``w``.
        """
        y = np.asarray(y, dtype=float)
        n = y.size
        count = n + self.shift
        if preview is None:
            w = self.anticausal(y, count, None)
        else:
            ext = np.concatenate([y, np.full(self.shift + preview, y[-1])])
            w = self.anticausal(ext, count, preview)
        dc = self.held.model.dc_gain
        u_rest = float(w[0] / dc)
        u, _ = self.causal(w, n, self.causal_rest_state(u_rest))
        return HeldSolution(u=u, x0=self.model_rest_state(self.rest_input(y[0])), w=w)

    def causal_periodic_state(
        self, desired: Spectrum, preview: int | None = None, t_s: float = 0.0
    ) -> NDArray[np.float64]:
        """The causal part's state at ``t_s`` on the periodic steady state that tracks
        ``desired`` (its ``w`` the full ``B^-1 y``, or the taps truncated to ``preview``)."""
        f = desired.frequencies_hz
        z = np.exp(2j * np.pi * f / self.held.sample_rate_hz)
        c = np.asarray(desired.coefficients) * np.exp(2j * np.pi * f * t_s)
        if self.outside_zeros.size:
            if preview is None:
                c = c / self.factor_response(f)
            else:
                c = c * np.polynomial.polynomial.polyval(z, self.taps(preview))
        n = self.held.order
        mat = z[:, None, None] * np.eye(n)[None] - self.phi[None]
        s = np.linalg.solve(mat, np.broadcast_to(self.gamma_mp, (f.size, n))[..., None])[..., 0]
        h_mp = s @ self.held.c + self.d_mp
        x = s * (c / h_mp)[:, None]
        return np.asarray(x[0].real + 2.0 * np.sum(x[1:], axis=0).real)

    def periodic_factor(
        self, frequency_hz: ArrayLike, preview: int | None = None
    ) -> NDArray[np.complex128]:
        """What the preview changes on a periodic steady state: ``U = Y factor / H`` with
        ``factor = B(z) T_P(z)`` (T_P the truncated taps' response); 1 without truncation."""
        f = np.asarray(frequency_hz, dtype=float)
        if preview is None or self.outside_zeros.size == 0:
            return np.ones(f.shape, dtype=complex)
        z = np.exp(2j * np.pi * f / self.held.sample_rate_hz)
        h = self.taps(preview)
        t = np.polynomial.polynomial.polyval(z, h)
        return np.asarray(self.factor_response(f) * t)


def _zeros(
    phi: NDArray[np.float64], gam: NDArray[np.float64], c: NDArray[np.float64], dd: float
) -> NDArray[np.complex128]:
    """Zeros of C (z I - Phi)^-1 Gamma + D: eigenvalues of the zero dynamics (the zero
    eigenvalue of a strictly proper system's output direction removed)."""
    scale = float(np.linalg.norm(c) * np.linalg.norm(gam))
    if abs(dd) > 1e-12 * max(scale, 1e-300):
        return np.asarray(np.linalg.eigvals(phi - np.outer(gam, c) / dd))
    # relative degree 1 in z: the generalized eigenvalues of [[Phi, Gamma], [C, 0]]
    n = phi.shape[0]
    a = np.zeros((n + 1, n + 1))
    a[:n, :n], a[:n, n], a[n, :n] = phi, gam, c
    b = np.zeros((n + 1, n + 1))
    b[:n, :n] = np.eye(n)
    ev = scipy.linalg.eigvals(a, b)
    return np.asarray(ev[np.isfinite(ev)])


def _backward(
    zeros: NDArray[np.complex128], y_reversed: NDArray[np.float64], end: float
) -> NDArray[np.float64]:
    """B^-1 applied backward in time, on the reversed signal (each factor
    ``v[k] = (v[k+1] - (1 - z) y[k]) / z``), started at rest on ``end``."""
    x: NDArray[np.complex128] = np.asarray(y_reversed, dtype=complex)
    for z in zeros:
        b = np.array([-(1 - z) / z])
        a = np.array([1.0, -1.0 / z])
        zi = scipy.signal.lfilter_zi(b, a) * end
        x, _ = scipy.signal.lfilter(b, a, x, zi=zi)
    return np.asarray(x.real, dtype=float)


@dataclass(frozen=True, eq=False)
class HeldSolution:
    """What :meth:`HeldInverse.move` returns: the input ``u``, the model state ``x0`` at
    sample 0 and the anticausal factor's output ``w``."""

    u: NDArray[np.float64]
    x0: NDArray[np.float64]
    w: NDArray[np.float64]


# ---------------------------------------------------------------------------- for the methods
def periodic_state_for(
    model: ActuatorModel, input_spectrum: Spectrum, sample_rate_hz: float, hold: Hold
) -> NDArray[np.float64]:
    """The state at t = 0 on the periodic steady state under the input series, for ``hold``:
    the continuous input (``"cubic"``) or its samples played with a DAC's hold."""
    if hold == "cubic":
        return periodic_state(model, input_spectrum)
    return held_periodic_state(model, input_spectrum, sample_rate_hz, hold)


def check_move_edges(
    model: ActuatorModel,
    y: NDArray[np.float64],
    u: NDArray[np.float64],
    *,
    hold: Hold,
    what: str,
    tolerance: float,
    post: bool,
) -> None:
    """Refuse a finite move whose held inverse starts before the record (the record's first
    input is not the rest input) or, with ``post``, has not settled at its end."""
    dc = model.dc_gain
    u0, u1 = y[0] / dc, y[-1] / dc
    peak = max(float(np.max(np.abs(u - u0))), float(np.max(np.abs(u - u1))), 1e-300)
    if abs(u[0] - u0) > tolerance * peak:
        found = (
            f"the {what} for the {hold} hold starts before the record (input {u[0]:.3g} "
            f"{model.input_unit} at t = 0, not the rest input {u0:.3g})"
        )
        raise MoveRestError(
            f"{found}: the zeros of the held model outside the unit circle need pre-actuation; "
            "give the move more rest before the motion (smoothing, or "
            "stickslip.with_lead_in(trajectory, lead_in_s))",
            diagnosis=found,
        )
    if post and abs(u[-1] - u1) > tolerance * peak:
        found = (
            f"the {what} for the {hold} hold has not settled at the end of the record (input "
            f"{u[-1]:.3g} {model.input_unit}, rest {u1:.3g})"
        )
        raise MoveRestError(
            f"{found}; add rest after the motion (finite_move(..., settle_s >= "
            f"{14 * model.internal_time_constant_s():.3g})) or, if more rest leaves it, smooth "
            "the waveform more (Smoothing('gaussian', cutoff_hz))",
            diagnosis=found,
        )
