"""Compiled helpers shared by the device kernels: the tip's Hermite interpolant, the safeguard
of the scalar Newton solves, and the finishing of a record (sample times, body units)."""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from .._jit import inner

__all__ = [
    "DBL_MAX",
    "hermite",
    "normal_piece",
    "normal_ratio_at",
    "safeguard",
    "time_and_body_units_at",
    "times_and_body_units",
    "tip_midpoint",
]

DBL_MAX = float(np.finfo(np.float64).max)  # |x| <= this: x is neither NaN nor inf


@inner
def hermite(p0: float, v0: float, p1: float, v1: float, h: float) -> tuple[float, float]:
    """Return ``(c2, c3)`` of ``x(t) = p0 + v0 t + c2 t² + c3 t³`` on ``[0, h]``."""
    d = (p1 - p0) / h
    c2 = (3.0 * d - 2.0 * v0 - v1) / h
    c3 = (v0 + v1 - 2.0 * d) / (h * h)
    return c2, c3


@inner
def normal_ratio_at(nr: NDArray[np.float64], i: int, k: int, frac: float) -> float:
    """``max(0, .)`` of the normal-force ratio of contact ``i`` interpolated linearly at
    ``frac`` (0..1) of sample interval ``k``; 1 when ``nr`` has no columns (static load)."""
    if nr.shape[1] == 0:
        return 1.0
    x = nr[i, k] + frac * (nr[i, k + 1] - nr[i, k]) if frac != 0.0 else nr[i, k]
    return x if x > 0.0 else 0.0


@inner
def normal_piece(n0: float, n1: float, h: float, tau: float) -> tuple[float, float, float]:
    """The linear piece of ``max(0, n(t))`` containing ``tau``, ``n`` linear on ``[0, h]`` from
    ``n0`` to ``n1``: ``(na, ns, end)`` with ``max(0, n) = na + ns t`` up to ``t = end``
    (the zero crossing of ``n``, a lift-off or touchdown, or ``h``)."""
    if n0 >= 0.0 and n1 >= 0.0:
        return n0, (n1 - n0) / h, h
    if n0 <= 0.0 and n1 <= 0.0:
        return 0.0, 0.0, h
    tz = n0 / (n0 - n1) * h
    if tau < tz:
        if n0 > 0.0:
            return n0, (n1 - n0) / h, tz
        return 0.0, 0.0, tz
    if n1 > 0.0:
        return n0, (n1 - n0) / h, h
    return 0.0, 0.0, h


@inner
def tip_midpoint(p0: float, p1: float, v0: float, v1: float, ih: float) -> float:
    """The cubic Hermite tip velocity halfway between two samples ``(p0, v0)``, ``(p1, v1)``
    ``1 / ih`` apart: 3/2 of the secant slope less a quarter of the end velocities."""
    return (p1 - p0) * (1.5 * ih) - 0.25 * (v0 + v1)


@inner
def time_and_body_units_at(
    k: int,
    h: float,
    lever: float,
    t: NDArray[np.float64],
    s: NDArray[np.float64],
    v: NDArray[np.float64],
) -> None:
    """Sample ``k`` of :func:`times_and_body_units` (``t[k] = k h``, ``s[k]``, ``v[k]`` divided
    by ``lever``), for kernels that finish their record in a pass of their own."""
    t[k] = k * h
    s[k] = s[k] / lever
    v[k] = v[k] / lever


@inner
def safeguard(
    vn: float,
    lo: float,
    hi: float,
    rlo: float,
    rhi: float,
    r: float,
    dr: float,
    side: int,
    rtol: float,
) -> tuple[float, float, float, int]:
    """Keep a Newton iterate ``vn`` inside the bracket ``(lo, hi)`` of the midpoint equation.

    Outside it: Illinois false position when both ends are known (halving the residual kept at
    an end that is kept twice), else a step past the known end. Returns ``(vn, rlo, rhi, side)``.
    """
    if lo < vn < hi:
        return vn, rlo, rhi, side
    if math.isfinite(lo) and math.isfinite(hi):
        vn = (lo * rhi - hi * rlo) / (rhi - rlo)  # Illinois false position
        if r > 0.0:
            if side == 1:
                rlo *= 0.5
            side = 1
        else:
            if side == -1:
                rhi *= 0.5
            side = -1
        if not (lo < vn < hi):
            vn = 0.5 * (lo + hi)
    elif math.isfinite(lo):
        vn = lo + 2.0 * abs(r / dr) + rtol
    else:
        vn = hi - 2.0 * abs(r / dr) - rtol
    return vn, rlo, rhi, side


@numba.njit(cache=True)
def times_and_body_units(
    h: float,
    lever: float,
    t: NDArray[np.float64],
    s: NDArray[np.float64],
    v: NDArray[np.float64],
) -> None:
    """Fill ``t[k] = k h`` and divide the contact-coordinate ``s``, ``v`` by ``lever`` in place.

    The same values as ``np.arange(n) * h`` and ``s / lever``, without temporaries.
    """
    for k in range(t.size):
        time_and_body_units_at(k, h, lever, t, s, v)
