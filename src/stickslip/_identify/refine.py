"""Weighted nonlinear least-squares refinement of a rational fit (after vector fitting / SK).

The linearized iterations of :mod:`stickslip._identify.fit` (vector fitting, Sanathanan-Koerner)
minimize a *weighted linear* error; with noisy data they are biased and can leave spurious
roots (a pole and a zero cancelling below the band, a zero far above it). This module minimizes
the true weighted relative error ``w (G(x)/H - 1)`` over all free zeros, poles and the gain with
:func:`scipy.optimize.least_squares` (Levenberg-Marquardt, analytic Jacobian).

Parametrization
---------------
Everything is in the scaled variable ``x = s / w0`` of the fit (the band's top at ``|x| = 1``).
A conjugate pair is a real second-order section ``x^2 + c1 x + c0`` and a real root a
first-order section ``x + c``, so the model stays real: a pair stays a pair (or splits into two
real roots, where a heavily damped pair turns overdamped) and a real root stays real. Stable
sections (all poles, and the zeros of a minimum-phase fit) are written ``c1 = exp(a),
c0 = exp(b), c = exp(e)``: every stable section and only those, and well scaled for lightly
damped pairs (``a = ln 2 zeta w``, ``b = 2 ln w``). Free zeros use the coefficients
themselves, so they can cross into the right half plane. The gain is ``sign * exp(k)``.

Starts and selection
--------------------
The linear fit itself; and pole sets ranked by the residual of their best numerator (a
linear least-squares problem, so cheap): the linear fit's lightly damped pairs inside the band
(not those a zero pair cancels) with its own real poles, or with every combination of real
poles on a log grid. Each start gets a few Levenberg-Marquardt evaluations; the best is
continued to convergence. Then pole-zero pairs far below the band are removed (they only set
the DC gain, which the data do not determine) and right-half-plane zeros far above it
reflected, each only when the residual stays within what the lost parameters explain.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

from .._errors import StickslipError

__all__ = ["Layout", "Refined", "RefinedFit", "pack", "refine", "refine_fit", "unpack"]

#: Smallest coefficient c1 (= -2 Re of a pair) of a stable second-order section, in x.
C1_FLOOR = 1e-12
#: Smallest |root| of a stable section, relative to the band's lowest frequency.
FLOOR = 1e-2


@dataclass(frozen=True)
class Layout:
    """How a parameter vector maps onto sections (see the module docstring)."""

    pole_quads: int
    pole_lins: int
    zero_quads: int
    zero_lins: int
    zeros_stable: bool
    sign: float
    floor: float = 0.0

    @property
    def size(self) -> int:
        return 2 * (self.pole_quads + self.zero_quads) + self.pole_lins + self.zero_lins + 1


@dataclass(frozen=True)
class Refined:
    """A refined fit in x: poles, zeros, leading factor, weighted RMS residual, evaluations."""

    poles: NDArray[np.complex128]
    zeros: NDArray[np.complex128]
    lead: float
    residual: float
    evaluations: int


def _sections(
    roots: NDArray[np.complex128],
) -> tuple[list[tuple[float, float]], list[float]]:
    """Second-order ``(c1, c0)`` sections for the conjugate pairs of ``roots`` and first-order
    ``c`` sections for its real roots."""
    quads = [(-2.0 * float(r.real), float(abs(r) ** 2)) for r in roots if r.imag > 0]
    lins = [-float(r.real) for r in roots if r.imag == 0]
    return quads, lins


def _quad_roots(c1: float, c0: float) -> list[complex]:
    disc = c1 * c1 - 4.0 * c0
    if disc < 0:
        re, im = -0.5 * c1, 0.5 * math.sqrt(-disc)
        return [complex(re, im), complex(re, -im)]
    q = -0.5 * (c1 + math.copysign(math.sqrt(disc), c1))
    if q == 0.0:
        return [0j, 0j]
    return [complex(q), complex(c0 / q)]


def _exp(v: float) -> float:
    return math.exp(min(max(float(v), -700.0), 700.0))


def _log(v: float) -> float:
    return math.log(max(v, 1e-300))


def pack(
    poles: NDArray[np.complex128],
    zeros: NDArray[np.complex128],
    lead: float,
    *,
    zeros_stable: bool,
    floor: float = 0.0,
) -> tuple[NDArray[np.float64], Layout]:
    """Parameters and layout of ``lead * prod(x - z) / prod(x - p)``.

    Poles must be stable; with ``zeros_stable`` right-half-plane zeros are reflected first.
    ``floor``: the smallest magnitude a stable section's root can take (``c = floor +
    exp(e)``, ``c0 = floor^2 + exp(b)``, ``c1 = C1_FLOOR + exp(a)``), so that no root reaches
    the origin or the imaginary axis.
    """
    if zeros_stable:
        zeros = np.where(zeros.real > 0, -np.conj(zeros), zeros)
        zeros = np.where(zeros.real == 0, zeros - 1e-9 * np.maximum(np.abs(zeros), 1e-9), zeros)
    pq, pl = _sections(np.asarray(poles, dtype=complex))
    zq, zl = _sections(np.asarray(zeros, dtype=complex))
    f0, f1 = floor * floor, C1_FLOOR

    def quad(c1: float, c0: float) -> list[float]:
        return [_log(c1 - f1), _log(c0 - f0)]

    theta: list[float] = []
    for c1, c0 in pq:
        theta += quad(c1, c0)
    theta += [_log(c - floor) for c in pl]
    for c1, c0 in zq:
        theta += quad(c1, c0) if zeros_stable else [c1, c0]
    theta += [_log(c - floor) for c in zl] if zeros_stable else list(zl)
    theta.append(_log(abs(lead)))
    layout = Layout(
        len(pq), len(pl), len(zq), len(zl), zeros_stable, math.copysign(1.0, lead), floor
    )
    return np.array(theta), layout


def unpack(
    theta: NDArray[np.float64], layout: Layout
) -> tuple[NDArray[np.complex128], NDArray[np.complex128], float]:
    """(poles, zeros, lead) of a parameter vector."""
    i = 0
    poles: list[complex] = []
    zeros: list[complex] = []
    fl, f0 = layout.floor, layout.floor**2
    for _ in range(layout.pole_quads):
        poles += _quad_roots(C1_FLOOR + _exp(theta[i]), f0 + _exp(theta[i + 1]))
        i += 2
    for _ in range(layout.pole_lins):
        poles.append(complex(-(fl + _exp(theta[i]))))
        i += 1
    for _ in range(layout.zero_quads):
        if layout.zeros_stable:
            zeros += _quad_roots(C1_FLOOR + _exp(theta[i]), f0 + _exp(theta[i + 1]))
        else:
            zeros += _quad_roots(float(theta[i]), float(theta[i + 1]))
        i += 2
    for _ in range(layout.zero_lins):
        c = fl + _exp(theta[i]) if layout.zeros_stable else float(theta[i])
        zeros.append(complex(-c))
        i += 1
    lead = layout.sign * _exp(theta[i])
    return np.array(poles, dtype=complex), np.array(zeros, dtype=complex), lead


def _response(
    theta: NDArray[np.float64], layout: Layout, x: NDArray[Any], jacobian: bool
) -> tuple[NDArray[np.complex128], NDArray[np.complex128] | None]:
    """``G(x)`` and, with ``jacobian``, ``d ln G / d theta`` (one column per parameter)."""
    dlog = np.empty((x.size, layout.size), dtype=complex) if jacobian else None
    num = np.ones(x.size, dtype=complex)
    den = np.ones(x.size, dtype=complex)
    x2 = x * x
    fl, f0 = layout.floor, layout.floor**2
    i = 0
    for _ in range(layout.pole_quads):
        e1, e0 = _exp(theta[i]), _exp(theta[i + 1])
        q = x2 + (C1_FLOOR + e1) * x + (f0 + e0)
        den *= q
        if dlog is not None:
            iq = -1.0 / q
            dlog[:, i] = e1 * x * iq
            dlog[:, i + 1] = e0 * iq
        i += 2
    for _ in range(layout.pole_lins):
        e = _exp(theta[i])
        q = x + (fl + e)
        den *= q
        if dlog is not None:
            dlog[:, i] = -e / q
        i += 1
    stable = layout.zeros_stable
    for _ in range(layout.zero_quads):
        if stable:
            e1, e0 = _exp(theta[i]), _exp(theta[i + 1])
            q = x2 + (C1_FLOOR + e1) * x + (f0 + e0)
        else:
            q = x2 + float(theta[i]) * x + float(theta[i + 1])
        num *= q
        if dlog is not None:
            iq = 1.0 / q
            dlog[:, i] = (e1 * x * iq) if stable else x * iq
            dlog[:, i + 1] = (e0 * iq) if stable else iq
        i += 2
    for _ in range(layout.zero_lins):
        if stable:
            e = _exp(theta[i])
            q = x + (fl + e)
        else:
            q = x + float(theta[i])
        num *= q
        if dlog is not None:
            dlog[:, i] = (e / q) if stable else 1.0 / q
        i += 1
    if dlog is not None:
        dlog[:, i] = 1.0
    g = np.asarray((layout.sign * _exp(theta[i])) * num / den, dtype=complex)
    return g, dlog


def refine(
    theta0: NDArray[np.float64],
    layout: Layout,
    nu: NDArray[np.float64],
    h: NDArray[np.complex128],
    w: NDArray[np.float64],
    *,
    magnitude: bool = False,
    max_evaluations: int = 200,
) -> Refined:
    """Minimize ``sum w^2 |G/H - 1|^2`` (or ``sum w^2 (|G|/|H| - 1)^2`` with ``magnitude``)."""
    x = 1j * nu
    hinv = 1.0 / h
    ww = w / math.sqrt(float(np.sum(w * w)))

    def fun(theta: NDArray[np.float64]) -> NDArray[np.float64]:
        with np.errstate(all="ignore"):
            g, _ = _response(theta, layout, x, False)
            ratio = g * hinv
            if magnitude:
                r = ww * (np.abs(ratio) - 1.0)
            else:
                e = ww * (ratio - 1.0)
                r = np.concatenate([e.real, e.imag])
        return np.where(np.isfinite(r), r, 1e3)

    def jac(theta: NDArray[np.float64]) -> NDArray[np.float64]:
        with np.errstate(all="ignore"):
            g, dlog = _response(theta, layout, x, True)
            assert dlog is not None
            ratio = g * hinv
            if magnitude:
                j = (ww * np.abs(ratio))[:, None] * dlog.real
            else:
                jc = (ww * ratio)[:, None] * dlog
                j = np.concatenate([jc.real, jc.imag], axis=0)
        return np.where(np.isfinite(j), j, 0.0)

    with np.errstate(all="ignore"):
        sol = scipy.optimize.least_squares(
            fun, theta0, jac=jac, method="lm", x_scale="jac", max_nfev=max_evaluations
        )
    theta = sol.x
    poles, zeros, lead = unpack(theta, layout)
    res = float(np.sqrt(np.sum(fun(theta) ** 2)))
    return Refined(poles, zeros, lead, res, int(sol.nfev))


# ---------------------------------------------------------------------------- the driver
#: Screening evaluations per start, and the evaluations allowed to the best one afterwards.
SCREEN_EVALUATIONS = 40
FINAL_EVALUATIONS = 300
#: A root is a candidate for removal when it lies this far above the band's top (|x| > ...),
#: or this far below its lowest frequency, or within this relative distance of a root of the
#: other kind (a pole-zero pair that nearly cancels).
FAR_ABOVE = 20.0
FAR_BELOW = 1.0 / 20.0
#: Roots beyond this |x| were driven off to infinity by the fit: they are taken out.
UNBOUNDED = 1e4
NEAR_PAIR = 0.1
DOUBLET_EFFECT = 0.1
#: Most pole sets of the real-pole grid ranked, and how many of the best are refined.
MAX_GRID_SETS = 120
RANKED_STARTS = 3


@dataclass(frozen=True)
class RefinedFit:
    """What :func:`refine_fit` returns (roots in x).

    ``removed_*``: pole-zero pairs below the band that were taken out; ``reflected_zeros``:
    right-half-plane zeros far above the band reflected into the left half plane (as they
    were); ``unbounded_*``: roots the fit drove off to infinity, taken out; ``doublets``:
    (pole, zero) pairs that nearly cancel; ``far_above``: roots far above the band;
    ``below_band``: poles still far below it; ``other_*``: the fit of the other kind
    (unconstrained for a minimum-phase fit, minimum-phase for a fit with right-half-plane
    zeros), to compare with.
    """

    poles: NDArray[np.complex128]
    zeros: NDArray[np.complex128]
    lead: float
    residual: float
    evaluations: int
    starts: int
    removed_poles: tuple[complex, ...]
    removed_zeros: tuple[complex, ...]
    reflected_zeros: tuple[complex, ...]
    unbounded_poles: tuple[complex, ...]
    unbounded_zeros: tuple[complex, ...]
    doublets: tuple[tuple[complex, complex], ...]
    far_above: tuple[complex, ...]
    below_band: tuple[complex, ...]
    other_residual: float | None
    other_zeros: NDArray[np.complex128] | None


def _is_doublet(
    q: complex, others: NDArray[np.complex128], x: NDArray[Any], w: NDArray[np.float64]
) -> bool:
    """True when a root of the other kind nearly cancels the root ``q``: it lies within
    NEAR_PAIR of it, and the pair changes the response over the band by less than
    DOUBLET_EFFECT (a resonance next to an antiresonance, like the paper's 454/466 Hz, changes
    it many times over)."""
    for o in others:
        if (o.imag == 0) != (q.imag == 0) or o.imag < 0 or abs(o - q) >= NEAR_PAIR * abs(q):
            continue
        gq = [q, q.conjugate()] if q.imag > 0 else [q]
        go = [o, o.conjugate()] if o.imag > 0 else [o]
        if _factor_effect(x, w, gq, go)[0] < DOUBLET_EFFECT:
            return True
    return False


def _candidate_poles(
    nu: NDArray[np.float64],
    w: NDArray[np.float64],
    n: int,
    poles: NDArray[np.complex128],
    zeros: NDArray[np.complex128],
) -> list[NDArray[np.complex128]]:
    """Pole sets to rank as starts: the lightly damped pairs of the linear fit inside the band
    (not those a zero pair cancels) and, for the remaining poles, its own real poles inside
    the band or every combination of real poles on a log grid from the band's bottom to
    above its top."""
    lo = float(nu.min())
    x = 1j * nu
    pairs = sorted(
        (
            q
            for q in poles
            if q.imag > 0
            and lo / 2 < abs(q) < 2.0
            and -q.real / abs(q) < 0.5
            and not _is_doublet(q, zeros, x, w)
        ),
        key=lambda q: -q.real / abs(q),
    )[: n // 2]
    base = [*pairs, *(np.conj(q) for q in pairs)]
    k = n - len(base)
    if k == 0:
        return [np.array(base, dtype=complex)]
    out = []
    own = [
        q.real
        for q in poles
        if q.imag == 0 and lo / 2 < abs(q) < 5.0 and not _is_doublet(q, zeros, x, w)
    ][:k]
    if own:
        fill = list(np.geomspace(1.2, 4.0, k - len(own))) if k > len(own) else []
        out.append(np.array(base + own + [-c for c in fill], dtype=complex))
    size = 8
    while size > 2 and math.comb(size + k - 1, k) > MAX_GRID_SETS:
        size -= 1
    grid = np.geomspace(max(2.0 * lo, 1e-3), 4.0, size)
    for combo in itertools.combinations_with_replacement(grid, k):
        out.append(np.array(base + [-c for c in combo], dtype=complex))
    return out


def _numerator_residual(
    nu: NDArray[np.float64],
    h: NDArray[np.complex128],
    w: NDArray[np.float64],
    poles: NDArray[np.complex128],
    m: int,
) -> float:
    """Weighted RMS relative residual of the best numerator for fixed ``poles`` (the linear
    least-squares problem of the numerator, so cheap enough to rank many pole sets)."""
    from .fit import _basis, _lstsq, _prod, _stack  # fit imports this module: import here

    d = _prod(1j * nu, poles)
    d = d / float(np.sqrt(np.mean(np.abs(d) ** 2)))
    v = w / np.abs(h)
    a = _stack(_basis(nu, m) / d[:, None] * v[:, None])
    b = _stack(h * v)
    sol, _ = _lstsq(a, b)
    r = a @ sol - b
    return float(np.sqrt(np.sum(r * r) / np.sum(w * w)))


def _same(a: NDArray[np.complex128], b: NDArray[np.complex128]) -> bool:
    if a.size != b.size:
        return False
    return bool(np.allclose(np.sort_complex(a), np.sort_complex(b), rtol=1e-9, atol=0))


def _factor_effect(
    x: NDArray[Any],
    w: NDArray[np.float64],
    poles: list[complex],
    zeros: list[complex],
) -> tuple[float, float]:
    """How much the factor ``prod(x - z) / prod(x - p)`` changes the shape of the response over
    the band, max |r / mean(r) - 1|, and the real part of its weighted mean ``mean(r)`` (what
    the gain absorbs when the factor is taken out)."""
    r = np.ones(x.size, dtype=complex)
    for q in zeros:
        r = r * (x - q)
    for q in poles:
        r = r / (x - q)
    mean = complex(np.sum(w * r) / np.sum(w))
    return float(np.max(np.abs(r / mean - 1.0))), float(mean.real)


def refine_fit(
    nu: NDArray[np.float64],
    h: NDArray[np.complex128],
    w: NDArray[np.float64],
    poles: NDArray[np.complex128],
    zeros: NDArray[np.complex128],
    lead: float,
    *,
    magnitude: bool,
    minimum_phase: bool,
) -> RefinedFit:
    """Refine a VF/SK fit (roots in x) from several starts, keep the best by residual, remove
    roots the data do not determine, and compare with the unconstrained fit when the zeros
    were constrained (or were found in the right half plane)."""
    from .fit import _numerator  # fit imports this module: import here

    n, m = poles.size, zeros.size
    v = w / np.abs(h)
    stable = minimum_phase or magnitude
    # -- starts: the linear fit itself, and the best-ranked pole sets with their numerator
    starts: list[tuple[NDArray[np.complex128], NDArray[np.complex128], float]] = [
        (poles, zeros, lead)
    ]
    ranked: list[tuple[float, NDArray[np.complex128]]] = []
    for cand in _candidate_poles(nu, w, n, poles, zeros):
        if _same(cand, poles):
            continue
        try:
            with np.errstate(all="ignore"):
                res = _numerator_residual(nu, h, w, cand, m)
        except (np.linalg.LinAlgError, ValueError):
            continue
        if math.isfinite(res):
            ranked.append((res, cand))
    ranked.sort(key=lambda t: t[0])
    for _, cand in ranked[:RANKED_STARTS]:
        try:
            with np.errstate(all="ignore"):
                z, ld, _ = _numerator(nu, h, v, cand, m)
        except StickslipError:  # the numerator has a lower degree: skip this start
            continue
        if np.all(np.isfinite(z)) and math.isfinite(ld) and ld != 0:
            starts.append((cand, z, ld))
    best, total = _best_of(starts, nu, h, w, magnitude=magnitude, stable=stable)
    # -- roots the data do not determine
    best, removed_p, removed_z, evals = _remove_below_band_pairs(best, nu, h, w, magnitude, stable)
    total += evals
    best, reflected, evals = _reflect_far_zeros(best, nu, h, w, magnitude)
    total += evals
    best, unbounded_p, unbounded_z = _remove_unbounded(best, nu, h, w, magnitude)
    # -- minimum phase or not: the other kind of fit, to compare
    other: Refined | None = None
    if not magnitude and best.zeros.size:
        if minimum_phase:  # free from the constrained optimum: zeros may cross the axis
            other = _continue(best, nu, h, w, magnitude=False, stable=False)
            total += other.evaluations
        elif np.any(best.zeros.real > 0):
            other, evals = _best_of(starts, nu, h, w, magnitude=False, stable=True)
            total += evals
    # roots the fit pushed onto the origin: kept at a millionth of the band's bottom (the
    # response in the band is the same to 1e-6, and a model needs finite, non-zero roots)
    tiny = 1e-6 * float(nu.min())
    poles_c, zeros_c = _clamp_small(best.poles, tiny), _clamp_small(best.zeros, tiny)
    return RefinedFit(
        poles=poles_c,
        zeros=zeros_c,
        lead=best.lead,
        residual=best.residual,
        evaluations=total,
        starts=len(starts),
        removed_poles=removed_p,
        removed_zeros=removed_z,
        reflected_zeros=reflected,
        unbounded_poles=unbounded_p,
        unbounded_zeros=unbounded_z,
        doublets=_doublets(best, nu, w),
        far_above=tuple(
            complex(r) for r in (*best.poles, *best.zeros) if r.imag >= 0 and abs(r) > FAR_ABOVE
        ),
        below_band=tuple(
            complex(q) for q in best.poles if q.imag >= 0 and abs(q) < FAR_BELOW * float(nu.min())
        ),
        other_residual=None if other is None else other.residual,
        other_zeros=None if other is None else other.zeros,
    )


def _best_of(
    starts: list[tuple[NDArray[np.complex128], NDArray[np.complex128], float]],
    nu: NDArray[np.float64],
    h: NDArray[np.complex128],
    w: NDArray[np.float64],
    *,
    magnitude: bool,
    stable: bool,
) -> tuple[Refined, int]:
    """Screen every start with a few evaluations, then continue the best to convergence."""
    total = 0
    screened: list[Refined] = []
    for p0, z0, l0 in starts:
        theta, layout = pack(p0, z0, l0, zeros_stable=stable, floor=FLOOR * float(nu.min()))
        r = refine(theta, layout, nu, h, w, magnitude=magnitude, max_evaluations=SCREEN_EVALUATIONS)
        total += r.evaluations
        screened.append(r)
    best = min(screened, key=lambda r: r.residual)
    final = _continue(best, nu, h, w, magnitude=magnitude, stable=stable)
    total += final.evaluations
    return (final if final.residual <= best.residual else best), total


def _continue(
    r: Refined,
    nu: NDArray[np.float64],
    h: NDArray[np.complex128],
    w: NDArray[np.float64],
    *,
    magnitude: bool,
    stable: bool,
    max_evaluations: int = FINAL_EVALUATIONS,
) -> Refined:
    theta, layout = pack(
        r.poles, r.zeros, r.lead, zeros_stable=stable, floor=FLOOR * float(nu.min())
    )
    return refine(theta, layout, nu, h, w, magnitude=magnitude, max_evaluations=max_evaluations)


def _allowed(residual: float, lost: int, n_residuals: int) -> float:
    """Largest residual accepted after giving up ``lost`` parameters: the weighted cost may
    grow by about what ``lost`` parameters fit of pure noise, 4 lost / n (twice the mean)."""
    return math.sqrt(residual**2 * (1.0 + 4.0 * lost / n_residuals)) + 1e-15


def _remove_below_band_pairs(
    best: Refined,
    nu: NDArray[np.float64],
    h: NDArray[np.complex128],
    w: NDArray[np.float64],
    magnitude: bool,
    stable: bool,
) -> tuple[Refined, tuple[complex, ...], tuple[complex, ...], int]:
    """Remove pole-zero pairs below the band that lie far below it or nearly cancel: they only
    set the DC gain, which the data do not determine. A removal stands when the refitted residual
    rises by no more than the lost parameters explain."""
    lo = float(nu.min())
    n_res = (1 if magnitude else 2) * nu.size
    removed_p: list[complex] = []
    removed_z: list[complex] = []
    evals = 0
    while True:
        p, z = best.poles, best.zeros
        low_p = [i for i, q in enumerate(p) if q.imag >= 0 and abs(q) < lo]
        low_z = [j for j, q in enumerate(z) if q.imag >= 0 and abs(q) < lo]
        pairs = [
            (i, j)
            for i in low_p
            for j in low_z
            if (p[i].imag == 0) == (z[j].imag == 0)
            and (
                max(abs(p[i]), abs(z[j])) < FAR_BELOW * lo
                or abs(p[i] - z[j]) < NEAR_PAIR * abs(p[i])
            )
        ]
        if not pairs:
            break
        i, j = pairs[0]
        gp, gz = _group(p, i), _group(z, j)
        if p.size - len(gp) < 1:
            break
        _, mean = _factor_effect(1j * nu, w, gp, gz)
        trial = Refined(_drop(p, i), _drop(z, j), best.lead * mean, best.residual, 0)
        r = _continue(trial, nu, h, w, magnitude=magnitude, stable=stable, max_evaluations=60)
        evals += r.evaluations
        if not r.residual <= _allowed(best.residual, 2 * len(gp), n_res):
            break
        removed_p.extend(gp)
        removed_z.extend(gz)
        best = r
    return best, tuple(removed_p), tuple(removed_z), evals


def _reflect_far_zeros(
    best: Refined,
    nu: NDArray[np.float64],
    h: NDArray[np.complex128],
    w: NDArray[np.float64],
    magnitude: bool,
) -> tuple[Refined, tuple[complex, ...], int]:
    """Reflect right-half-plane zeros far above the band into the left half plane when that
    leaves the residual within what one parameter each explains: their phase in the band is
    below the noise, and a minimum-phase model inverts exactly. When every other zero is in
    the left half plane the reflected fit is refined as a minimum-phase fit first."""
    z = best.zeros
    far = (z.real > 0) & (np.abs(z) > FAR_ABOVE)
    if not np.any(far):
        return best, (), 0
    zr = np.where(far, -np.conj(z), z)
    # far above the band (x - z) ~ -z and (x + z) ~ z: a real zero flips the sign, a pair not
    lead = best.lead * (-1.0) ** int(np.sum(far & (z.imag == 0)))
    trial = Refined(best.poles, zr, lead, _residual(best.poles, zr, lead, nu, h, w, magnitude), 0)
    evals = 0
    if np.all(zr.real < 0):
        r = _continue(trial, nu, h, w, magnitude=magnitude, stable=True, max_evaluations=60)
        evals = r.evaluations
        if r.residual < trial.residual:
            trial = r
    n_res = (1 if magnitude else 2) * nu.size
    if trial.residual <= _allowed(best.residual, int(far.sum()), n_res):
        return trial, tuple(complex(q) for q in z[far] if q.imag >= 0), evals
    return best, (), evals


def _remove_unbounded(
    best: Refined,
    nu: NDArray[np.float64],
    h: NDArray[np.complex128],
    w: NDArray[np.float64],
    magnitude: bool,
) -> tuple[Refined, tuple[complex, ...], tuple[complex, ...]]:
    """Take out roots beyond UNBOUNDED (the fit drove them off to infinity: the data ask for
    another relative degree), correcting the gain; their effect on the band is below 1e-4."""
    far_p = np.abs(best.poles) > UNBOUNDED
    far_z = np.abs(best.zeros) > UNBOUNDED
    if (not np.any(far_p) and not np.any(far_z)) or np.all(far_p):
        return best, (), ()
    # (x - r) ~ -r in the band: a zero contributes -r to the gain, a pole 1 / (-r)
    factor = np.prod(-best.zeros[far_z]) / np.prod(-best.poles[far_p])
    lead = best.lead * float(np.real(factor))
    poles, zeros = best.poles[~far_p], best.zeros[~far_z]
    res = _residual(poles, zeros, lead, nu, h, w, magnitude)
    return (
        Refined(poles, zeros, lead, res, 0),
        tuple(complex(q) for q in best.poles[far_p] if q.imag >= 0),
        tuple(complex(q) for q in best.zeros[far_z] if q.imag >= 0),
    )


def _residual(
    poles: NDArray[np.complex128],
    zeros: NDArray[np.complex128],
    lead: float,
    nu: NDArray[np.float64],
    h: NDArray[np.complex128],
    w: NDArray[np.float64],
    magnitude: bool,
) -> float:
    x = 1j * nu
    g = lead * np.ones(x.size, dtype=complex)
    for q in zeros:
        g = g * (x - q)
    for q in poles:
        g = g / (x - q)
    e = np.abs(g / h) - 1.0 if magnitude else np.abs(g / h - 1.0)
    return float(np.sqrt(np.sum((w * e) ** 2) / np.sum(w * w)))


def _doublets(
    best: Refined, nu: NDArray[np.float64], w: NDArray[np.float64]
) -> tuple[tuple[complex, complex], ...]:
    """(pole, zero) pairs that nearly cancel and change the band by less than the residual."""
    out = []
    x = 1j * nu
    for i, q in enumerate(best.poles):
        if q.imag < 0:
            continue
        for j, zq in enumerate(best.zeros):
            if zq.imag < 0 or (q.imag == 0) != (zq.imag == 0):
                continue
            if abs(zq - q) >= NEAR_PAIR * abs(q):
                continue
            eff, _ = _factor_effect(x, w, _group(best.poles, i), _group(best.zeros, j))
            if eff < best.residual:
                out.append((complex(q), complex(zq)))
    return tuple(out)


def _clamp_small(roots: NDArray[np.complex128], tiny: float) -> NDArray[np.complex128]:
    mag = np.abs(roots)
    small = mag < tiny
    if not np.any(small):
        return roots
    scaled = np.where(mag > 0, roots / np.where(mag > 0, mag, 1.0) * tiny, -tiny)
    return np.asarray(np.where(small, scaled, roots), dtype=complex)


def _group(roots: NDArray[np.complex128], i: int) -> list[complex]:
    r = complex(roots[i])
    return [r, r.conjugate()] if r.imag > 0 else [r]


def _drop(roots: NDArray[np.complex128], i: int) -> NDArray[np.complex128]:
    """``roots`` without the root ``i`` (and its conjugate partner)."""
    keep = np.ones(roots.size, dtype=bool)
    keep[i] = False
    if roots[i].imag > 0:
        dist = np.abs(roots - np.conj(roots[i]))
        dist[i] = np.inf
        keep[int(np.argmin(dist))] = False
    return roots[keep]
