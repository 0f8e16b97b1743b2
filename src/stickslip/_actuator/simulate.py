"""Actuator simulation: the response of a model to a sampled input, by exact discretization.

The input between samples is reconstructed by a *hold* and the model is integrated exactly over
each interval for that reconstruction (matrix exponentials of an augmented system):

- ``"zoh"``: piecewise constant, what an unfiltered DAC plays;
- ``"foh"``: piecewise linear (the convention of ``control.forced_response``);
- ``"cubic"`` (default): the 4-point Lagrange cubic through neighbouring samples, 4th-order
  accurate for smooth (band-limited) inputs such as feedforward drives.

The per-sample recursion runs in a compiled kernel; there is no Python loop over samples. It
runs section by section (see ``_Sections``) when the model's block-diagonal form is well
conditioned, and on the whole state otherwise; the discretization is kept with the model for
each sample rate and hold.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from .._actuator.kernels import _TAPS, section_groups, sections_recursion, simulate_recursion
from .._errors import StickslipError
from .._model.model import ActuatorModel, as_model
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
    the next block from it, repeating that sample). ``y`` and ``dy`` may share one buffer
    (copy ``y`` to keep it without ``dy``'s memory); ``t_s`` may be shared with other
    responses of the same length and rate. All are read-only."""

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
    before, after = _pad_values(u, lag, count)
    return np.concatenate([np.asarray(before, dtype=np.float64), u, after])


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


@dataclass(frozen=True, eq=False)
class _Sections:
    """The discretization of a model at one sample rate and hold, run section by section.

    Each section s of ``model.modal_state_space()`` (x_m = t_modal x) gets the coordinates
    ``w_s = [c_s; c_s A_s / omega_s] x_s`` (its contributions to y and to dy / omega_s,
    omega_s = sqrt(det A_s) or |A_s| for a first-order section), in which its dynamics is
    ``[[0, omega_s], [-omega_s, tr A_s]]``: well balanced, so the recursion is as accurate as in
    the modal coordinates. The hold's recursion ``w[k+1] = Phi w[k] + sum_j W_j up[k + j]`` is
    rewritten with ``w[k] = v[k] + sum_j E_j up[k + j]`` (E_{width-1} = 0,
    E_{j-1} = Phi E_j + W_j) as ``v[k+1] = Phi v[k] + g up[k]`` (g = Phi E_0 + W_0). Then
    ``y[k] = sum_s v_s0[k] + sum_j taps_y[j] up[k + j]`` and
    ``dy[k] = sum_s omega_s v_s1[k] + sum_j taps_dy[j] up[k + j]``.
    """

    coefs: NDArray[np.float64]  # (sections, 8): Phi_s (row-major), g_s, omega_s, 0
    groups: NDArray[np.int64]
    taps_y: NDArray[np.float64]
    taps_dy: NDArray[np.float64]
    lag: int
    width: int
    e: NDArray[np.float64]  # (width - 1, 2 * sections): E_j (E_{width-1} = 0 left out)
    to_w: NDArray[np.float64]  # (2 * sections, n): w = to_w x
    from_w: NDArray[np.float64]  # (n, 2 * sections): x = from_w w


#: Largest condition number of a section's [c_s; c_s A_s] (rows normalized) for the fast path.
_MAX_CONDITION = 1e6

# Discretizations by model (weakly held: they go with the model) and (sample rate, hold).
_CACHE: weakref.WeakKeyDictionary[ActuatorModel, dict[tuple[float, str], _Sections | None]] = (
    weakref.WeakKeyDictionary()
)
_CACHE_PER_MODEL = 16


def _blocks(a: NDArray[np.float64]) -> list[tuple[int, int]] | None:
    """(start, size) of the diagonal blocks of a block-diagonal ``a`` with blocks of size 1 or
    2; None when ``a`` is not of that form."""
    n = a.shape[0]
    out = []
    i = 0
    while i < n:
        size = 2 if i + 1 < n and (a[i, i + 1] != 0.0 or a[i + 1, i] != 0.0) else 1
        out.append((i, size))
        i += size
    mask = np.zeros((n, n), dtype=bool)
    for i, size in out:
        mask[i : i + size, i : i + size] = True
    return out if not np.any(a[~mask]) else None


