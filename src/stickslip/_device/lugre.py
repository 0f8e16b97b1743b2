"""LuGre friction: the device kernels of the two LuGre schemes.

* ``"sdirk2"`` -- LuGre friction: the two-stage, stiffly accurate, L-stable SDIRK method of
  order 2 (``gamma = 1 - 1/sqrt(2)``) on ``(v, z_1..z_n)``; each stage is solved by Newton on
  the velocity with every bristle state eliminated exactly (the stage equation is linear in
  ``z_i`` for given velocity), safeguarded by bisection. Order 2 in the substep ``h`` away from
  the kinks of ``|v_rel|``.
* ``"expmid"`` -- LuGre friction, the default: an exponential midpoint rule, about 10x cheaper
  than ``"sdirk2"`` at comparable accuracy. Over a substep ``h`` the unknown is the midpoint
  velocity ``v_m = (v_n + v_n+1) / 2``; with the relative velocity frozen at
  ``w_i = v_m - v_tip,i(t_n + h/2)`` each bristle equation ``z' = w - lam(w) z``
  (``lam = sigma0 |w| / g(w)``) is linear and is advanced exactly,
  ``z(h) = e^(-x) z_n + w h phi_1(-x)`` with ``x = lam h`` and ``phi_k`` evaluated without
  cancellation as ``x -> 0`` (where ``z' -> w``), and the body takes the exact impulse of that
  bristle motion, ``m_eff (v_n+1 - v_n) = -sum_i [sigma0 int z_i + sigma1 (z_i(h) - z_i,n) +
  sigma2 w_i h]`` with ``int z = h z_n phi_1(-x) + w h² phi_2(-x)``. The scalar equation for
  ``v_m`` is solved by safeguarded Newton (one evaluation of the bristle flow per substep
  almost always: a correction below ``1e-3 v_s`` is applied to first order). Its first guess
  is the cubic extrapolation of the body velocity at the four samples before the step's start
  (known a step early, so the compiled kernel evaluates the flow there while it finishes the
  previous step; 93 % of the samples of the LuGre benchmark sweep take the first-order
  correction there; Newton goes on from there when it does not); this needs one substep per
  sample and four samples of history, and otherwise, as in refined samples, the first guess is
  the midpoint velocity extrapolated from the last substep. The rule is symmetric, hence order 2;
  stiff bristles (``x >> 1``, sliding) are exact in the relative sliding distance; on the
  linearised stuck contact it is the implicit midpoint rule, A-stable. Default substeps keep
  the contact resonance ``omega_c h = sqrt(sigma0 n / m_eff) h`` and the bristle damping
  ``(sigma1 + sigma2) n h / m_eff`` at most 0.1 (one substep per 10 µs sample for the
  defaults); an explicit count with either above 2 is refused. In addition every sample
  interval in which a relative velocity sweeps through the Stribeck range (``|w| < 6 v_s``) by
  more than ``v_s / 4`` is refined by the factor needed to keep each substep under that
  (capped at 32), because ``g(w)`` varies on the scale ``v_s``.

For identical actuators the lumped single contact runs a kernel specialised to one contact
(scalar state), which agrees with the general per-contact kernel to rounding.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic
from numpy.typing import NDArray

from .._errors import StickslipError
from .bodies import Body
from .checks import count
from .friction import LuGre, lugre_rate
from .numerics import DBL_MAX, hermite, safeguard, time_and_body_units_at, tip_midpoint

__all__ = ["expmid_kernel", "expmid_kernel_1", "expmid_substeps", "sdirk2_kernel"]

_LUGRE_STICK_FRACTION = 0.1  # LuGre "stick" diagnostic: |v_rel| < 10 % of the Stribeck velocity
# "expmid" scheme (LuGre): see the module docstring
_EXPMID_THETA = 0.25  # near the Stribeck range a substep sweeps |v_rel| by at most this * v_s
_EXPMID_KAPPA = 6.0  # "near": |v_rel| < 6 v_s; beyond, exp(-(v/v_s)²) < 3e-16 and g(v) = F_C
_EXPMID_MAX_REFINE = 32  # cap on that refinement (a factor on the substeps of a sample interval)
_EXPMID_RESOLVE = 0.1  # default substeps: omega_c h and (sigma1 + sigma2) h / m_eff <= this
_EXPMID_LIMIT = (
    2.0  # explicit substeps with omega_c h or (sigma1 + sigma2) h / m_eff above: refused
)
_EXPMID_ACCEPT = 1e-3  # Newton corrections below this * v_s are applied to first order
# lagged prediction of an unrefined sample's midpoint velocity v(t_k + h/2): the cubic through
# the body velocity at t_k-1 .. t_k-4 (known a step early, so that the compiled kernel can
# evaluate the bristle flow there while it is still finishing the previous step)
_LAG_1, _LAG_2, _LAG_3, _LAG_4 = 6.5625, -11.8125, 8.4375, -2.1875


@numba.njit(cache=True)
def _lugre_stage(
    bv: float,
    bz: NDArray[np.float64],
    bt: NDArray[np.float64],
    gh: float,
    vguess: float,
    m: float,
    fc: float,
    fs: float,
    s0: float,
    s1: float,
    s2: float,
    vs: float,
    zout: NDArray[np.float64],
) -> float:
    """Solve ``v = bv + gh f_v``, ``z_i = bz_i + gh f_z,i`` at tip velocities ``bt``.

    For a given ``v`` every ``z_i`` follows in closed form (the stage equation is linear in
    ``z_i``), leaving one increasing scalar equation ``r(v) = 0`` with kinks at ``v = bt_i``.
    Newton with one-sided derivatives at the kinks, never stepping over a kink, safeguarded by
    the Illinois false-position method on the bracket found so far.
    """
    nc = bt.size
    v = vguess
    lo = -math.inf
    hi = math.inf
    rlo = 0.0
    rhi = 0.0
    side = 0
    vtol = 1e-14 * (abs(bv) + vs)
    for _ in range(60):
        r = v - bv
        dr = 1.0
        kink = 0.0
        for i in range(nc):
            w = v - bt[i]
            lam, dlam = lugre_rate(w, fc, fs, s0, vs)
            den = 1.0 + gh * lam
            zi = (bz[i] + gh * w) / den
            dzi = gh * (1.0 - zi * dlam) / den
            zdot = w - lam * zi
            dzdot = 1.0 - dlam * zi - lam * dzi
            r += gh / m * (s0 * zi + s1 * zdot + s2 * w)
            dr += gh / m * (s0 * dzi + s1 * dzdot + s2)
            if w == 0.0:  # derivative for w -> 0- differs by this amount
                kink += gh / m * 2.0 * zi * dlam * (s0 * gh + s1)
        if r == 0.0:
            break
        if r > 0.0:
            hi = v
            rhi = r
            dr += kink  # the root lies at lower v: use the left derivative
        else:
            lo = v
            rlo = r
        vn = v - r / dr if dr > 0.0 else v - r
        # never step over a kink of |v_rel|: stop at the nearest one crossed
        for i in range(nc):
            if (v - bt[i]) * (vn - bt[i]) < 0.0:
                vn = bt[i]
        vn, rlo, rhi, side = safeguard(vn, lo, hi, rlo, rhi, r, dr, side, vtol)
        if abs(vn - v) <= vtol or hi - lo <= vtol:
            v = vn
            break
        v = vn
    for i in range(nc):
        w = v - bt[i]
        lam, _ = lugre_rate(w, fc, fs, s0, vs)
        zout[i] = (bz[i] + gh * w) / (1.0 + gh * lam)
    return v


@numba.njit(cache=True)
def sdirk2_kernel(
    p: NDArray[np.float64],
    vt: NDArray[np.float64],
    h_sample: float,
    substeps: int,
    m: float,
    fc: float,
    fs: float,
    s0: float,
    s1: float,
    s2: float,
    vs: float,
    sp0: float,
    v0: float,
    z: NDArray[np.float64],
    out_s: NDArray[np.float64],
    out_v: NDArray[np.float64],
    out_f: NDArray[np.float64],
    out_stick: NDArray[np.bool_],
    ev_t: NDArray[np.float64],
    ev_stick: NDArray[np.bool_],
    cc1: NDArray[np.float64],
    cc2: NDArray[np.float64],
    cc3: NDArray[np.float64],
    bt: NDArray[np.float64],
    bz: NDArray[np.float64],
    z1: NDArray[np.float64],
) -> int:
    """SDIRK2 (L-stable, order 2) for ``(v, z_i)`` with trapezoid-consistent position update."""
    nc, n = p.shape
    h = h_sample / substeps
    gam = 1.0 - 1.0 / math.sqrt(2.0)
    gh = gam * h
    vtol = _LUGRE_STICK_FRACTION * vs
    cap = ev_t.size
    nrec = 0
    s = sp0
    v = v0

    stuck = True
    f = 0.0
    for i in range(nc):
        w = v - vt[i, 0]
        if abs(w) >= vtol:
            stuck = False
        lam, _ = lugre_rate(w, fc, fs, s0, vs)
        f -= s0 * z[i] + s1 * (w - lam * z[i]) + s2 * w
    out_s[0] = s
    out_v[0] = v
    out_f[0] = f
    out_stick[0] = stuck
    for k in range(n - 1):
        for i in range(nc):
            c2, c3 = hermite(p[i, k], vt[i, k], p[i, k + 1], vt[i, k + 1], h_sample)
            cc1[i] = vt[i, k]
            cc2[i] = c2
            cc3[i] = c3
        for q in range(substeps):
            t1 = q * h + gh
            for i in range(nc):
                bt[i] = cc1[i] + t1 * (2.0 * cc2[i] + 3.0 * cc3[i] * t1)  # COUPLING
            v1 = _lugre_stage(v, z, bt, gh, v, m, fc, fs, s0, s1, s2, vs, z1)
            # stage-2 base: Y_n + (1 - gam) h k1 with k1 = (Y1 - Y_n) / (gam h)
            ratio = (1.0 - gam) / gam
            bv = v + ratio * (v1 - v)
            for i in range(nc):
                bz[i] = z[i] + ratio * (z1[i] - z[i])
            t2 = (q + 1) * h
            for i in range(nc):
                if q == substeps - 1:
                    bt[i] = vt[i, k + 1]
                else:
                    bt[i] = cc1[i] + t2 * (2.0 * cc2[i] + 3.0 * cc3[i] * t2)
            v2 = _lugre_stage(bv, bz, bt, gh, v + (v1 - v) / gam, m, fc, fs, s0, s1, s2, vs, z)
            s += h * ((1.0 - gam) * v1 + gam * v2)
            v = v2
            now_stuck = True
            for i in range(nc):
                if abs(v - bt[i]) >= vtol:
                    now_stuck = False
            if now_stuck != stuck:
                if nrec < cap:
                    ev_t[nrec] = (k + t2 / h_sample) * h_sample
                    ev_stick[nrec] = now_stuck
                nrec += 1
                stuck = now_stuck
        f = 0.0
        for i in range(nc):
            w = v - vt[i, k + 1]
            lam, _ = lugre_rate(w, fc, fs, s0, vs)
            f -= s0 * z[i] + s1 * (w - lam * z[i]) + s2 * w
        out_s[k + 1] = s
        out_v[k + 1] = v
        out_f[k + 1] = f
        out_stick[k + 1] = stuck
    return nrec


@intrinsic
def _f64_from_bits(typingctx: Any, bits: Any) -> Any:
    """The float64 whose IEEE-754 bit pattern is the int64 ``bits`` (a register move)."""
    sig = types.float64(types.int64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.bitcast(args[0], ir.DoubleType())

    return sig, codegen


_EXP_TABLE = np.array([2.0 ** (j / 256.0) for j in range(256)])  # 2**(j/256), j = 0..255
_EXP_SHIFT = 6755399441055744.0  # 1.5 * 2**52: adding it rounds to an integer
_LOG2E = 1.4426950408889634
_LN2_HI = 6.93147180369123816490e-01  # ln 2 in two parts, the first with trailing zero bits
_LN2_LO = 1.90821492927058770002e-10


@numba.njit(cache=True, inline="always")
def _exp_neg(x: float) -> float:
    """``exp(-x)`` for ``x >= 0``, inline (no call, so the kernels keep their registers).

    ``-x = (256 m + j) ln(2) / 256 + r`` with ``|r| <= ln(2) / 512``: ``exp(r) - 1`` by its
    Taylor polynomial of degree 4 (truncation below 4e-17), times ``2**(j / 256)`` from a table
    (2 kB) and ``2**m`` built from its bits; within 2 ulp of numpy's ``exp(-x)`` (tested), and 0
    beyond ``x = 708`` (below 4e-308) and for NaN.
    """
    if not x <= 708.0:  # also NaN, which must not reach int() below
        return 0.0
    t = -x * (256.0 * _LOG2E) + _EXP_SHIFT
    n = t - _EXP_SHIFT
    r = (-x - n * (_LN2_HI / 256.0)) - n * (_LN2_LO / 256.0)
    kk = int(n)
    em1 = r + (r * r) * ((0.5 + r * (1.0 / 6.0)) + (r * r) * (1.0 / 24.0))  # exp(r) - 1
    tj = _EXP_TABLE[kk & 255]
    return (tj + tj * em1) * _f64_from_bits(((kk >> 8) + 1023) << 52)  # type: ignore[call-arg]


@numba.njit(cache=True, inline="always")
def _lugre_rate_fast(w: float, fc: float, dfs: float, s0: float, ivs: float) -> tuple[float, float]:
    """:func:`~stickslip._device.friction.lugre_rate` with ``1 / v_s`` precomputed.

    The Stribeck exponential is skipped where ``(w / v_s)² >= 40`` (it is below 5e-18 there, under
    the rounding of ``F_C``). Returns ``(lam, dlam_dw)``, the derivative for ``w -> 0+`` at 0.
    """
    r = w * ivs
    r2 = r * r
    de = dfs * _exp_neg(r2) if r2 < 40.0 else 0.0
    ig = 1.0 / (fc + de)
    lam = s0 * abs(w) * ig
    # d(s0 |w| / g)/dw = (s0 sign(w) - lam g'(w)) / g, with g'(w) = -2 w de / v_s²
    s0s = s0 if w >= 0.0 else -s0
    dlam = (s0s + lam * (2.0 * ivs * ivs) * w * de) * ig
    return lam, dlam


@numba.njit(cache=True, inline="always")
def _ephi(x: float) -> tuple[float, float, float, float]:
    """``exp(-x)``, ``phi_1(-x)``, ``phi_2(-x)``, ``phi_3(-x)`` for ``x >= 0`` (as :func:`_phi123`).

    Truncated Taylor series of ``phi_3`` below ``x = 0.1`` (no cancellation as ``x -> 0``, where
    ``phi_k -> 1/k!``), the closed forms from ``exp`` above. ``phi_3`` only enters derivatives.
    """
    if x < 0.1:
        z = -x
        if x < 1e-3:  # truncation x^5 / 7! < 2e-19 (relative to phi_2)
            p3 = (((z * (1.0 / 5040.0) + (1.0 / 720.0)) * z + (1.0 / 120.0)) * z + (1.0 / 24.0)) * z
        else:  # truncation x^9 / 11! < 3e-17
            p3 = (
                (
                    (
                        (
                            (
                                (
                                    (z * (1.0 / 39916800.0) + (1.0 / 3628800.0)) * z
                                    + (1.0 / 362880.0)
                                )
                                * z
                                + (1.0 / 40320.0)
                            )
                            * z
                            + (1.0 / 5040.0)
                        )
                        * z
                        + (1.0 / 720.0)
                    )
                    * z
                    + (1.0 / 120.0)
                )
                * z
                + (1.0 / 24.0)
            ) * z
        p3 += 1.0 / 6.0
        p2 = 0.5 + z * p3
        p1 = 1.0 + z * p2
        return 1.0 + z * p1, p1, p2, p3
    e = _exp_neg(x)
    ix = 1.0 / x
    p1 = ix - e * ix  # (1 - e) / x, p2 = (1 - p1) / x, p3 = (1/2 - p2) / x as multiply-adds
    p2 = ix - p1 * ix
    p3 = 0.5 * ix - p2 * ix
    return e, p1, p2, p3


@numba.njit(cache=True, inline="always")
def _bristle_affine(
    w: float,
    hh: float,
    fc: float,
    dfs: float,
    s0: float,
    s1: float,
    s2: float,
    ivs: float,
) -> tuple[float, float, float, float, float, float, float, float]:
    """One bristle over an ``"expmid"`` substep of length ``hh`` with ``w`` frozen, as affine
    functions of the bristle state ``z`` at the substep's start.

    Returns ``(a0, a1, b0, b1, c0, c1, d0, d1)``: the state at the end ``zn = a0 + a1 z``
    (advanced exactly), the impulse the contact takes from the body over the substep
    ``imp = b0 + b1 z`` (``int sigma0 z + sigma1 z' + sigma2 w``), and their derivatives in
    ``w``, ``dzn = c0 + c1 z`` and ``dimp = d0 + d1 z``. Computed from ``w`` alone, so that a
    kernel can evaluate it before ``z`` is known.
    """
    lam, dlam = _lugre_rate_fast(w, fc, dfs, s0, ivs)
    x = lam * hh
    e, p1, p2, p3 = _ephi(x)
    wh = w * hh
    dx = hh * dlam
    q1 = p1 - p2
    # zn = e z + wh p1, int z = hh (z p1 + wh p2), dzn = hh p1 - (z e + wh q1) dx,
    # d(int z) = hh (hh p2 - (z q1 + wh (p2 - 2 p3)) dx); imp = sigma0 int z + sigma1 (zn - z)
    # + sigma2 wh, with zn - z = (e - 1) z + wh p1 and e - 1 = -x p1 (no cancellation)
    a0 = wh * p1
    c0 = hh * p1 - wh * q1 * dx
    c1 = -e * dx
    b0 = s0 * hh * wh * p2 + s1 * a0 + s2 * wh
    b1 = (s0 * hh - s1 * x) * p1
    d0 = s0 * hh * (hh * p2 - wh * (p2 - 2.0 * p3) * dx) + s1 * c0 + s2 * hh
    d1 = s1 * c1 - s0 * hh * q1 * dx
    return a0, e, b0, b1, c0, c1, d0, d1


@numba.njit(cache=True, inline="always")
def _bristle_substep(
    z: float,
    w: float,
    hh: float,
    fc: float,
    dfs: float,
    s0: float,
    s1: float,
    s2: float,
    ivs: float,
) -> tuple[float, float, float, float]:
    """:func:`_bristle_affine` at the bristle state ``z``: ``(zn, dzn, imp, dimp)``."""
    a0, a1, b0, b1, c0, c1, d0, d1 = _bristle_affine(w, hh, fc, dfs, s0, s1, s2, ivs)
    return a0 + a1 * z, c0 + c1 * z, b0 + b1 * z, d0 + d1 * z


@numba.njit(cache=True, fastmath={"contract"})
def expmid_kernel(
    p: NDArray[np.float64],
    vt: NDArray[np.float64],
    h_sample: float,
    substeps: int,
    m: float,
    fc: float,
    fs: float,
    s0: float,
    s1: float,
    s2: float,
    vs: float,
    sp0: float,
    v0: float,
    z: NDArray[np.float64],
    out_s: NDArray[np.float64],
    out_v: NDArray[np.float64],
    out_f: NDArray[np.float64],
    out_stick: NDArray[np.bool_],
    ev_t: NDArray[np.float64],
    ev_stick: NDArray[np.bool_],
    cc1: NDArray[np.float64],
    cc2: NDArray[np.float64],
    cc3: NDArray[np.float64],
    bt: NDArray[np.float64],
    z1: NDArray[np.float64],
    dz: NDArray[np.float64],
    stats: NDArray[np.int64],
) -> int:
    """Exponential midpoint for ``(v, z_i)`` (see the module docstring, scheme ``"expmid"``).

    Per substep of length ``hh`` the unknown is the midpoint velocity ``vm``: every bristle
    state is advanced exactly with ``w_i = vm - v_tip,i(t + hh/2)`` frozen, the body takes the
    exact impulse of that bristle motion and ``vm = (v + v_new) / 2`` closes the scalar equation,
    solved by safeguarded Newton from the lagged prediction of an unrefined sample's ``vm``
    (``_LAG_*``), else from the ``vm`` extrapolated from the last substep. ``stats`` gets the
    number of substeps and of bristle evaluations.
    """
    nc, n = p.shape
    ih = 1.0 / h_sample
    dfs = fs - fc
    ivs = 1.0 / vs
    hm = 0.5 / m
    im = 1.0 / m
    vtol = _LUGRE_STICK_FRACTION * vs
    accept = _EXPMID_ACCEPT * vs
    wband = _EXPMID_KAPPA * vs
    dwmax = _EXPMID_THETA * vs
    cap = ev_t.size
    nrec = 0
    nsub_total = 0
    nev = 0
    s = sp0
    v = v0
    acc = 0.0  # body acceleration of the last substep, for the predictor
    vk1 = vk2 = vk3 = vk4 = v0  # the body velocity at the last four samples
    stuck = True
    f = 0.0
    for i in range(nc):
        w = v - vt[i, 0]
        if abs(w) >= vtol:
            stuck = False
        lam, _ = _lugre_rate_fast(w, fc, dfs, s0, ivs)
        f -= s0 * z[i] + s1 * (w - lam * z[i]) + s2 * w
    out_s[0] = s
    out_v[0] = v
    out_f[0] = f
    out_stick[0] = stuck
    for k in range(n - 1):
        vk = v
        # refine where a relative velocity sweeps through the Stribeck range quickly
        nref = 1
        for i in range(nc):
            d = (p[i, k + 1] - p[i, k]) * ih
            va = vt[i, k]
            vb = vt[i, k + 1]
            cc1[i] = va
            cc2[i] = 2.0 * (3.0 * d - 2.0 * va - vb) * ih  # v_tip = cc1 + t (cc2 + cc3 t)
            cc3[i] = 3.0 * (va + vb - 2.0 * d) * ih * ih
            wa = v - va
            wb = v + acc * h_sample - vb
            wlo = min(wa, wb)
            whi = max(wa, wb)
            if wlo < wband and whi > -wband and whi - wlo > dwmax:
                nr = math.ceil((whi - wlo) / dwmax)
                nref = max(nref, min(nr, _EXPMID_MAX_REFINE))
        nsub = substeps * nref
        nsub_total += nsub
        hh = h_sample / nsub
        ihh = 1.0 / hh
        for q in range(nsub):
            tm = (q + 0.5) * hh
            for i in range(nc):
                if nsub == 1:
                    bt[i] = tip_midpoint(p[i, k], p[i, k + 1], vt[i, k], vt[i, k + 1], ih)
                else:
                    bt[i] = cc1[i] + tm * (cc2[i] + cc3[i] * tm)  # COUPLING
            # --- solve r(vm) = vm - v + imp(vm) / (2 m) = 0
            vm = v + 0.5 * acc * hh
            # an unrefined sample is first tried at the lagged prediction (_LAG_*)
            lagged = nsub == 1 and k >= 4
            if lagged:
                vp = _LAG_1 * vk1 + _LAG_2 * vk2 + _LAG_3 * vk3 + _LAG_4 * vk4
                for i in range(nc):
                    if vp == bt[i]:
                        lagged = False
                if lagged:
                    vm = vp
            lo = -math.inf
            hi = math.inf
            rlo = 0.0
            rhi = 0.0
            side = 0
            rtol = 1e-13 * (abs(v) + vs)
            imp = 0.0
            for _ in range(61 if lagged else 60):  # the lagged guess takes one more
                r = vm - v
                dr = 1.0
                kink = 0.0
                imp = 0.0
                dimp = 0.0
                for i in range(nc):
                    w = vm - bt[i]
                    zi = z[i]
                    zn, dzn, imp_i, dimp_i = _bristle_substep(zi, w, hh, fc, dfs, s0, s1, s2, ivs)
                    z1[i] = zn
                    dz[i] = dzn
                    imp += imp_i
                    dimp += dimp_i
                    if w == 0.0:  # the derivative for w -> 0- differs by this amount
                        kink += 2.0 * s0 * zi * hh * (0.5 * s0 * hh + s1) / (fc + dfs)
                r += hm * imp
                dr += hm * dimp
                nev += 1
                if abs(r) <= rtol:
                    break
                if r > 0.0:
                    hi = vm
                    rhi = r
                    dr += hm * kink  # the root lies at lower vm: the left derivative
                else:
                    lo = vm
                    rlo = r
                vn = vm - r / dr if dr > 0.0 else vm - r
                crossed = False
                for i in range(nc):  # never step over a kink of |w_i|: stop on it
                    if (vm - bt[i]) * (vn - bt[i]) < 0.0:
                        vn = bt[i]
                        crossed = True
                dv = vn - vm
                if not crossed and dr > 0.0 and abs(dv) <= accept:
                    # small correction: first order in dv is exact to O(dv²)
                    imp += dimp * dv
                    for i in range(nc):
                        z1[i] += dz[i] * dv
                    break
                vn, rlo, rhi, side = safeguard(vn, lo, hi, rlo, rhi, r, dr, side, rtol)
                if hi - lo <= rtol:
                    break
                vm = vn
            vnew = v - imp * im
            s += 0.5 * hh * (v + vnew)
            acc = (vnew - v) * ihh
            v = vnew
            for i in range(nc):
                z[i] = z1[i]
            t2 = (q + 1) * hh
            for i in range(nc):
                if q == nsub - 1:
                    bt[i] = vt[i, k + 1]
                else:
                    bt[i] = cc1[i] + t2 * (cc2[i] + cc3[i] * t2)
            now_stuck = True
            for i in range(nc):
                if abs(v - bt[i]) >= vtol:
                    now_stuck = False
            if now_stuck != stuck:
                if nrec < cap:
                    ev_t[nrec] = (k + t2 * ih) * h_sample
                    ev_stick[nrec] = now_stuck
                nrec += 1
                stuck = now_stuck
        f = 0.0
        for i in range(nc):
            w = v - vt[i, k + 1]
            lam, _ = _lugre_rate_fast(w, fc, dfs, s0, ivs)
            f -= s0 * z[i] + s1 * (w - lam * z[i]) + s2 * w
        vk4 = vk3
        vk3 = vk2
        vk2 = vk1
        vk1 = vk
        out_s[k + 1] = s
        out_v[k + 1] = v
        out_f[k + 1] = f
        out_stick[k + 1] = stuck
    stats[0] = nsub_total
    stats[1] = nev
    return nrec


@numba.njit(cache=True, error_model="numpy", fastmath={"contract"})
def expmid_kernel_1(
    p: NDArray[np.float64],
    vt: NDArray[np.float64],
    h_sample: float,
    substeps: int,
    m: float,
    fc: float,
    fs: float,
    s0: float,
    s1: float,
    s2: float,
    vs: float,
    sp0: float,
    v0: float,
    z0: float,
    out_s: NDArray[np.float64],
    out_v: NDArray[np.float64],
    out_f: NDArray[np.float64],
    out_stick: NDArray[np.bool_],
    ev_t: NDArray[np.float64],
    ev_stick: NDArray[np.bool_],
    stats: NDArray[np.int64],
    t: NDArray[np.float64],
    lever: float,
) -> int:
    """:func:`expmid_kernel` for a single contact (``nc == 1``), every quantity a scalar.

    The same scheme and the same Newton iterates as the general kernel on one contact, written
    for speed: the state stays in registers, and the bristle flow of an unrefined sample at its
    lagged predicted midpoint velocity (the general kernel's first guess) is evaluated one
    iteration early, as :func:`_bristle_affine` of a bristle state not yet known. That long
    chain (two exponentials, two divisions) then overlaps with the previous step, and a step
    that takes the first-order correction there costs a few multiply-adds and one division on
    its critical path; any other step runs the general Newton loop: from the Newton step and
    the bracket of the lagged guess where that guess was not good enough, else (refined steps,
    the first four samples, more than one substep per sample) from the velocity extrapolated
    from the last substep. Both kernels are compiled with ``fastmath={"contract"}``
    (``a * b + c`` may be fused into one multiply-add, which also keeps the multiply-add forms
    of the phi functions accurate), and the compiler need not fuse the same ones in both, so
    they agree to rounding, not bit for bit.

    A second pass over the record finishes it, as :func:`simulate_device` does for the other
    kernels: the friction force from the stored bristle states, the sample times ``t``, the
    body units (``s / lever``, ``v / lever``). The same pass checks the tips, which are not
    checked beforehand: it returns -1 if a tip position is NaN or inf, -2 if a tip velocity is,
    else the number of transitions. On such tips the first pass stops where the body velocity
    turns NaN or inf (within a step or two of the first bad sample) and fills the rest of the
    record with NaN; before that, nothing it does depends on them being finite (every loop is
    bounded, the refinement count is clipped before it is rounded, ``_exp_neg`` maps NaN to 0).
    """
    n = p.size
    ih = 1.0 / h_sample
    dfs = fs - fc
    ivs = 1.0 / vs
    hm = 0.5 / m
    im = 1.0 / m
    vtol = _LUGRE_STICK_FRACTION * vs
    accept = _EXPMID_ACCEPT * vs
    wband = _EXPMID_KAPPA * vs
    dwmax = _EXPMID_THETA * vs
    tm1 = 0.5 * h_sample  # the midpoint of an unrefined sample
    cap = ev_t.size
    nrec = 0
    nsub_total = 0
    nev = 0
    s = sp0
    v = v0
    z = z0
    acc = 0.0  # body acceleration of the last substep, for the predictor
    vk1 = vk2 = vk3 = v0  # the body velocity at the last three samples
    stuck = not abs(v - vt[0]) >= vtol
    out_s[0] = s
    out_v[0] = v
    out_f[0] = z  # bristle states for now, turned into forces at the end
    out_stick[0] = stuck
    # the lagged first guess of this step: valid, midpoint velocity, tip velocity, flow
    ready = False
    g_vm = g_bt = a0 = a1 = b0 = b1 = c0 = c1 = d0 = d1 = 0.0
    for k in range(n - 1):
        va = vt[k]
        vb = vt[k + 1]
        vk = v
        # --- the next step's first guess, off this step's critical path
        n_ready = False
        n_vm = n_bt = na0 = na1 = nb0 = nb1 = nc0 = nc1 = nd0 = nd1 = 0.0
        if substeps == 1 and 3 <= k < n - 2:
            n_vm = _LAG_1 * v + _LAG_2 * vk1 + _LAG_3 * vk2 + _LAG_4 * vk3
            n_bt = tip_midpoint(p[k + 1], p[k + 2], vt[k + 1], vt[k + 2], ih)
            if n_vm != n_bt:
                na0, na1, nb0, nb1, nc0, nc1, nd0, nd1 = _bristle_affine(
                    n_vm - n_bt, h_sample, fc, dfs, s0, s1, s2, ivs
                )
                n_ready = True
        # --- this step; refine where the relative velocity sweeps the Stribeck range quickly
        nref = 1
        wa = v - va
        wb = v + acc * h_sample - vb
        wlo = min(wa, wb)
        whi = max(wa, wb)
        if wlo < wband and whi > -wband and whi - wlo > dwmax:
            # clipped before the rounding: the tips are not checked yet, and inf must not reach it
            nref = max(1, math.ceil(min((whi - wlo) / dwmax, float(_EXPMID_MAX_REFINE))))
        nsub = substeps * nref
        nsub_total += nsub
        done = False
        go_on = False  # Newton goes on from the lagged guess: its next iterate and bracket
        go_vm = go_rlo = go_rhi = 0.0
        go_lo = -math.inf
        go_hi = math.inf
        if nsub == 1 and ready:
            # the general kernel's first Newton iterate, at the guess evaluated last iteration
            imp = b0 + b1 * z
            dimp = d0 + d1 * z
            zn = a0 + a1 * z
            r = (g_vm - v) + hm * imp
            dr = 1.0 + hm * dimp
            nev += 1
            if abs(r) <= 1e-13 * (abs(v) + vs):
                done = True
            else:
                vn = g_vm - r / dr if dr > 0.0 else g_vm - r
                crossed = (g_vm - g_bt) * (vn - g_bt) < 0.0
                if crossed:  # never step over the kink of |w|
                    vn = g_bt
                dv = vn - g_vm
                if not crossed and dr > 0.0 and abs(dv) <= accept:
                    imp += dimp * dv
                    zn += (c0 + c1 * z) * dv
                    done = True
                else:  # not good enough: Newton goes on from this step, the guess an end
                    if r > 0.0:
                        go_hi = g_vm
                        go_rhi = r
                    else:
                        go_lo = g_vm
                        go_rlo = r
                    go_vm, go_rlo, go_rhi, _ = safeguard(
                        vn, go_lo, go_hi, go_rlo, go_rhi, r, dr, 0, 1e-13 * (abs(v) + vs)
                    )
                    go_on = True
            if done:
                vnew = v - imp * im
                s += tm1 * (v + vnew)
                acc = (vnew - v) * ih
                v = vnew
                z = zn
                now_stuck = not abs(v - vb) >= vtol
                if now_stuck != stuck:
                    if nrec < cap:
                        ev_t[nrec] = (k + 1) * h_sample
                        ev_stick[nrec] = now_stuck
                    nrec += 1
                    stuck = now_stuck
        if not done:
            d = (p[k + 1] - p[k]) * ih
            c2 = 2.0 * (3.0 * d - 2.0 * va - vb) * ih  # v_tip = va + t (c2 + c3 t)
            c3 = 3.0 * (va + vb - 2.0 * d) * ih * ih
            hh = h_sample / nsub
            ihh = 1.0 / hh
            for q in range(nsub):
                tm = (q + 0.5) * hh
                if nsub == 1:
                    bt = tip_midpoint(p[k], p[k + 1], va, vb, ih)
                else:
                    bt = va + tm * (c2 + c3 * tm)  # COUPLING
                # --- solve r(vm) = vm - v + imp(vm) / (2 m) = 0
                vm = go_vm if go_on else v + 0.5 * acc * hh
                lo = go_lo
                hi = go_hi
                rlo = go_rlo
                rhi = go_rhi
                side = 0
                rtol = 1e-13 * (abs(v) + vs)
                imp = 0.0
                zn = z
                for _ in range(60):
                    w = vm - bt
                    zn, dzn, imp, dimp = _bristle_substep(z, w, hh, fc, dfs, s0, s1, s2, ivs)
                    r = (vm - v) + hm * imp
                    dr = 1.0 + hm * dimp
                    nev += 1
                    if abs(r) <= rtol:
                        break
                    if r > 0.0:
                        hi = vm
                        rhi = r
                        if w == 0.0:  # the derivative for w -> 0- is larger: the root is below
                            dr += hm * (2.0 * s0 * z * hh * (0.5 * s0 * hh + s1) / (fc + dfs))
                    else:
                        lo = vm
                        rlo = r
                    vn = vm - r / dr if dr > 0.0 else vm - r
                    crossed = (vm - bt) * (vn - bt) < 0.0  # never step over the kink of |w|
                    if crossed:
                        vn = bt
                    dv = vn - vm
                    if not crossed and dr > 0.0 and abs(dv) <= accept:
                        # small correction: first order in dv is exact to O(dv²)
                        imp += dimp * dv
                        zn += dzn * dv
                        break
                    vn, rlo, rhi, side = safeguard(vn, lo, hi, rlo, rhi, r, dr, side, rtol)
                    if hi - lo <= rtol:
                        break
                    vm = vn
                vnew = v - imp * im
                s += 0.5 * hh * (v + vnew)
                acc = (vnew - v) * ihh
                v = vnew
                z = zn
                t2 = (q + 1) * hh
                bt = vb if q == nsub - 1 else va + t2 * (c2 + c3 * t2)
                now_stuck = not abs(v - bt) >= vtol
                if now_stuck != stuck:
                    if nrec < cap:
                        ev_t[nrec] = (k + t2 * ih) * h_sample
                        ev_stick[nrec] = now_stuck
                    nrec += 1
                    stuck = now_stuck
        vk3 = vk2
        vk2 = vk1
        vk1 = vk
        ready = n_ready
        g_vm, g_bt = n_vm, n_bt
        a0, a1, b0, b1, c0, c1, d0, d1 = na0, na1, nb0, nb1, nc0, nc1, nd0, nd1
        out_s[k + 1] = s
        out_v[k + 1] = v
        out_f[k + 1] = z
        out_stick[k + 1] = stuck
        if not abs(v) <= DBL_MAX:  # NaN or inf: from here on the record is NaN (a non-finite
            for j in range(k + 2, n):  # tip is refused after the second pass): stop here
                out_s[j] = out_v[j] = out_f[j] = math.nan
                out_stick[j] = False
            break
    finite_p = finite_v = True
    for k in range(n):  # the second pass: check the tips, friction force, times, body units
        finite_p &= abs(p[k]) <= DBL_MAX
        finite_v &= abs(vt[k]) <= DBL_MAX
        w = out_v[k] - vt[k]
        zk = out_f[k]
        lam, _ = _lugre_rate_fast(w, fc, dfs, s0, ivs)
        out_f[k] = 0.0 - (s0 * zk + s1 * (w - lam * zk) + s2 * w)
        time_and_body_units_at(k, h_sample, lever, t, out_s, out_v)
    stats[0] = nsub_total
    stats[1] = nev
    if not finite_p:
        return -1
    if not finite_v:
        return -2
    return nrec


def expmid_substeps(friction: LuGre, device: Body, h: float, substeps: int | None) -> int:
    """Substeps per sample for ``"expmid"``: resolve the contact resonance and bristle damping.

    The scheme is A-stable on the linearised stuck contact (a spring ``sigma0 n`` with damping
    ``(sigma1 + sigma2) n`` on ``m_eff``), so the limit is accuracy: by default both
    ``omega_c h`` (``omega_c = sqrt(sigma0 n / m_eff)``) and ``(sigma1 + sigma2) n h / m_eff`` are
    kept <= 0.1. An explicit count with either above 2 is refused (the midpoint rule then maps
    the resonance far off and turns the damped decay into a sign-alternating one).
    """
    n_act = device.n_actuators
    m = device.effective_mass_kg
    omega = math.sqrt(friction.sigma0_n_per_m * n_act / m)
    damp = (friction.sigma1_n_s_per_m + friction.sigma2_n_s_per_m) * n_act / m
    if substeps is None:
        need = max(omega * h, damp * h) / _EXPMID_RESOLVE
        return max(1, math.ceil(need * (1.0 - 1e-12)))
    k = count("substeps", substeps, "use e.g. 4, or None for the default")
    worst = max(omega * h, damp * h) / k
    if worst > _EXPMID_LIMIT:
        least = math.ceil(max(omega * h, damp * h) / _EXPMID_LIMIT)
        raise StickslipError(
            f"substeps={k} is too coarse for scheme='expmid' with these contact parameters "
            f"(omega_c h = {omega * h / k:.2g}, (sigma1 + sigma2) h / m_eff = {damp * h / k:.2g}, "
            f"limit {_EXPMID_LIMIT:g}); use substeps >= {least} or None for the default"
        )
    return k
