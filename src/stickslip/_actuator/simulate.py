"""Actuator simulation: the response of a model to a sampled input, by exact discretization.

The input between samples is reconstructed by a *hold* and the model is integrated exactly over
each interval for that reconstruction (matrix exponentials of an augmented system):

- ``"zoh"``: piecewise constant, what an unfiltered DAC plays;
- ``"foh"``: piecewise linear (the convention of ``control.forced_response``);
- ``"cubic"`` (default): the 4-point Lagrange cubic through neighbouring samples, 4th-order
  accurate for smooth (band-limited) inputs such as feedforward drives.

The per-sample recursion runs in a compiled kernel; there is no Python loop over samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from .._actuator.kernels import simulate_recursion
from .._errors import StickslipError
from .._model.model import ActuatorModel
from .._summary import summary_repr

Hold = Literal["zoh", "foh", "cubic"]


def polynomial_hold(
    a: NDArray[np.float64], b: NDArray[np.float64], h: float, degree: int = 3
) -> tuple[NDArray[np.float64], list[NDArray[np.float64]]]:
    """Phi = e^{A h} and Gamma_m = int_0^h e^{A (h - tau)} B (tau / h)**m dtau, m = 0..degree.

    Computed from one matrix exponential of the augmented (Van Loan) matrix.
    """
    n = a.shape[0]
    mcols = b.shape[1]
    size = n + (degree + 1) * mcols
    m = np.zeros((size, size))
    m[:n, :n] = a * h
    m[:n, n : n + mcols] = b * h
    for j in range(degree):
        r0 = n + j * mcols
        m[r0 : r0 + mcols, r0 + mcols : r0 + 2 * mcols] = np.eye(mcols)
    e = scipy.linalg.expm(m)
    phi = e[:n, :n]
    gammas = []
    for j in range(degree + 1):
        # block j is int_0^h e^{A(h - tau)} B (tau/h)^j / j! dtau (times h^0 thanks to scaling)
        f = e[:n, n + j * mcols : n + (j + 1) * mcols]
        gammas.append(f * math.factorial(j))
    return phi, gammas


def _hold_weights(
    hold: Hold, gammas: list[NDArray[np.float64]]
) -> tuple[list[NDArray[np.float64]], int]:
    """Weights W_j so that x[k+1] = Phi x[k] + sum_j W_j u[k - lag + j]; returns (W, lag)."""
    g0, g1, g2, g3 = gammas
    if hold == "zoh":
        return [g0], 0
    if hold == "foh":
        return [g0 - g1, g1], 0
    if hold == "cubic":
        # u(s) on [k, k+1] from u[k-1], u[k], u[k+1], u[k+2] (Lagrange), s in [0, 1]
        return [
            -g1 / 3 + g2 / 2 - g3 / 6,
            g0 - g1 / 2 - g2 + g3 / 2,
            g1 + g2 / 2 - g3 / 2,
            -g1 / 6 + g3 / 6,
        ], 1
    raise StickslipError(f"unknown hold {hold!r}; use 'zoh', 'foh' or 'cubic'")


# Monomial coefficients a_m (in s = tau/h) of the quintic Hermite interpolant from
# [v0, h v0', h^2 v0'', v1, h v1', h^2 v1''].
_QUINTIC = np.array(
    [
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.5, 0.0, 0.0, 0.0],
        [-10.0, -6.0, -1.5, 10.0, -4.0, 0.5],
        [15.0, 8.0, 1.5, -15.0, 7.0, -1.0],
        [-6.0, -3.0, -0.5, 6.0, -3.0, 0.5],
    ]
)


def quintic_hermite_weights(
    gammas: list[NDArray[np.float64]], h: float
) -> tuple[NDArray[np.float64], ...]:
    """Weights for a quintic Hermite hold from values and first and second derivatives.

    x[k+1] = Phi x[k] + W0 v[k] + W1 v'[k] + W2 v''[k] + W3 v[k+1] + W4 v'[k+1] + W5 v''[k+1];
    6th-order accurate. ``gammas`` must come from :func:`polynomial_hold` with degree 5.
    """
    scale = np.array([1.0, h, h * h, 1.0, h, h * h])
    return tuple(sum(gammas[m] * _QUINTIC[m, j] for m in range(6)) * scale[j] for j in range(6))


@dataclass(frozen=True)
class ActuatorResponse:
    """Simulated actuator output ``y`` (model output unit) and its rate ``dy`` (unit/s) at
    ``t_s``; ``final_state`` is the state at the last sample (to continue a simulation, start
    the next block from it, repeating that sample)."""

    t_s: NDArray[np.float64]
    y: NDArray[np.float64]
    dy: NDArray[np.float64]
    final_state: NDArray[np.float64]
    unit: str
    hold: str

    def __repr__(self) -> str:
        return summary_repr(self)


def _pad_input(u: NDArray[np.float64], lag: int, count: int) -> NDArray[np.float64]:
    """Extend u by cubic extrapolation (through the 4 end samples): lag before, count after.

    The hold's cubic on the first and last intervals is then the one-sided cubic through the
    four end samples, so the 4th-order accuracy holds up to the ends.
    """
    if u.size < 4:
        return np.concatenate([np.full(lag, u[0]), u, np.full(count, u[-1])])

    def extend(tail: list[float], k: int) -> list[float]:
        out = []
        for _ in range(k):
            nxt = 4 * tail[-1] - 6 * tail[-2] + 4 * tail[-3] - tail[-4]
            out.append(nxt)
            tail = [*tail[1:], nxt]
        return out

    before = extend(list(u[3::-1]), lag)[::-1]
    after = extend(list(u[-4:]), count)
    return np.concatenate([before, u, after])


def periodic_initial_state(
    model: ActuatorModel, u_period: ArrayLike, sample_rate_hz: float, *, hold: Hold = "zoh"
) -> NDArray[np.float64]:
    """State at t = 0 on the periodic steady state of the model driven by one period of samples
    played with ``hold`` (exact for ``"zoh"`` and ``"foh"``): x0 = (I - e^{A T})^-1 x_T, where
    x_T is the state after one period from rest."""
    u = np.asarray(u_period, dtype=float).ravel()
    # one period from rest, ending at the first sample of the next period (u wraps)
    x_t = simulate(model, np.append(u, u[0]), sample_rate_hz, hold=hold).final_state
    ss = model.state_space()
    phi_t = scipy.linalg.expm(ss.a * (u.size / sample_rate_hz))
    return np.asarray(np.linalg.solve(np.eye(ss.order) - phi_t, x_t))


def simulate(
    model: ActuatorModel,
    u: ArrayLike,
    sample_rate_hz: float,
    *,
    x0: ArrayLike | None = None,
    hold: Hold = "cubic",
) -> ActuatorResponse:
    """Response of ``model`` to the input samples ``u`` (input unit) from state ``x0`` (rest).

    States are those of ``model.state_space()``. ``dy`` is the output's time derivative
    (output unit per s) from the states (exact for strictly proper models).

    Parameters
    ----------
    model
        The actuator model.
    u
        Input samples (input unit) at ``t = k / sample_rate_hz``.
    sample_rate_hz
        The input's sample rate (Hz).
    x0
        The state at t = 0 (of ``model.state_space()``); default rest. A feedforward result
        gives its own: ``x0=ff.initial_state``.
    hold
        The input between samples: ``"cubic"`` (the smooth reconstruction feedforward inputs
        are computed for), ``"foh"`` (linear) or ``"zoh"`` (a DAC's staircase). The model is
        integrated exactly for that input.

    Returns
    -------
    ActuatorResponse
        ``t_s``, ``y``, ``dy`` and the final state.

    Examples
    --------
    One volt held for half a second settles at the DC gain:

    >>> import numpy as np
    >>> import stickslip as ss
    >>> resp = ss.simulate(ss.paper_model(), np.ones(50_000), 100_000.0)
    >>> f"{resp.y[-1]:.5f} {resp.unit}"
    '1.39995 um'
    """
    u = np.asarray(u, dtype=float).ravel()
    if u.size == 0:
        raise StickslipError("the input has no samples")
    if not np.all(np.isfinite(u)):
        raise StickslipError("the input has non-finite samples; remove NaN/inf values")
    if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
        raise StickslipError(f"sample rate must be positive, got {sample_rate_hz!r}")
    ss = model.state_space()
    n = ss.order
    x_init = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).ravel()
    if x_init.size != n:
        raise StickslipError(
            f"initial state must have {n} entries for this model, got {x_init.size}"
        )
    # Run the recursion in block-diagonal coordinates when they are well conditioned (fewer
    # operations per sample); states in and out are those of model.state_space().
    modal = model.modal_state_space()
    t_modal = None
    if modal is not None:
        ss, t_modal = modal
        x_init = t_modal @ x_init
    h = 1.0 / sample_rate_hz
    phi, gammas = polynomial_hold(ss.a, ss.b, h)
    weights, lag = _hold_weights(hold, gammas)
    width = len(weights)
    up = _pad_input(u, lag, max(0, width - lag - 1))
    y, dy, x_end = simulate_recursion(
        phi,
        np.stack([wj[:, 0] for wj in weights]),
        ss.c[0],
        (ss.c @ ss.a)[0],
        ss.d,
        float((ss.c @ ss.b)[0, 0]),
        up,
        lag,
        x_init,
        u.size,
    )
    if t_modal is not None:
        x_end = np.asarray(np.linalg.solve(t_modal, x_end), dtype=np.float64)
    t = (np.arange(u.size) * h).astype(np.float64)
    for arr in (t, y, dy, x_end):
        arr.setflags(write=False)
    return ActuatorResponse(t_s=t, y=y, dy=dy, final_state=x_end, unit=model.output_unit, hold=hold)