def _build_sections(model: ActuatorModel, sample_rate_hz: float, hold: Hold) -> _Sections | None:
    modal = model.modal_state_space()
    if modal is None:
        return None
    ss, t_modal = modal
    blocks = _blocks(np.asarray(ss.a))
    if blocks is None:
        return None
    n = ss.order
    nw = 2 * len(blocks)
    c = ss.c[0]
    ca = (ss.c @ ss.a)[0]
    a_w = np.zeros((nw, nw))
    b_w = np.zeros((nw, 1))
    to_w = np.zeros((nw, n))
    from_w = np.zeros((n, nw))
    omega = np.zeros(len(blocks))  # rad/s
    for s, (i, size) in enumerate(blocks):
        rows = slice(i, i + size)
        block = ss.a[rows, rows]
        om = math.sqrt(abs(np.linalg.det(block))) if size == 2 else abs(block[0, 0])
        if not om > 0:
            return None
        obs = np.vstack([c[rows], ca[rows] / om])  # (2, size)
        to_w[2 * s : 2 * s + 2, rows] = obs
        b_w[2 * s : 2 * s + 2, 0] = obs @ ss.b[rows, 0]
        if size == 2:
            norms = np.linalg.norm(obs, axis=1, keepdims=True)
            if not np.all(norms > 0) or np.linalg.cond(obs / norms) > _MAX_CONDITION:
                return None  # a section not seen in y (or y') on its own, e.g. cancelled
            from_w[rows, 2 * s : 2 * s + 2] = np.linalg.inv(obs)
            # d/dt [c x, c A x / om] by Cayley-Hamilton (A^2 = tr(A) A - det(A) I)
            a_w[2 * s : 2 * s + 2, 2 * s : 2 * s + 2] = [[0.0, om], [-om, np.trace(block)]]
        else:
            if c[i] == 0.0:
                return None
            from_w[i, 2 * s] = 1.0 / c[i]
            a_w[2 * s, 2 * s] = a_w[2 * s + 1, 2 * s + 1] = block[0, 0]
        omega[s] = om
    to_w = to_w @ t_modal
    from_w = np.asarray(np.linalg.solve(t_modal, from_w), dtype=np.float64)
    h = 1.0 / sample_rate_hz
    phi, gammas = polynomial_hold(a_w, b_w, h)
    weights, lag = _hold_weights(hold, gammas)
    width = len(weights)
    w_cols = [wj[:, 0] for wj in weights]
    e = np.zeros((width, nw))
    for j in range(width - 1, 0, -1):
        e[j - 1] = phi @ e[j] + w_cols[j]
    g = phi @ e[0] + w_cols[0]
    cb = float((ss.c @ ss.b)[0, 0])
    taps_y = np.array([e[j, 0::2].sum() + (ss.d if j == lag else 0.0) for j in range(width)])
    taps_dy = np.array([omega @ e[j, 1::2] + (cb if j == lag else 0.0) for j in range(width)])
    # the kernel's three taps (on up[k], up[k + 1], up[k + 2]); E_{width-1} = 0 and lag <= 1
    if np.any(taps_y[_TAPS:]) or np.any(taps_dy[_TAPS:]):  # pragma: no cover - by construction
        return None
    coefs = np.zeros((len(blocks), 8))
    for s in range(len(blocks)):
        rows = slice(2 * s, 2 * s + 2)
        coefs[s, :4] = phi[rows, rows].ravel()
        coefs[s, 4:6] = g[rows]
        coefs[s, 6] = omega[s]
    if not all(np.all(np.isfinite(a)) for a in (coefs, taps_y, taps_dy, e, to_w, from_w)):
        return None  # pragma: no cover - a safeguard; the reference path reports what it can
    return _Sections(
        coefs=coefs,
        groups=section_groups(len(blocks)),
        taps_y=np.pad(taps_y, (0, _TAPS))[:_TAPS],
        taps_dy=np.pad(taps_dy, (0, _TAPS))[:_TAPS],
        lag=lag,
        width=width,
        e=np.ascontiguousarray(e[: width - 1]),
        to_w=to_w,
        from_w=from_w,
    )


