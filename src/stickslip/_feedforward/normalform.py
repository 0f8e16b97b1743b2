"""The normal form of Eq. (8), the exact discretization of the internal dynamics of Eq. (9),
and periodic steady states.

:class:`NormalForm` splits the state into ``xi = [y, y', ..., y^(r-1)]`` and internal
coordinates ``eta`` (time scaled so that all matrices are of order one); :class:`InversePlan`
discretizes ``eta' = A_eta eta + B_xi xi_d`` exactly for a quintic Hermite hold on ``xi_d`` at
one sample rate and runs the inverse recursion (the exact inverse, Eqs. (6)-(9), and the
stable inverses build on it). :func:`periodic_state` and :func:`periodic_internal_state` give
the state at t = 0 on a periodic steady state driven by a Fourier series.

This module imports no feedforward method: the methods import it.
"""

from __future__ import annotations

import functools
import weakref
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._actuator.kernels import inverse_params, inverse_recursion, inverse_state, inverse_stream
from .._actuator.simulate import polynomial_hold, quintic_hermite_weights
from .._errors import ModelError
from .._model.model import ActuatorModel
from .._summary import summary_repr
from .._waveform.spectral import Spectrum

__all__ = [
    "NON_MINIMUM_PHASE",
    "InversePlan",
    "NormalForm",
    "periodic_internal_state",
    "periodic_state",
]

#: The refusal of a causal exact inverse of a model with right-half-plane zeros: what to use
#: instead, on the command line and in Python.
NON_MINIMUM_PHASE = (
    "the model has zeros in the right half plane (non-minimum phase), so its causal exact "
    "inverse is unbounded; choose a stable inverse: --method noncausal (or periodic, preview; "
    "for compare, design and sweep: --methods dc-gain,noncausal), in Python NoncausalInverse()"
)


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

    Attributes
    ----------
    r
        The relative degree.
    time_scale
        The time scale (rad/s).
    t, t_inv
        ``[xi; eta] = t @ x`` and its inverse (scaled coordinates).
    a_eta, b_xi
        The internal dynamics ``d eta/dtau = a_eta eta + b_xi xi``.
    ca_r, cab
        ``C A_n^r`` and ``C A_n^(r-1) B`` of Eq. (7) in scaled time.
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
        """The normal form of ``model`` (relative degree >= 1; biproper models are refused)."""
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

    def __repr__(self) -> str:
        return summary_repr(self)


# The normal form and its discretization by model (weakly held: they go with the model) and
# sample rate; a matrix exponential is most of the cost of a plan, and of a short stream.
_DISCRETIZED: weakref.WeakKeyDictionary[
    ActuatorModel,
    dict[float, tuple[NormalForm, NDArray[np.float64], tuple[NDArray[np.float64], ...]]],
] = weakref.WeakKeyDictionary()
_DISCRETIZED_PER_MODEL = 16


@dataclass(frozen=True)
class InversePlan:
    """Precomputed exact discretization of the internal dynamics at one sample rate.

    Attributes
    ----------
    model
        The (minimum-phase) model.
    sample_rate_hz
        The sample rate it is discretized at.
    form
        Its :class:`NormalForm`.
    phi, weights
        The internal state's transition over one sample and the quintic Hermite hold's input
        weights (values and first and second derivatives at both ends of a step).
    """

    model: ActuatorModel
    sample_rate_hz: float
    form: NormalForm
    phi: NDArray[np.float64]
    weights: tuple[NDArray[np.float64], ...]

    @classmethod
    def build(cls, model: ActuatorModel, sample_rate_hz: float) -> InversePlan:
        if not model.is_minimum_phase:
            raise ModelError(NON_MINIMUM_PHASE)
        per_model = _DISCRETIZED.setdefault(model, {})
        key = float(sample_rate_hz)
        if key not in per_model:
            form = NormalForm.of(model)
            h = form.time_scale / sample_rate_hz  # step in scaled time
            if form.n_internal:
                phi, gammas = polynomial_hold(form.a_eta, form.b_xi, h, degree=5)
                weights = quintic_hermite_weights(gammas, h)
            else:
                phi, weights = np.zeros((0, 0)), tuple(np.zeros((0, form.r)) for _ in range(6))
            if len(per_model) >= _DISCRETIZED_PER_MODEL:
                per_model.pop(next(iter(per_model)))
            per_model[key] = (form, phi, tuple(weights))
        form, phi, weights = per_model[key]
        return cls(model, sample_rate_hz, form, phi, weights)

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

    def __repr__(self) -> str:
        return summary_repr(self)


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


def periodic_state(model: ActuatorModel, input_spectrum: Spectrum) -> NDArray[np.float64]:
    """Model state at t = 0 on the periodic steady state driven by the input series."""
    ss = model.state_space()
    w = 2 * np.pi * input_spectrum.frequencies_hz
    drive = input_spectrum.coefficients[:, None] * ss.b[:, 0][None, :]
    return _periodic_solution(ss.a, drive, w)
