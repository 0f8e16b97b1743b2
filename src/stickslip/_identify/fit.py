"""Identification: fit a continuous-time zeros/poles/gain model to a measured frequency response.

This is the paper's Fig. 3 workflow: a measured response (e.g. from a dynamic signal analyzer)
is fitted by a rational model with chosen numbers of poles and zeros, optionally with fixed
pole/zero pairs beyond the measured band that correct the phase (the paper's z3,4 and p5,6).

Method
------
The error that is minimized is the weighted *relative* error ``(G(jw) - H(jw)) / H(jw)``, which
for small errors is ``d ln|G| + j d(phase)``: magnitude (in nepers) and phase (in radians) count
alike, whatever the size of the response.

The fixed roots ``F(s)`` are divided out of the data, and the free part ``N(x)/D(x)`` is fitted
in the scaled frequency variable ``x = s / w0`` with ``w0 = 2 pi f_hi`` (``f_hi`` the top of the
fitted band), so that the fitted points lie on ``x = j nu`` with ``0 < nu <= 1``. Polynomials
in ``x`` are written in the basis ``phi_k(x) = j^k T_k(x / j)`` (``T_k`` Chebyshev), which has
real coefficients and is well conditioned on ``nu in [-1, 1]`` (the data and their mirror image
at negative frequencies); no polynomial in rad/s is ever formed. Roots come from the colleague
matrix (:func:`numpy.polynomial.chebyshev.chebroots`).

The poles are found by one of two established iterations (they are the same fixed point written
in different bases):

* ``"sk"``: Sanathanan-Koerner iterations started from Levy's linear least-squares fit,
  ``min sum |w_i (N(x_i) - h_i D(x_i))| / |D_prev(x_i)|`` with ``D`` monic in the basis.
* ``"vf"``: relaxed vector fitting (Gustavsen 2006) in the partial-fraction basis
  ``1/(x - a_k)``; the new poles are the zeros of the weighting function ``sigma``.

After each iteration unstable poles are reflected into the left half plane. With the poles
fixed, the numerator (exactly ``n_zeros`` minus the fixed zeros roots) is the linear
least-squares solution of the true weighted relative error, so the returned model is the best
one for its poles.
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from .._errors import ModelError, StickslipError
from .._figure import fixed_layout
from .._io import atomic_write_bytes
from .._model.model import MAX_ORDER, ROOT_RANGE_RAD_S, S_UNITS, ActuatorModel
from .._summary import summary_repr
from .refine import RefinedFit, refine_fit

Method = Literal["sk", "vf"]
Target = Literal["response", "magnitude"]

#: Largest condition number accepted for the final least-squares problem.
MAX_CONDITION = 1e12
#: Most points a fit takes (in the band, with positive weight): a fit's time grows with the
#: points (the paper's 6/4 structure: 20 000 points in 6.6 s, 100 000 in 35 s), and an
#: analyzer export has a few thousand to a few tens of thousands.
MAX_FIT_POINTS = 100_000
#: Most fits an order scan runs (each combination of poles and zeros is one fit).
MAX_SCAN_FITS = 100
#: A minimum-phase fit counts as "as good" as an unconstrained one while its residual is at
#: most this factor above it.
NMP_FACTOR = 1.05

__all__ = [
    "FitResult",
    "OrderScan",
    "bode_figure",
    "coherence_weight",
    "fit_errors",
    "fit_model",
    "order_scan",
]


# ---------------------------------------------------------------------------- results
@dataclass(frozen=True)
class FitResult:
    """Result of :func:`fit_model`.

    Attributes
    ----------
    model:
        The fitted model (fixed roots included), ``s`` in the requested unit.
    iterations:
        Pole iterations done (SK or vector fitting); 0 when every pole was fixed.
    converged:
        True when the poles stopped moving (relative change below the tolerance).
    residual:
        Weighted RMS relative error ``sqrt(sum w^2 |G/H - 1|^2 / sum w^2)`` over the fitted
        points: the quantity that was minimized.
    max_relative_error:
        ``max |G/H - 1|`` over the fitted points with positive weight.
    magnitude_error_db, phase_error_deg:
        Largest magnitude error ``|20 log10 |G/H||`` (dB) and phase error ``|arg(G/H)|``
        (degrees) over the fitted points.
    band_hz:
        The frequency range that was fitted.
    n_points:
        Number of points with positive weight in the band.
    method:
        ``"sk"`` or ``"vf"``.
    condition:
        Condition number of the linear fit's final (numerator) least-squares problem.
    refined:
        True when the linear fit was refined by nonlinear least squares.
    starts, evaluations:
        Starts the refinement tried and the residual evaluations it used in all.
    removed_poles, removed_zeros:
        Roots (``s`` unit) the refinement removed because the data do not determine them.
    notes:
        Plain-language remarks: a band edge snapped to the data, removed roots, poles far
        below the band, and whether the data call for a non-minimum-phase model.
    """

    model: ActuatorModel
    iterations: int
    converged: bool
    residual: float
    max_relative_error: float
    magnitude_error_db: float
    phase_error_deg: float
    band_hz: tuple[float, float]
    n_points: int
    method: str
    condition: float
    refined: bool = False
    starts: int = 0
    evaluations: int = 0
    removed_poles: tuple[complex, ...] = ()
    removed_zeros: tuple[complex, ...] = ()
    notes: tuple[str, ...] = ()

    def __repr__(self) -> str:
        return summary_repr(self)


@dataclass(frozen=True)
class OrderScan:
    """Result of :func:`order_scan`: the weighted residual for each number of poles and zeros.

    ``residual[i, j]`` is the :attr:`FitResult.residual` for ``poles[i]`` poles and
    ``zeros[j]`` zeros (totals, fixed roots included); NaN where that order cannot be fitted
    (``messages`` says why).
    """

    poles: tuple[int, ...]
    zeros: tuple[int, ...]
    residual: NDArray[np.float64]
    messages: dict[tuple[int, int], str] = field(default_factory=dict)

    def rows(self) -> list[tuple[int, int, float]]:
        """``(n_poles, n_zeros, residual)`` for every fitted order."""
        return [
            (p, z, float(self.residual[i, j]))
            for i, p in enumerate(self.poles)
            for j, z in enumerate(self.zeros)
            if math.isfinite(self.residual[i, j])
        ]

    def suggest(self, factor: float = 1.5) -> tuple[int, int]:
        """The lowest order (fewest poles, then fewest zeros) whose residual is within
        ``factor`` times the smallest residual of the scan."""
        rows = self.rows()
        if not rows:
            raise StickslipError("no order of the scan could be fitted; see the scan's messages")
        best = min(r for _, _, r in rows)
        ok = [(p, z) for p, z, r in rows if r <= factor * best]
        return min(ok)

    def table(self) -> str:
        """A small text table: one row per number of poles, one column per number of zeros."""
        head = "poles\\zeros " + " ".join(f"{z:>10d}" for z in self.zeros)
        lines = [head]
        for i, p in enumerate(self.poles):
            cells = [
                f"{self.residual[i, j]:10.3e}"
                if math.isfinite(self.residual[i, j])
                else " " * 9 + "-"
                for j in range(len(self.zeros))
            ]
            lines.append(f"{p:>11d} " + " ".join(cells))
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.table()

    def __repr__(self) -> str:
        return summary_repr(self)


# ---------------------------------------------------------------------------- input checks
def _as_roots(values: Sequence[complex] | ArrayLike, what: str) -> NDArray[np.complex128]:
    r = np.atleast_1d(np.asarray(values, dtype=complex)).ravel()
    if r.size and not np.all(np.isfinite(r)):
        raise StickslipError(f"a fixed {what} is not finite; give finite numbers")
    return r


def _prepare(
    frequency_hz: ArrayLike,
    response: ArrayLike,
    weight: ArrayLike | None,
    band_hz: tuple[float, float] | None,
) -> tuple[
    NDArray[np.float64],
    NDArray[np.complex128],
    NDArray[np.float64],
    tuple[float, float],
    tuple[str, ...],
]:
    """Checked, sorted data restricted to the band with positive weight, and notes.

    A band edge beyond the data by at most the spacing of the data at that edge is moved onto
    the data (with a note): a band of 10-1000 Hz asked of an estimate whose first bin is
    12.2 Hz fits from 12.2 Hz.
    """
    f = np.asarray(frequency_hz, dtype=float)
    h = np.asarray(response, dtype=complex)
    if f.ndim != 1 or f.size == 0:
        raise StickslipError("frequency_hz must be a non-empty 1-D array of frequencies in Hz")
    if h.shape != f.shape:
        raise StickslipError(
            f"response has shape {h.shape} but frequency_hz has {f.shape}; give one complex "
            "response value per frequency"
        )
    if not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise StickslipError(
            "frequency_hz must be finite and positive; remove the DC point and any NaN/inf"
        )
    bad = ~np.isfinite(h)
    if np.any(bad):
        raise StickslipError(
            f"response is not finite at {int(bad.sum())} point(s), first at "
            f"{f[bad][0]:.6g} Hz; remove those points or give them weight 0 after replacing them"
        )
    if np.any(h == 0):
        raise StickslipError(
            f"response is exactly zero at {f[h == 0][0]:.6g} Hz; the fit uses relative errors, "
            "remove zero points"
        )
    if weight is None:
        w = np.ones_like(f)
    else:
        w = np.asarray(weight, dtype=float)
        if w.shape != f.shape:
            raise StickslipError(
                f"weight has shape {w.shape} but frequency_hz has {f.shape}; give one weight "
                "per frequency"
            )
        if not np.all(np.isfinite(w)) or np.any(w < 0):
            raise StickslipError("weights must be finite and non-negative")
    lo, hi = float(np.min(f)), float(np.max(f))
    notes: list[str] = []
    if band_hz is not None:
        try:
            b_lo, b_hi = (float(v) for v in band_hz)
        except (TypeError, ValueError) as exc:
            raise StickslipError("band_hz must be a pair (low, high) of frequencies in Hz") from exc
        if not (math.isfinite(b_lo) and math.isfinite(b_hi) and 0 < b_lo < b_hi):
            raise StickslipError(f"band_hz must satisfy 0 < low < high, got ({b_lo:g}, {b_hi:g})")
        tol = 1e-9 * hi
        fs = np.unique(f)
        step_lo = float(fs[1] - fs[0]) if fs.size > 1 else 0.0
        step_hi = float(fs[-1] - fs[-2]) if fs.size > 1 else 0.0
        if b_lo < lo - tol and lo - b_lo <= step_lo * (1 + 1e-9) and b_hi > lo:
            notes.append(
                f"band edge {b_lo:g} Hz is below the lowest measured frequency {lo:g} Hz (within "
                f"one point spacing): fitting from {lo:g} Hz"
            )
            b_lo = lo
        if b_hi > hi + tol and b_hi - hi <= step_hi * (1 + 1e-9) and b_lo < hi:
            notes.append(
                f"band edge {b_hi:g} Hz is above the highest measured frequency {hi:g} Hz (within "
                f"one point spacing): fitting up to {hi:g} Hz"
            )
            b_hi = hi
        if b_lo < lo - tol or b_hi > hi + tol:
            raise StickslipError(
                f"band {b_lo:g}-{b_hi:g} Hz is outside the measured data ({lo:g}-{hi:g} Hz); "
                f"choose a band within {lo:g}-{hi:g} Hz"
            )
        lo, hi = max(b_lo, lo), min(b_hi, hi)
    keep = (f >= lo) & (f <= hi) & (w > 0)
    order = np.argsort(f[keep], kind="stable")
    return f[keep][order], h[keep][order], w[keep][order], (lo, hi), tuple(notes)


def coherence_weight(coherence: ArrayLike, *, floor: float = 1e-3) -> NDArray[np.float64]:
    """Fit weights from the coherence ``gamma^2`` of a measured response.

    The relative standard deviation of an averaged frequency-response estimate is proportional
    to ``sqrt((1 - gamma^2) / gamma^2)``, so the weight on the relative error is its inverse,
    ``sqrt(gamma^2 / (1 - gamma^2))`` (``1 - gamma^2`` is floored at ``floor``).
    """
    g = np.asarray(coherence, dtype=float)
    if not np.all(np.isfinite(g)) or np.any(g < 0) or np.any(g > 1):
        raise StickslipError("coherence must lie in [0, 1]")
    return np.asarray(np.sqrt(g / np.maximum(1.0 - g, floor)))


# ---------------------------------------------------------------------------- numerics
def _basis(nu: NDArray[np.float64], degree: int) -> NDArray[np.complex128]:
    """Columns ``phi_k(j nu) = j^k T_k(nu)``, k = 0..degree."""
    t = np.empty((nu.size, degree + 1))
    t[:, 0] = 1.0
    if degree >= 1:
        t[:, 1] = nu
    for k in range(2, degree + 1):
        t[:, k] = 2 * nu * t[:, k - 1] - t[:, k - 2]
    return np.asarray(t * (1j ** np.arange(degree + 1)))


def _roots(coef: NDArray[np.float64]) -> NDArray[np.complex128]:
    """Roots in x of the real polynomial ``sum coef_k phi_k(x)``, conjugate pairs made exact."""
    c = np.trim_zeros(np.asarray(coef, dtype=float), "b")
    if c.size <= 1:
        return np.zeros(0, dtype=complex)
    nu_roots = np.polynomial.chebyshev.chebroots(c * (1j ** np.arange(c.size)))
    return _pair_conjugates(1j * np.asarray(nu_roots, dtype=complex))


def _pair_conjugates(r: NDArray[np.complex128], tol: float = 1e-7) -> NDArray[np.complex128]:
    """Make conjugate pairs exact and nearly-real roots real."""
    r = np.asarray(r, dtype=complex)
    scale = np.maximum(np.abs(r), 1e-300)
    upper = [z for z, s in zip(r, scale, strict=True) if z.imag > tol * s]
    lower = [z for z, s in zip(r, scale, strict=True) if z.imag < -tol * s]
    out = [complex(z.real) for z, s in zip(r, scale, strict=True) if abs(z.imag) <= tol * s]
    for z in upper:
        if not lower:
            out.append(complex(z.real))
            continue
        k = int(np.argmin([abs(z - np.conj(q)) for q in lower]))
        q = lower.pop(k)
        m = 0.5 * (z + np.conj(q))
        out.extend([m, np.conj(m)])
    out.extend(complex(q.real) for q in lower)
    return np.array(out, dtype=complex)


def _stabilize(p: NDArray[np.complex128]) -> NDArray[np.complex128]:
    """Reflect poles in the right half plane (or on the axis) into the left half plane."""
    p = np.asarray(p, dtype=complex).copy()
    re = p.real
    small = 1e-6 * np.maximum(np.abs(p), 1e-12)
    p = np.where(re > 0, -re + 1j * p.imag, p)
    p = np.where(np.abs(p.real) < small, -small + 1j * p.imag, p)
    return np.asarray(p)


def _lstsq(a: NDArray[np.float64], b: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
    """Least squares with column equilibration; returns the solution and the condition number.

    The systems are tall and narrow (thousands of rows, a dozen columns). They are solved by
    Cholesky-QR2 (two Cholesky-QR passes; as accurate as Householder QR while the condition
    number stays below ~1e7), which needs only small matrix products: threaded LAPACK least
    squares is much slower on such shapes on a loaded machine. Worse-conditioned systems fall
    back to the SVD solver.
    """
    norms = np.linalg.norm(a, axis=0)
    norms[norms == 0] = 1.0
    an = a / norms
    try:
        r1 = np.linalg.cholesky(an.T @ an).T
        q = an @ np.linalg.inv(r1)
        r2 = np.linalg.cholesky(q.T @ q).T
        q = q @ np.linalg.inv(r2)
        r = r2 @ r1
        sv = np.linalg.svd(r, compute_uv=False)
        cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
        if cond < 1e7:
            return scipy.linalg.solve_triangular(r, q.T @ b) / norms, cond
    except np.linalg.LinAlgError:
        pass
    sol, _, _, sv = np.linalg.lstsq(an, b, rcond=None)
    cond = float(sv[0] / sv[-1]) if sv.size and sv[-1] > 0 else math.inf
    return sol / norms, cond


def _stack(a: NDArray[Any]) -> NDArray[np.float64]:
    return np.concatenate([a.real, a.imag], axis=0)


def _pole_change(new: NDArray[np.complex128], old: NDArray[np.complex128]) -> float:
    if new.size != old.size:
        return math.inf
    a = np.sort_complex(new)
    b = np.sort_complex(old)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-12)))


def _prod(x: NDArray[Any], roots: NDArray[Any]) -> NDArray[np.complex128]:
    out = np.ones(np.shape(x), dtype=complex)
    for r in roots:
        out = out * (x - r)
    return out


def _sk_poles(
    nu: NDArray[np.float64],
    h: NDArray[np.complex128],
    v: NDArray[np.float64],
    n: int,
    m: int,
    max_iterations: int,
    tol: float,
) -> tuple[NDArray[np.complex128], int, bool]:
    """Sanathanan-Koerner iterations from Levy's start; returns poles in x."""
    x = 1j * nu
    phi = _basis(nu, max(n, m))
    dprev = np.ones_like(x)
    poles = np.zeros(0, dtype=complex)
    for it in range(1, max_iterations + 1):
        wt = v / np.abs(dprev)
        cols = np.hstack([phi[:, : m + 1] * wt[:, None], -(h * wt)[:, None] * phi[:, :n]])
        rhs = h * wt * phi[:, n]
        sol, _ = _lstsq(_stack(cols), _stack(rhs))
        den = np.concatenate([sol[m + 1 :], [1.0]])
        new = _stabilize(_roots(den))
        if new.size != n:  # degenerate denominator: keep the previous poles
            return poles, it, False
        change = _pole_change(new, poles)
        poles = new
        d = _prod(x, poles)
        dprev = d / np.sqrt(np.mean(np.abs(d) ** 2))
        if change < tol:
            return poles, it, True
    return poles, max_iterations, False