def _sections(model: ActuatorModel, sample_rate_hz: float, hold: Hold) -> _Sections | None:
    """The cached fast-path discretization, or None when the model needs the reference path."""
    if hold not in ("zoh", "foh", "cubic"):
        raise StickslipError(f"unknown hold {hold!r}; use 'zoh', 'foh' or 'cubic'")
    per_model = _CACHE.setdefault(model, {})
    key = (float(sample_rate_hz), hold)
    if key not in per_model:
        if len(per_model) >= _CACHE_PER_MODEL:
            per_model.pop(next(iter(per_model)))
        per_model[key] = _build_sections(model, sample_rate_hz, hold)
    return per_model[key]


# The times of the last response, shared (read-only) with the next one of the same length and rate.
_LAST_TIMES: tuple[int, float, NDArray[np.float64]] = (0, 0.0, np.zeros(0))


def _times(n: int, dt_s: float) -> NDArray[np.float64]:
    """``np.arange(n) * dt_s``, read-only; the last one is reused."""
    global _LAST_TIMES
    last = _LAST_TIMES
    if last[0] == n and last[1] == dt_s:
        return last[2]
    t = np.arange(n, dtype=np.float64) * dt_s
    t.setflags(write=False)
    _LAST_TIMES = (n, dt_s, t)
    return t


def _pad_values(u: NDArray[np.float64], lag: int, count: int) -> tuple[list[float], list[float]]:
    """The samples :func:`_pad_input` puts before and after ``u`` (the same arithmetic)."""
    if u.size < 4:
        return [float(u[0])] * lag, [float(u[-1])] * count

    def extend(tail: list[float], k: int) -> list[float]:
        out = []
        for _ in range(k):
            nxt = 4 * tail[-1] - 6 * tail[-2] + 4 * tail[-3] - tail[-4]
            out.append(nxt)
            tail = [*tail[1:], nxt]
        return out

    return extend(u[3::-1].tolist(), lag)[::-1], extend(u[-4:].tolist(), count)


