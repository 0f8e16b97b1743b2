"""The device's periodic steady state: the speed a measurement sees once the motor has settled.

A stick-slip body driven by a periodic tip motion settles onto a periodic orbit, but slowly: it
is accelerated by friction only (``|a| <= mu N / m_eff``, often below 1 m/s^2 for the paper's
disk), so reaching a few mm/s takes tens to hundreds of drive cycles — a disk that the DC-gain
drive turns backwards at 200 Hz is still speeding up after a second. A fixed number of cycles
from rest therefore under-reads the speed, the more so the higher the frequency.

The body's equations do not depend on its position (friction depends on the relative velocity
and, for LuGre, on the bristle state, which relaxes within a fraction of a cycle). So over a block
of whole drive periods the state that carries over is the body velocity ``v`` at the block start,
and the steady state is a fixed point of the block map ``P(v)`` = velocity at the end of the block
when it starts with ``v``. The root of ``g(v) = P(v) - v`` is bracketed by the tip velocities:
a body slower than every tip is pushed forward for the whole block (``g > 0``), one faster than
every tip is held back (``g < 0``) — exactly so for Coulomb friction; LuGre's elastic bristles
can carry the body slightly beyond, and the bracket is widened when its sign says so.
:func:`periodic_orbit` tightens that bracket with secant steps from rest and finishes with
Brent's method (:func:`scipy.optimize.brentq`), then simulates one warm-up block and the measured
blocks from the fixed point. It also measures the slope of the map there: a map can have several
fixed points (LuGre with a strong Stribeck drop) or flat stretches (a first-order stick decision
with differing tips), and an orbit that does not attract, or a record that does not repeat, is
reported as not settled rather than trusted.

Blocks are whole numbers of samples: :func:`block_cycles` picks the fewest whole cycles (at least
``min_cycles``) that span a whole number of samples. When no block of up to ``max_cycles`` does
(a frequency like 123.4567 Hz), the one closest to whole is used; its end is then up to half a
sample off the period, which moves the fixed point by at most the body's friction-limited
acceleration times half a sample (about 1e-5 of the tip velocity for the paper's disk).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import brentq

from .._budget import check_size
from .._device.bodies import LinearSlider, RotaryDisk
from .._device.friction import Coulomb, FrictionModel
from .._device.result import DeviceResult
from .._device.simulate import simulate_device
from .._errors import StickslipError
from .._summary import summary_repr

__all__ = ["PeriodicOrbit", "block_cycles", "periodic_orbit"]

#: Fixed-point tolerance on the contact velocity, relative to the largest tip speed.
ORBIT_RTOL = 1e-7
#: Secant steps tried to tighten the bracket before Brent's method takes over.
_SECANT_STEPS = 4
_MAX_EVALUATIONS = 80
#: An orbit counts as attracting when dP/dv <= 1 - this (neutral maps are flagged).
_MIN_CONTRACTION = 1e-3
#: Drift over the measured cycles allowed for a settled orbit, relative to the largest tip speed.
_DRIFT_RTOL = 2e-4


@dataclass(frozen=True)
class PeriodicOrbit:
    """The body on its periodic orbit, and how it was found.

    ``record`` starts at the orbit: one warm-up block, then the measured blocks
    (``measured_cycles`` cycles at its end). Velocities are in the body's unit (rad/s for a disk,
    m/s for a slider); ``drift`` is the change of the body velocity over the measured cycles
    (0 on an exact orbit), ``residual`` the fixed-point residual ``|P(v) - v|`` of one block, and
    ``map_slope`` the slope ``dP/dv`` of the block map there (the larger of the secants over a
    small step to either side): the orbit attracts when it lies in (-1, 1), not too close to 1.

    ``converged``: the residual is within tolerance. ``settled``: converged, attracting, and the
    measured record repeats (``|drift|`` small); False flags an orbit the motor may not sit on
    (an unstable or neutral fixed point, several orbits, a tip motion that is not periodic).
    """

    record: DeviceResult
    initial_velocity: float
    speed: float
    measured_cycles: int
    block_cycles: int
    block_samples: int
    evaluations: int
    residual: float
    drift: float
    converged: bool
    map_slope: float
    settled: bool

    def __repr__(self) -> str:
        return summary_repr(self)


def block_cycles(
    frequency_hz: float, sample_rate_hz: float, *, min_cycles: int = 4, max_cycles: int = 64
) -> tuple[int, int]:
    """The block of whole drive cycles used for the steady state: ``(cycles, samples)``.

    The fewest cycles (a multiple of the shortest whole-sample block, at least ``min_cycles``)
    whose length is a whole number of samples; if no block of up to ``max_cycles`` cycles is,
    the one of at least ``min_cycles`` that comes closest.
    """
    if not (math.isfinite(frequency_hz) and frequency_hz > 0):
        raise StickslipError(f"frequency must be a positive number of Hz, got {frequency_hz!r}")
    if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 2 * frequency_hz):
        raise StickslipError(
            f"sample rate {sample_rate_hz!r} Hz cannot resolve a {frequency_hz:g} Hz drive; "
            "raise the sample rate"
        )
    per = sample_rate_hz / frequency_hz  # samples per cycle
    check_size(
        per * max(1, min_cycles),
        8.0 * 8,
        what=f"a drive at {frequency_hz:g} Hz needs",
        fix="raise the driving frequency or lower the sample rate",
    )
    for c0 in range(1, max_cycles + 1):
        x = c0 * per
        if abs(x - round(x)) <= 1e-9 * x:
            c = c0 * math.ceil(min_cycles / c0)
            return c, round(c * per)
    c = min(
        range(min_cycles, max(min_cycles, max_cycles) + 1),
        key=lambda k: abs(k * per - round(k * per)),
    )
    return c, round(c * per)


def periodic_orbit(
    body: RotaryDisk | LinearSlider,
    tip_position_m: ArrayLike,
    tip_velocity_m_per_s: ArrayLike,
    sample_rate_hz: float,
    *,
    period_s: float,
    block_samples: int,
    measured_blocks: int = 1,
    friction: FrictionModel = Coulomb(),  # noqa: B008 (frozen, immutable default)
    rtol: float = ORBIT_RTOL,
    normal_force_n: ArrayLike | None = None,
    **simulate_options: Any,
) -> PeriodicOrbit:
    """Find the body's periodic orbit under a periodic tip motion and simulate it.

    Parameters
    ----------
    body
        the device body.
    tip_position_m, tip_velocity_m_per_s
        the tip motion on its own periodic steady state,
        as for :func:`~stickslip._device.simulate_device`, with at least
        ``(1 + measured_blocks) * block_samples + 1`` samples.
    sample_rate_hz
        tip sample rate (Hz).
    period_s
        drive period (s).
    block_samples
        samples per block of whole cycles (from :func:`block_cycles`).
    measured_blocks
        blocks averaged after the warm-up block.
    friction
        the contact law.
    rtol
        fixed-point tolerance on the contact velocity, relative to the largest tip speed.
    normal_force_n
        the normal force at each contact (N) at the tip samples, as for
        :func:`~stickslip._device.simulate_device`; None: the static load.
    simulate_options
        passed on to :func:`~stickslip._device.simulate_device` (``scheme``,
        ``substeps``).

    Returns
    -------
    PeriodicOrbit
        ``converged`` is False (and the best iterate is used) if the block map could not be
        brought below the tolerance.
    """
    p = np.asarray(tip_position_m, dtype=float)
    v = np.asarray(tip_velocity_m_per_s, dtype=float)
    n = block_samples
    if not (isinstance(n, int) and n >= 2):
        raise StickslipError(f"block_samples must be a whole number >= 2, got {n!r}")
    if not (isinstance(measured_blocks, int) and measured_blocks >= 1):
        raise StickslipError(
            f"measured_blocks must be a whole number >= 1, got {measured_blocks!r}"
        )
    need = (1 + measured_blocks) * n + 1
    if p.shape[-1] < need or v.shape != p.shape:
        raise StickslipError(
            f"the tip motion needs {need} samples of position and velocity for "
            f"{measured_blocks} measured block(s) of {n} samples, got {p.shape} and {v.shape}"
        )
    nf = None if normal_force_n is None else np.asarray(normal_force_n, dtype=float)
    if nf is not None and nf.shape != p.shape:
        raise StickslipError(
            f"normal_force_n has shape {nf.shape}, the tips {p.shape}; give it the tips' shape"
        )
    lever = body.lever_m
    block_p, block_v = p[..., : n + 1], v[..., : n + 1]
    block_n = None if nf is None else nf[..., : n + 1]
    lo, hi = float(np.min(block_v)), float(np.max(block_v))
    tol = max(rtol * max(abs(lo), abs(hi)), 1e-15)
    values: dict[float, float] = {}

    def g(x: float) -> float:  # contact velocities, m/s
        if x not in values:
            if len(values) >= _MAX_EVALUATIONS:
                raise _Exhausted
            r = simulate_device(
                body,
                block_p,
                block_v,
                sample_rate_hz,
                friction=friction,
                initial_velocity=x / lever,
                normal_force_n=block_n,
                **simulate_options,
            )
            values[x] = float(r.velocity[-1]) * lever - x
        return values[x]

    converged = True
    try:
        if hi - lo <= tol:
            x_star = 0.5 * (lo + hi)
        else:
            x_star = _solve(g, lo, hi, tol)
    except _Exhausted:
        x_star = min(values, key=lambda k: abs(values[k]))
    if x_star not in values:
        try:
            g(x_star)
        except _Exhausted:
            x_star = min(values, key=lambda k: abs(values[k]))
    residual = abs(values[x_star]) if x_star in values else math.nan
    if not residual <= 10 * tol:
        converged = False
    # the slope of the map on either side of the orbit (secants): is it attracting? The worse
    # side counts, so that a flat stretch of the map (a neutral orbit) is caught at its edge.
    slope = math.nan
    if converged and math.isfinite(residual):
        d = max(1e3 * tol, 1e-4 * (hi - lo))
        g0 = values[x_star]
        try:
            slope = 1.0 + max((g(x_star + d) - g0) / d, (g0 - g(x_star - d)) / d)
        except _Exhausted:
            pass
    m = measured_blocks
    rec = simulate_device(
        body,
        p[..., : (1 + m) * n + 1],
        v[..., : (1 + m) * n + 1],
        sample_rate_hz,
        friction=friction,
        period_s=period_s,
        initial_velocity=x_star / lever,
        normal_force_n=None if nf is None else nf[..., : (1 + m) * n + 1],
        **simulate_options,
    )
    h = 1.0 / sample_rate_hz
    c = round(n * h / period_s)
    k = max(1, min(m * c, rec.n_cycles))  # the cycles after the warm-up block
    speed = float(rec.position[(1 + m) * n] - rec.position[n]) / (m * n * h)
    drift = float(rec.velocity[(1 + m) * n] - rec.velocity[n])
    attracting = -1.0 < slope <= 1.0 - _MIN_CONTRACTION
    repeats = abs(drift) * lever <= _DRIFT_RTOL * max(abs(lo), abs(hi))
    return PeriodicOrbit(
        record=rec,
        initial_velocity=x_star / lever,
        speed=speed,
        measured_cycles=k,
        block_cycles=c,
        block_samples=n,
        evaluations=len(values),
        residual=residual / lever,
        drift=drift,
        converged=converged,
        map_slope=slope,
        settled=bool(converged and attracting and repeats),
    )


class _Exhausted(Exception):
    pass


def _solve(g: Any, lo: float, hi: float, tol: float) -> float:
    """Root of the block map residual within the tip-velocity bracket [lo, hi] (m/s)."""
    # from rest (clamped into the bracket), then secant steps while they stay inside it
    x0 = min(max(0.0, lo), hi)
    g0 = g(x0)
    a, b = lo, hi  # g(a) >= 0 >= g(b) by the physics; checked before Brent
    if g0 == 0.0:
        return x0
    if g0 > 0:
        a = x0
    else:
        b = x0
    x1 = min(max(x0 + g0, a), b)  # one plain step of the map
    for _ in range(_SECANT_STEPS):
        if x1 in (a, b) or x1 == x0:
            break
        g1 = g(x1)
        if abs(g1) <= tol:
            return x1
        if g1 > 0:
            a = x1
        else:
            b = x1
        slope = (g1 - g0) / (x1 - x0)
        x0, g0 = x1, g1
        x1 = x1 - g1 / slope if slope < 0 else x1 + g1
        if not (a < x1 < b):
            x1 = 0.5 * (a + b)
    if b - a <= tol:
        return 0.5 * (a + b)
    # the tip-velocity bracket is exact for Coulomb friction; LuGre's elastic bristles can carry
    # the body a little beyond the tip velocities, so widen an end point whose sign is wrong
    ga, gb = g(a), g(b)
    width = hi - lo
    for i in range(12):
        if ga >= -tol:
            break
        a -= (0.05 * width + 10 * tol) * 2.0**i
        ga = g(a)
    for i in range(12):
        if gb <= tol:
            break
        b += (0.05 * width + 10 * tol) * 2.0**i
        gb = g(b)
    if abs(ga) <= tol:
        return a
    if abs(gb) <= tol:
        return b
    if ga * gb > 0:
        raise StickslipError(
            "the block map of the steady state has no sign change between the slowest and "
            "fastest tip velocities; simulate from rest instead (steady_state='from-rest')"
        )
    root: float = brentq(g, a, b, xtol=tol, rtol=4 * np.finfo(float).eps)
    return root