def _pf_basis(
    x: NDArray[Any], poles: NDArray[np.complex128]
) -> tuple[NDArray[np.complex128], NDArray[np.float64], NDArray[np.float64]]:
    """Real partial-fraction basis for ``poles`` and its real (A, b) realization."""
    reals = [p for p in poles if p.imag == 0]
    pairs = [p for p in poles if p.imag > 0]
    n = len(reals) + 2 * len(pairs)
    cols = np.empty((x.size, n), dtype=complex)
    a = np.zeros((n, n))
    b = np.zeros(n)
    k = 0
    for p in reals:
        cols[:, k] = 1.0 / (x - p.real)
        a[k, k] = p.real
        b[k] = 1.0
        k += 1
    for p in pairs:
        g1 = 1.0 / (x - p)
        g2 = 1.0 / (x - np.conj(p))
        cols[:, k] = g1 + g2
        cols[:, k + 1] = 1j * g1 - 1j * g2
        a[k : k + 2, k : k + 2] = [[p.real, p.imag], [-p.imag, p.real]]
        b[k] = 2.0
        k += 2
    return cols, a, b


def _vf_start(nu: NDArray[np.float64], n: int) -> NDArray[np.complex128]:
    """Starting poles: lightly damped pairs spread over the band (log spacing), one real pole."""
    lo = max(float(nu.min()), 1e-3)
    beta = np.geomspace(lo, 1.0, max(n // 2, 1)) if n >= 2 else np.zeros(0)
    start = [complex(-b / 100, b) for b in beta[: n // 2]]
    start += [complex(-b / 100, -b) for b in beta[: n // 2]]
    if n % 2:
        start.append(complex(-math.sqrt(lo)))
    return np.array(start, dtype=complex)


def _vf_poles(
    nu: NDArray[np.float64],
    h: NDArray[np.complex128],
    v: NDArray[np.float64],
    n: int,
    max_iterations: int,
    tol: float,
) -> tuple[NDArray[np.complex128], int, bool]:
    """Relaxed vector fitting of the poles (Gustavsen 2006) in x."""
    x = 1j * nu
    poles = _vf_start(nu, n)
    npts = x.size
    for it in range(1, max_iterations + 1):
        phi, a, b = _pf_basis(x, poles)
        one = np.ones((npts, 1))
        # unknowns: c (n), d, c_sigma (n), d_sigma
        cols = np.hstack([phi, one, -h[:, None] * phi, -h[:, None]]) * v[:, None]
        rows = _stack(cols)
        # relaxation: Re sum_i v_i sigma(x_i) = sum_i v_i, scaled to the data
        scale = float(np.linalg.norm(v * h)) / npts
        extra = np.concatenate([np.zeros(n + 1), np.sum(phi.real * v[:, None], axis=0), [v.sum()]])
        rows = np.vstack([rows, scale * extra])
        rhs = np.concatenate([np.zeros(2 * npts), [scale * v.sum()]])
        sol, _ = _lstsq(rows, rhs)
        c_sig, d_sig = sol[n + 1 : 2 * n + 1], sol[2 * n + 1]
        if abs(d_sig) < 1e-8:  # relaxation degenerate: fix d_sigma = 1 (classic VF)
            cols2 = np.hstack([phi, one, -h[:, None] * phi]) * v[:, None]
            sol2, _ = _lstsq(_stack(cols2), _stack(h * v))
            c_sig, d_sig = sol2[n + 1 : 2 * n + 1], 1.0
        zeros_sigma = np.linalg.eigvals(a - np.outer(b, c_sig) / d_sig)
        new = _stabilize(_pair_conjugates(zeros_sigma))
        change = _pole_change(new, poles)
        poles = new
        if change < tol:
            return poles, it, True
    return poles, max_iterations, False


def _numerator(
    nu: NDArray[np.float64],
    h: NDArray[np.complex128],
    v: NDArray[np.float64],
    poles: NDArray[np.complex128],
    m: int,
) -> tuple[NDArray[np.complex128], float, float]:
    """Best numerator of degree m for fixed poles: (zeros in x, leading factor, condition).

    The model is ``lead * prod(x - z) / prod(x - p)``; ``v`` already includes 1/|H|.
    """
    x = 1j * nu
    d = _prod(x, poles)
    dscale = float(np.sqrt(np.mean(np.abs(d) ** 2)))
    phi = _basis(nu, m)
    cols = phi / (d / dscale)[:, None] * v[:, None]
    sol, cond = _lstsq(_stack(cols), _stack(h * v))
    zeros = _roots(sol)
    if zeros.size != m:
        raise StickslipError(
            f"the fitted numerator has degree {zeros.size}, not the {m} asked for; "
            "lower n_zeros (the data do not support that many zeros)"
        )
    lead = float(sol[m]) * (2.0 ** (m - 1) if m >= 1 else 1.0) * dscale
    return zeros, lead, cond


def _fit_free(
    nu: NDArray[np.float64],
    h: NDArray[np.complex128],
    w: NDArray[np.float64],
    n: int,
    m: int,
    method: str,
    max_iterations: int,
    tol: float,
) -> tuple[NDArray[np.complex128], NDArray[np.complex128], float, int, bool, float]:
    """Fit ``lead * prod(x - z) / prod(x - p)`` to ``h`` (relative error, weights ``w``).

    Returns poles and zeros in x, the leading factor, iterations, converged, condition.
    """
    v = w / np.abs(h)
    iterations, converged = 0, True
    poles = np.zeros(0, dtype=complex)
    if n > 0:
        if method == "sk":
            poles, iterations, converged = _sk_poles(nu, h, v, n, m, max_iterations, tol)
        else:
            poles, iterations, converged = _vf_poles(nu, h, v, n, max_iterations, tol)
    if poles.size != n or not np.all(np.isfinite(poles)):
        raise StickslipError(
            f"the fit with {n} free poles and {m} free zeros is degenerate; lower the order "
            "or widen the band"
        )
    zeros, lead, cond = _numerator(nu, h, v, poles, m)
    return poles, zeros, lead, iterations, converged, cond


def _fit_magnitude(
    nu: NDArray[np.float64],
    h: NDArray[np.complex128],
    w: NDArray[np.float64],
    n: int,
    m: int,
    method: str,
    max_iterations: int,
    tol: float,
) -> tuple[NDArray[np.complex128], NDArray[np.complex128], float, int, bool, float]:
    """Minimum-phase fit of ``|h|`` only, by phase retrieval.

    Start from the complex fit; then repeatedly give the data the phase of the current model,
    ``|h| exp(j arg G)``, refit, and reflect right-half-plane zeros (an all-pass change: the
    magnitude is kept). Each step cannot increase the magnitude error of an exact
    least-squares fit; stop when the weighted magnitude residual stops falling.
    """
    x = 1j * nu
    mag = np.abs(h)
    target = h
    best: tuple[NDArray[np.complex128], NDArray[np.complex128], float, int, bool, float] | None
    best, best_res = None, math.inf
    total = 0
    converged = False
    for _ in range(max_iterations):
        poles, zeros, lead, its, _, cond = _fit_free(
            nu, target, w, n, m, method, max_iterations, tol
        )
        total += its
        zeros = np.where(zeros.real > 0, -np.conj(zeros), zeros)
        g = lead * _prod(x, zeros) / _prod(x, poles)
        res = float(np.sqrt(np.sum((w * (np.abs(g) / mag - 1.0)) ** 2) / np.sum(w**2)))
        if res < best_res * (1 - 1e-9):
            best, best_res = (poles, zeros, lead, total, False, cond), res
        else:
            converged = True
            break
        target = mag * np.exp(1j * np.angle(g))
    assert best is not None
    poles, zeros, lead, _, _, cond = best
    g0 = lead * _prod(x[:1], zeros)[0] / _prod(x[:1], poles)[0]
    if np.real(h[0] / g0) < 0:  # the sign that matches the measured low-frequency phase
        lead = -lead
    return poles, zeros, lead, total, converged, cond


def _measurement(data: Any, response: Any) -> tuple[Any, Any, tuple[str, str]]:
    """``(frequency_hz, response, (input_unit, output_unit))`` from two arrays, a
    :class:`FrequencyResponseData` or a ``control.FrequencyResponseData``."""
    from .measure import FrequencyResponseData

    if isinstance(data, FrequencyResponseData):
        if response is not None:
            raise StickslipError("give a measurement alone, or frequency_hz and response")
        return data.frequency_hz, data.response, (data.input_unit, data.output_unit)
    if type(data).__module__.startswith("control."):  # control.FrequencyResponseData
        if response is not None:
            raise StickslipError("give a measurement alone, or frequency_hz and response")
        frd = FrequencyResponseData.from_control(data)
        return frd.frequency_hz, frd.response, (frd.input_unit, frd.output_unit)
    if response is None:
        raise StickslipError(
            "give frequency_hz and response, or one measurement (stickslip or "
            "control.FrequencyResponseData)"
        )
    return data, response, ("V", "um")


# ---------------------------------------------------------------------------- public API
def fit_model(
    frequency_hz: ArrayLike | Any,
    response: ArrayLike | None = None,
    *,
    n_poles: int,
    n_zeros: int,
    weight: ArrayLike | None = None,
    band_hz: tuple[float, float] | None = None,
    fixed_zeros: Sequence[complex] = (),
    fixed_poles: Sequence[complex] = (),
    s_unit: str = "rad/ms",
    method: Method = "vf",
    target: Target = "response",
    minimum_phase: bool = False,
    refine: bool = True,
    max_iterations: int = 50,
    tolerance: float = 1e-10,
    input_unit: str | None = None,
    output_unit: str | None = None,
    name: str = "fitted",
) -> FitResult:
    """Fit ``G(s) = K prod(s - z) / prod(s - p)`` to a measured frequency response.

    Parameters
    ----------
    frequency_hz, response:
        Measured frequencies (Hz, positive) and complex response (output_unit/input_unit).
        Instead of the two arrays, ``frequency_hz`` may be a measurement alone: a
        :class:`~stickslip.FrequencyResponseData` (its units are used) or a
        ``control.FrequencyResponseData`` (SISO; its ``omega`` in rad/s).
    n_poles, n_zeros:
        Total numbers of poles and zeros of the model, *including* the fixed ones: the paper's
        model is ``n_poles=6, n_zeros=4`` with two fixed poles and two fixed zeros.
    weight:
        Non-negative weight per point on the relative error (e.g. :func:`coherence_weight`);
        points with weight 0 are ignored.
    band_hz:
        ``(low, high)``: fit only the points in this band (must lie within the data).
    fixed_zeros, fixed_poles:
        Roots in ``s_unit`` (e.g. ``(-94.248, -94.248)`` rad/ms as in Table I), multiplied in
        and kept fixed; complex roots in conjugate pairs, poles stable.
    s_unit:
        Unit of ``s`` of the returned model (``"rad/ms"`` suits kHz-range actuators).
    method:
        ``"sk"`` (Sanathanan-Koerner from Levy's start) or ``"vf"`` (relaxed vector fitting).
    target:
        ``"response"`` fits the complex response (magnitude and phase). ``"magnitude"`` fits
        ``|H|`` only and returns a minimum-phase model (phase retrieval: the data are given the
        phase of the current fit and refitted until the magnitude error stops falling): the
        paper's lower-order model, whose magnitude matches while its phase need not. Its
        residual is the weighted RMS of ``|G|/|H| - 1``; ``iterations`` counts all pole
        iterations.
    minimum_phase:
        Constrain the zeros to the left half plane (a stable, minimum-phase model that
        inverts exactly). The result's notes say when an unconstrained fit is markedly better
        (the data call for a non-minimum-phase model).
    refine:
        After the linear iterations, minimize the weighted relative error over all free
        zeros, poles and the gain by nonlinear least squares (Levenberg-Marquardt) from
        several starts, keep the best, and remove roots the data do not determine (see
        :mod:`stickslip._identify.refine`). ``False`` returns the linear fit as it is.
    max_iterations, tolerance:
        Stop the pole iteration after this many steps, or when no pole moves by more than
        ``tolerance`` relative to its size.
    input_unit, output_unit:
        Units of the model (default: those of a measurement object, else V and um).

    Returns
    -------
    FitResult
        The model, its errors over the band and notes (see :class:`FitResult`).

    Raises
    ------
    StickslipError
        For non-finite data, a band outside the data, too few points for the order, more zeros
        than poles, unstable fixed poles or an ill-conditioned fit.

    Examples
    --------
    The lower-order model of Table I (4 poles, 2 zeros) from its own response:

    >>> import numpy as np
    >>> import stickslip as ss
    >>> truth = ss.paper_lower_order_model()
    >>> f = np.geomspace(10.0, 1000.0, 300)
    >>> fit = ss.fit_model(f, truth.frequency_response(f), n_poles=4, n_zeros=2)
    >>> [round(float(f0), 1) for f0, zeta in fit.model.resonances()], fit.converged
    ([453.9, 507.8], True)
    >>> bool(fit.max_relative_error < 1e-6)
    True
    """
    frequency_hz, response, units = _measurement(frequency_hz, response)
    input_unit = input_unit if input_unit is not None else units[0]
    output_unit = output_unit if output_unit is not None else units[1]
    if s_unit not in S_UNITS:
        raise StickslipError(f"unknown s unit {s_unit!r}; use one of {', '.join(S_UNITS)}")
    if method not in ("sk", "vf"):
        raise StickslipError(f"unknown fit method {method!r}; use 'sk' or 'vf'")
    if target not in ("response", "magnitude"):
        raise StickslipError(f"unknown fit target {target!r}; use 'response' or 'magnitude'")
    for label, val in (("n_poles", n_poles), ("n_zeros", n_zeros)):
        if isinstance(val, bool) or not isinstance(val, int | np.integer) or val < 0:
            raise StickslipError(f"{label} must be a non-negative integer, got {val!r}")
    if n_poles < 1:
        raise StickslipError("n_poles must be at least 1; an actuator model needs a pole")
    if n_poles > MAX_ORDER:
        raise StickslipError(
            f"n_poles = {n_poles} is more than the {MAX_ORDER} poles a model may have; lower it"
        )
    if n_zeros > n_poles:
        raise StickslipError(
            f"{n_zeros} zeros but only {n_poles} poles: the model would be improper; "
            f"use at most {n_poles} zeros"
        )
    if not (isinstance(max_iterations, int) and max_iterations >= 1):
        raise StickslipError(f"max_iterations must be a positive integer, got {max_iterations!r}")
    fz = _as_roots(fixed_zeros, "zero")
    fp = _as_roots(fixed_poles, "pole")
    lo_rad, hi_rad = ROOT_RANGE_RAD_S
    for kind, fixed_roots in (("zero", fz), ("pole", fp)):
        with np.errstate(over="ignore"):
            mag = np.abs(fixed_roots) * S_UNITS[s_unit]
        bad = (mag > hi_rad) | ((mag < lo_rad) & ((mag > 0) | (kind == "pole")))
        if np.any(bad):
            r = fixed_roots[bad][0]
            raise StickslipError(
                f"fixed {kind} {r.real if r.imag == 0 else r:.4g} {s_unit} is outside the "
                f"{lo_rad:g}-{hi_rad:g} rad/s a model's roots may have; check it and --s-unit"
            )
    if fp.size and np.any(fp.real >= 0):
        raise StickslipError(
            f"fixed pole {fp[fp.real >= 0][0]:.6g} {s_unit} is not stable; give fixed poles "
            "with negative real part"
        )
    n = int(n_poles) - fp.size
    m = int(n_zeros) - fz.size
    if n < 0 or m < 0:
        raise StickslipError(
            f"{fp.size} fixed poles and {fz.size} fixed zeros exceed the totals n_poles="
            f"{n_poles}, n_zeros={n_zeros}; the totals include the fixed roots, so raise them"
        )
    f, h, w, band, band_notes = _prepare(frequency_hz, response, weight, band_hz)
    n_unknown = n + m + 1
    if f.size > MAX_FIT_POINTS:
        raise StickslipError(
            f"{f.size} points in the band {band[0]:g}-{band[1]:g} Hz, more than the "
            f"{MAX_FIT_POINTS} a fit takes; narrow the band (--band-hz) or thin the file to "
            f"one point in {math.ceil(f.size / MAX_FIT_POINTS)}"
        )
    if f.size < n_unknown:
        raise StickslipError(
            f"only {f.size} points with positive weight in the band {band[0]:g}-{band[1]:g} Hz "
            f"for {n_unknown} free parameters ({n} free poles, {m} free zeros, gain); "
            f"measure at least {n_unknown} points or lower the order"
        )
    if np.unique(f).size != f.size:
        raise StickslipError("frequency_hz has repeated frequencies; average or remove them")

    scale = S_UNITS[s_unit]
    w0 = 2 * math.pi * band[1] / scale  # in s_unit
    s = 1j * 2 * math.pi * f / scale
    fixed = _prod(s, fz) / _prod(s, fp)
    h_free = h / fixed
    nu = f / band[1]
    with np.errstate(all="ignore"):
        if target == "response":
            poles_x, zeros_x, lead, iterations, converged, cond = _fit_free(
                nu, h_free, w, n, m, method, max_iterations, tolerance
            )
        else:
            poles_x, zeros_x, lead, iterations, converged, cond = _fit_magnitude(
                nu, h_free, w, n, m, method, max_iterations, tolerance
            )
    if not math.isfinite(cond) or cond > MAX_CONDITION:
        raise StickslipError(
            f"the fit is ill-conditioned (condition number {cond:.3g}): the data cannot "
            f"support {n_poles} poles and {n_zeros} zeros; lower the order or widen the band"
        )
    lead_ok = math.isfinite(lead) and lead != 0.0 and bool(np.all(np.isfinite(zeros_x)))
    if not lead_ok:
        raise StickslipError(
            f"the fitted gain or zeros are not finite for {n_poles} poles and {n_zeros} zeros; "
            "lower the order"
        )
    notes = list(band_notes)
    linear = (poles_x, zeros_x, lead)
    removed_p: tuple[complex, ...] = ()
    removed_z: tuple[complex, ...] = ()
    starts = evaluations = 0
    if refine:
        with np.errstate(all="ignore"):
            ref = refine_fit(
                nu,
                h_free,
                w,
                poles_x,
                zeros_x,
                lead,
                magnitude=target == "magnitude",
                minimum_phase=minimum_phase,
            )
        poles_x, zeros_x, lead = ref.poles, ref.zeros, ref.lead
        starts, evaluations = ref.starts, ref.evaluations
        removed_p = tuple(complex(r * w0) for r in (*ref.removed_poles, *ref.unbounded_poles))
        removed_z = tuple(complex(r * w0) for r in (*ref.removed_zeros, *ref.unbounded_zeros))
        notes += _refinement_notes(ref, band, minimum_phase, target)
    elif minimum_phase and target == "response" and np.any(zeros_x.real > 0):
        raise StickslipError(
            "minimum_phase needs the refinement (refine=True): the linear fit has "
            "right-half-plane zeros"
        )

    def build(p_x: NDArray[np.complex128], z_x: NDArray[np.complex128], k: float) -> ActuatorModel:
        gain = k * w0 ** (p_x.size - z_x.size)
        if not (math.isfinite(gain) and gain != 0.0):
            raise StickslipError(
                f"the fitted gain is not finite for {n_poles} poles and {n_zeros} zeros; "
                "lower the order"
            )
        return ActuatorModel.from_zpk(
            np.concatenate([fz, z_x * w0]),
            np.concatenate([fp, p_x * w0]),
            gain,
            s_unit=s_unit,
            input_unit=input_unit,
            output_unit=output_unit,
            name=name,
        )

    try:
        model = build(poles_x, zeros_x, lead)
    except ModelError as exc:
        if not refine or (minimum_phase and np.any(linear[1].real > 0)):
            raise StickslipError(
                f"the fitted model cannot be used ({exc}); lower the order or widen the band"
            ) from None
        model = build(*linear)  # the linear fit, as it was before the refinement
        notes.append(
            f"the refined model cannot be realized ({exc}): this is the linear fit; lower the "
            "order or widen the band"
        )
        removed_p = removed_z = ()
    g = model.frequency_response(f)
    rel = g / h - 1.0
    fitted = rel if target == "response" else np.abs(g / h) - 1.0
    residual = float(np.sqrt(np.sum((w * np.abs(fitted)) ** 2) / np.sum(w**2)))
    ratio = g / h
    return FitResult(
        model=model,
        iterations=iterations,
        converged=converged,
        residual=residual,
        max_relative_error=float(np.max(np.abs(rel))),
        magnitude_error_db=float(np.max(np.abs(20 * np.log10(np.abs(ratio))))),
        phase_error_deg=float(np.max(np.abs(np.degrees(np.angle(ratio))))),
        band_hz=band,
        n_points=int(f.size),
        method=method,
        condition=cond,
        refined=bool(refine),
        starts=starts,
        evaluations=evaluations,
        removed_poles=removed_p,
        removed_zeros=removed_z,
        notes=tuple(notes),
    )


def _hz(r: complex, f_hi: float) -> str:
    """A root in x as text: its frequency in Hz (and RHP / real)."""
    return f"{abs(r) * f_hi:.4g} Hz"


def _refinement_notes(
    ref: RefinedFit, band: tuple[float, float], minimum_phase: bool, target: str
) -> list[str]:
    f_hi = band[1]

    def hz(roots: Iterable[complex]) -> str:
        return ", ".join(_hz(r, f_hi) for r in roots if r.imag >= 0)

    notes = []
    if ref.removed_poles:
        notes.append(
            f"removed pole(s) at {hz(ref.removed_poles)} and zero(s) at {hz(ref.removed_zeros)}"
            f" below the band ({band[0]:g} Hz): they cancel there and only set the DC gain, "
            f"which the data do not determine; the model keeps {ref.poles.size} free poles and "
            f"{ref.zeros.size} free zeros"
        )
    if ref.reflected_zeros:
        notes.append(
            f"reflected right-half-plane zero(s) at {hz(ref.reflected_zeros)}, far above the "
            "band, into the left half plane (their phase in the band is below the noise)"
        )
    if ref.unbounded_poles or ref.unbounded_zeros:
        what = " and ".join(
            f"{kind}(s) at {hz(roots)}"
            for kind, roots in (("pole", ref.unbounded_poles), ("zero", ref.unbounded_zeros))
            if roots
        )
        notes.append(
            f"removed {what}: the fit drove them off to infinity (the data ask for another "
            f"relative degree); the model keeps {ref.poles.size} free poles and "
            f"{ref.zeros.size} free zeros"
        )
    if ref.doublets:
        pairs = "; ".join(f"{_hz(p, f_hi)} / {_hz(z, f_hi)}" for p, z in ref.doublets)
        notes.append(
            f"pole/zero pair(s) at {pairs} nearly cancel: the data support a model with fewer "
            "poles and zeros"
        )
    if ref.far_above:
        notes.append(
            f"root(s) at {hz(ref.far_above)} lie far above the band ({f_hi:g} Hz): the data "
            "hardly determine them"
        )
    if ref.below_band:
        notes.append(
            f"pole(s) at {hz(ref.below_band)} lie far below the band ({band[0]:g} Hz): the DC "
            "gain is an extrapolation the data do not support; measure down to lower frequencies"
        )
    if target != "response" or ref.other_residual is None or ref.other_zeros is None:
        return notes
    res, other = ref.residual, ref.other_residual
    if minimum_phase:
        rhp = [z for z in ref.other_zeros if z.real > 0]
        if rhp and other * NMP_FACTOR < res:
            notes.append(
                "the data call for a non-minimum-phase model: an unconstrained fit has "
                f"right-half-plane zero(s) at {hz(rhp)} and residual {other:.3g}, the "
                f"minimum-phase fit {res:.3g}"
            )
    else:
        rhp = [z for z in ref.zeros if z.real > 0]
        if other <= NMP_FACTOR * res:
            notes.append(
                f"the fit has right-half-plane zero(s) at {hz(rhp)}, but a minimum-phase fit is "
                f"as good (residual {other:.3g} vs {res:.3g}): fit with minimum_phase=True "
                "(--minimum-phase) to invert it exactly"
            )
        else:
            notes.append(
                f"the data call for a non-minimum-phase model: right-half-plane zero(s) at "
                f"{hz(rhp)}; the best minimum-phase fit has residual {other:.3g} vs {res:.3g}. "
                "Invert it with a method for non-minimum-phase models (--method noncausal, "
                "periodic or preview; NoncausalInverse() in Python)"
            )
    return notes


def order_scan(
    frequency_hz: ArrayLike,
    response: ArrayLike,
    *,
    poles: Iterable[int],
    zeros: Iterable[int] | None = None,
    weight: ArrayLike | None = None,
    band_hz: tuple[float, float] | None = None,
    fixed_zeros: Sequence[complex] = (),
    fixed_poles: Sequence[complex] = (),
    s_unit: str = "rad/ms",
    method: Method = "vf",
    target: Target = "response",
    max_iterations: int = 50,
    refine: bool = True,
) -> OrderScan:
    """Fit every combination of total pole and zero numbers and tabulate the residual.

    ``zeros`` defaults to ``0 .. max(poles)``; combinations with more zeros than poles, or that
    fail to fit, are NaN in the table (the reason is in :attr:`OrderScan.messages`).
    ``refine`` as for :func:`fit_model` (``False`` scans the linear fits, several times
    faster).
    """
    p_list = tuple(int(p) for p in poles)
    if not p_list:
        raise StickslipError("poles must list at least one number of poles")
    z_list = tuple(int(z) for z in zeros) if zeros is not None else tuple(range(max(p_list) + 1))
    if min(p_list) < 1 or (z_list and min(z_list) < 0):
        raise StickslipError("an order scan needs at least 1 pole and at least 0 zeros")
    res = np.full((len(p_list), len(z_list)), np.nan)
    messages: dict[tuple[int, int], str] = {}
    # Check the data once so that bad data fail loudly instead of filling the table with NaN.
    f = _prepare(frequency_hz, response, weight, band_hz)[0]
    # a fit of p poles and z zeros has p + z + 1 unknowns, so the data bound the orders
    top = min(MAX_ORDER, (f.size - 1) // 2)
    if max(p_list) > top:
        raise StickslipError(
            f"an order scan up to {max(p_list)} poles needs more than the {f.size} points in the "
            f"band (a fit of p poles and p zeros has 2p + 1 unknowns; at most {MAX_ORDER} "
            f"poles); scan up to {top} poles"
        )
    n_fits = sum(1 for p in p_list for z in z_list if z <= p)
    if n_fits > MAX_SCAN_FITS:
        raise StickslipError(
            f"this order scan is {n_fits} fits, more than {MAX_SCAN_FITS}; scan fewer orders "
            "(e.g. --order-scan 2:12)"
        )
    for i, p in enumerate(p_list):
        for j, z in enumerate(z_list):
            if z > p:
                messages[(p, z)] = "more zeros than poles"
                continue
            try:
                r = fit_model(
                    frequency_hz,
                    response,
                    n_poles=p,
                    n_zeros=z,
                    weight=weight,
                    band_hz=band_hz,
                    fixed_zeros=fixed_zeros,
                    fixed_poles=fixed_poles,
                    s_unit=s_unit,
                    method=method,
                    target=target,
                    max_iterations=max_iterations,
                    refine=refine,
                )
            except StickslipError as exc:
                messages[(p, z)] = str(exc)
                continue
            res[i, j] = r.residual
    res.setflags(write=False)
    return OrderScan(p_list, z_list, res, messages)


def fit_errors(
    model: ActuatorModel,
    frequency_hz: ArrayLike,
    response: ArrayLike,
    band_hz: tuple[float, float] | None = None,
) -> dict[str, float]:
    """Magnitude and phase error of ``model`` against a measured response over a band.

    Returns ``magnitude_db_max``/``magnitude_db_rms`` (``20 log10 |G/H|``), ``phase_deg_max``/
    ``phase_deg_rms`` (``arg(G/H)`` in degrees, wrapped to (-180, 180]), ``relative_max``/
    ``relative_rms`` (``|G/H - 1|``), the frequencies of the largest errors and the band.
    """
    f, h, _, band, _ = _prepare(frequency_hz, response, None, band_hz)
    if f.size == 0:
        raise StickslipError("no measured points in the band; widen band_hz")
    ratio = model.frequency_response(f) / h
    mag = 20 * np.log10(np.abs(ratio))
    ph = np.degrees(np.angle(ratio))
    rel = np.abs(ratio - 1.0)
    return {
        "magnitude_db_max": float(np.max(np.abs(mag))),
        "magnitude_db_rms": float(np.sqrt(np.mean(mag**2))),
        "magnitude_db_max_at_hz": float(f[np.argmax(np.abs(mag))]),
        "phase_deg_max": float(np.max(np.abs(ph))),
        "phase_deg_rms": float(np.sqrt(np.mean(ph**2))),
        "phase_deg_max_at_hz": float(f[np.argmax(np.abs(ph))]),
        "relative_max": float(np.max(rel)),
        "relative_rms": float(np.sqrt(np.mean(rel**2))),
        "band_low_hz": band[0],
        "band_high_hz": band[1],
        "n_points": float(f.size),
    }


def bode_figure(
    path: str | os.PathLike[str],
    frequency_hz: ArrayLike,
    response: ArrayLike,
    models: dict[str, ActuatorModel],
    *,
    band_hz: tuple[float, float] | None = None,
    title: str = "",
    force: bool = False,
) -> None:
    """Write a PNG Bode plot of the measured response (dots) and the models (lines), like the
    paper's Fig. 3. ``band_hz`` shades the fitted band. Written atomically; an existing file is
    only replaced with ``force``. Needs matplotlib (``pip install 'stickslip[plot]'``)."""
    from .._optional import require_matplotlib

    require_matplotlib("bode_figure")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    f, h, _, _, _ = _prepare(frequency_hz, response, None, None)
    fig = Figure(figsize=(7.0, 6.0))
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.semilogx(f, 20 * np.log10(np.abs(h)), ".", ms=2.5, color="0.4", label="measured")
    ax2.semilogx(f, np.degrees(np.unwrap(np.angle(h))), ".", ms=2.5, color="0.4")
    styles = ["--", "-", "-.", ":"]
    fine = np.geomspace(f.min(), f.max(), 1200)
    for k, (label, m) in enumerate(models.items()):
        g = m.frequency_response(fine)
        style: Any = styles[k % len(styles)]
        ax1.semilogx(fine, 20 * np.log10(np.abs(g)), style, lw=1.4, label=label)
        ax2.semilogx(fine, np.degrees(np.unwrap(np.angle(g))), style, lw=1.4)
    if band_hz is not None:
        for ax in (ax1, ax2):
            ax.axvspan(band_hz[0], band_hz[1], color="tab:green", alpha=0.06, lw=0)
    unit = next(iter(models.values())).unit if models else ""
    ax1.set_ylabel(f"magnitude (dB re 1 {unit})" if unit else "magnitude (dB)")
    ax2.set_ylabel("phase (deg)")
    ax2.set_xlabel("frequency (Hz)")
    ax1.legend(loc="best", fontsize=8)
    for ax in (ax1, ax2):
        ax.grid(True, which="both", alpha=0.3)
    if title:
        ax1.set_title(title)
    fixed_layout(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    atomic_write_bytes(path, buf.getvalue(), force=force)