def _check_arguments(
    model: ActuatorModel, u: ArrayLike, sample_rate_hz: float, x0: ArrayLike | None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The input as a contiguous array and the initial state; refuses bad arguments except
    non-finite input samples (:func:`_refuse_non_finite`)."""
    u = np.ascontiguousarray(np.asarray(u, dtype=float).ravel())
    if u.size == 0:
        raise StickslipError("the input has no samples")
    if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
        raise StickslipError(f"sample rate must be positive, got {sample_rate_hz!r}")
    n = model.state_space().order
    x_init = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).ravel()
    if x_init.size != n:
        raise StickslipError(
            f"initial state must have {n} entries for this model, got {x_init.size}"
        )
    return u, x_init


def _refuse_non_finite(u: NDArray[np.float64]) -> None:
    if not np.all(np.isfinite(u)):
        raise StickslipError("the input has non-finite samples; remove NaN/inf values")


def simulate(
    model: ActuatorModel,
    u: ArrayLike,
    sample_rate_hz: float,
    *,
    x0: ArrayLike | None = None,
    hold: Hold = "cubic",
) -> ActuatorResponse:
    """Response of ``model`` to the input samples ``u`` (input unit) from state ``x0`` (rest).

    Parameters
    ----------
    model
        The actuator model (a python-control or :mod:`scipy.signal` continuous-time system is
        converted, s in rad/s).
    u
        Input samples (model input unit), one per sample interval.
    sample_rate_hz
        Sample rate of ``u`` in Hz.
    x0
        State of ``model.state_space()`` at the first sample (default: rest). A feedforward
        result gives its own: ``x0=ff.initial_state``.
    hold
        How the input is reconstructed between samples: ``"zoh"`` (a DAC's staircase),
        ``"foh"`` (linear) or ``"cubic"`` (the smooth reconstruction feedforward inputs are
        computed for); the model is integrated exactly for it.

    Returns
    -------
    ActuatorResponse
        ``y`` and its time derivative ``dy`` (output unit per s, from the states: exact for
        strictly proper models) at every sample, and the state at the last sample. The
        discretization is computed once per model, sample rate and hold, and kept with the
        model.

    Examples
    --------
    One volt held for half a second settles at the DC gain:

    >>> import numpy as np
    >>> import stickslip as ss
    >>> resp = ss.simulate(ss.paper_model(), np.ones(50_000), 100_000.0)
    >>> f"{resp.y[-1]:.5f} {resp.unit}"
    '1.39995 um'
    """
    model = as_model(model)
    u, x_init = _check_arguments(model, u, sample_rate_hz, x0)
    sec = _sections(model, sample_rate_hz, hold)
    if sec is None:
        _refuse_non_finite(u)
        return _simulate_reference(model, u, sample_rate_hz, x_init, hold)
    width, lag = sec.width, sec.lag
    pre, post = _pad_values(u, lag, width - lag - 1)
    # the padded input up = [pre, u, post] at 0 .. width - 2 and at n - 1 .. n + width - 3
    first = np.array((pre + u[:width].tolist() + post)[: width - 1])
    last = np.array((pre + u[-width:].tolist() + post)[-width:][: width - 1])
    with np.errstate(invalid="ignore", over="ignore"):  # non-finite samples: refused below
        w0 = (sec.to_w @ x_init - first @ sec.e).reshape(-1, 2)
    y, dy, w = sections_recursion(
        sec.coefs,
        sec.groups,
        sec.taps_y,
        sec.taps_dy,
        u,
        np.array(pre, dtype=np.float64),
        np.array((post + [0.0] * _TAPS)[: _TAPS - 1 - lag]),  # the kernel reads up to up[n + 1]
        w0,
    )
    # Every input sample the recursion steps with reaches both states of every section and, once
    # NaN or inf, stays there (0 * inf is NaN); the others are the last two.
    if not (np.all(np.isfinite(w)) and np.all(np.isfinite(u[-2:]))):
        _refuse_non_finite(u)
    x_end = sec.from_w @ (w.ravel() + last @ sec.e)
    t = _times(u.size, 1.0 / sample_rate_hz)
    for arr in (y, dy, x_end):
        arr.setflags(write=False)
    return ActuatorResponse(t_s=t, y=y, dy=dy, final_state=x_end, unit=model.output_unit, hold=hold)


def _simulate_reference(
    model: ActuatorModel,
    u: NDArray[np.float64],
    sample_rate_hz: float,
    x_init: NDArray[np.float64],
    hold: Hold,
) -> ActuatorResponse:
    """The recursion on the whole state (the path for models without well-conditioned
    sections, and the reference the section path is tested against)."""
    ss = model.state_space()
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


def prepare_simulate(model: ActuatorModel) -> None:
    """Compile the kernel of :func:`simulate` (or load it from numba's disk cache) on 64
    samples of ``model``.

    Seconds on a cold cache (``benchmarks/bench_startup.py``). A process that will need it
    soon while another process compiles other kernels calls this first (``stickslip
    reproduce``), so that each kernel is compiled once; on a warm cache it costs milliseconds.
    """
    simulate(model, np.zeros(64), 100_000.0)


__all__ = [
    "ActuatorResponse",
    "Hold",
    "periodic_initial_state",
    "polynomial_hold",
    "prepare_simulate",
    "quintic_hermite_weights",
    "simulate",
]
