"""LuGre friction: the device kernels of the two LuGre schemes.

* ``"sdirk2"`` -- LuGre friction: the two-stage, stiffly accurate, L-stable SDIRK method of
  order 2 (``gamma = 1 - 1/sqrt(2)``) on ``(v, z_1..z_n)``; each stage is solved by Newton on
  the velocity with every bristle state eliminated exactly (the stage equation is linear in
  ``z_i`` for given velocity), safeguarded by bisection. Order 2 in the substep ``h`` away from
  the kinks of ``|v_rel|``.
* ``"expmid"`` -- LuGre friction, the default: an exponential midpoint rule, much cheaper than
  ``"sdirk2"`` at comparable accuracy (``benchmarks/bench_sweep.py`` measures both). Over a
  substep ``h`` the unknown is the midpoint velocity ``v_m = (v_n + v_n+1) / 2``; with the
  relative velocity frozen at ``w_i = v_m - v_tip,i(t_n + h/2)`` each bristle equation
  ``z' = w - lam(w) z`` (``lam = sigma0 |w| / g(w)``) is linear and is advanced exactly,
  ``z(h) = e^(-x) z_n + w h phi_1(-x)`` with ``x = lam h`` and ``phi_k`` evaluated without
  cancellation as ``x -> 0`` (where ``z' -> w``), and the body takes the exact impulse of that
  bristle motion, ``m_eff (v_n+1 - v_n) = -sum_i [sigma0 int z_i + sigma1 (z_i(h) - z_i,n) +
  sigma2 w_i h]`` with ``int z = h z_n phi_1(-x) + w h² phi_2(-x)``. The scalar equation for
  ``v_m`` is solved by safeguarded Newton (one evaluation of the bristle flow per substep
  almost always: a correction below ``1e-3 v_s`` is applied to first order). Its first guess
  is the cubic extrapolation of the body velocity at the four samples before the step's start
  (known a step early, so the compiled kernel evaluates the flow there while it finishes the
  previous step; most steps take the first-order correction there, Newton goes on from there
  when it does not); this needs one substep per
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

The ``"expmid"`` kernel has one source, compiled twice: for any number of contacts and for
one (identical actuators lumped into one contact), where every per-contact loop has a single
pass the compiler unrolls.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

from .._errors import StickslipError
from .arguments import BodyConstants, Record, Start, Tips
from .bodies import Body
from .checks import count
from .friction import LuGre
from .numerics import (
    DBL_MAX,
    hermite,
    normal_ratio_at,
    safeguard,
    time_and_body_units_at,
    tip_midpoint,
)

__all__ = [
    "EXPMID_CONTACT",
    "ExpmidWork",
    "LuGreLaw",
    "SdirkWork",
    "expmid_kernel",
    "expmid_kernel_single",
    "expmid_substeps",
    "lugre_rate",
    "sdirk2_kernel",
]

_LUGRE_STICK_FRACTION = 0.1  # LuGre "stick" diagnostic: |v_rel| < 10 % of the Stribeck velocity
# "expmid" scheme (LuGre): see the module docstring
_EXPMID_THETA = 0.25  # near the Stribeck range a substep sweeps |v_rel| by at most this * v_s
_EXPMID_KAPPA = 6.0  # "near": |v_rel| < 6 v_s; beyond, exp(-(v/v_s)²) < 3e-16 and g(v) = F_C
_EXPMID_MAX_REFINE = 32  # cap on that refinement (a factor on the substeps of a sample interval)
_EXPMID_RESOLVE = 0.1  # default substeps: omega_c h and (sigma1 + sigma2) h / m_eff <= this
# explicit substeps with omega_c h or (sigma1 + sigma2) h / m_eff above this: refused
_EXPMID_LIMIT = 2.0
_EXPMID_ACCEPT = 1e-3  # Newton corrections below this * v_s are applied to first order
# lagged prediction of an unrefined sample's midpoint velocity v(t_k + h/2): the cubic through
# the body velocity at t_k-1 .. t_k-4 (known a step early, so that the kernel can evaluate the
# bristle flow there while it is still finishing the previous step)
_LAG_1, _LAG_2, _LAG_3, _LAG_4 = 6.5625, -11.8125, 8.4375, -2.1875


class LuGreLaw(NamedTuple):
    """LuGre at one contact, in forces (what the kernels take; see :class:`~stickslip.LuGre`)."""

    f_kinetic_n: float  # Coulomb level F_C = mu_kinetic N (N)
    f_static_n: float  # static level F_S = mu_static N (N)
    sigma0_n_per_m: float
    sigma1_n_s_per_m: float
    sigma2_n_s_per_m: float
    stribeck_velocity_m_per_s: float


class SdirkWork(NamedTuple):
    """The state and per-contact scratch of :func:`sdirk2_kernel` (each ``(n_contacts,)``)."""

    bristle_m: NDArray[np.float64]  # the bristle states: initial on entry, final on return
    tip_velocity: NDArray[np.float64]  # v_tip = c1 + t (2 c2 + 3 c3 t) on a sample interval
    tip_c2: NDArray[np.float64]
    tip_c3: NDArray[np.float64]
    stage_tip_velocity: NDArray[np.float64]
    stage_base: NDArray[np.float64]
    stage_bristle_m: NDArray[np.float64]
    f_kinetic_n: NDArray[np.float64]  # F_C and F_S of each contact at the stage's time
    f_static_n: NDArray[np.float64]

    @classmethod
    def empty(cls, bristle_m: NDArray[np.float64]) -> SdirkWork:
        nc = bristle_m.size
        tip_velocity, tip_c2, tip_c3, stage_tip, stage_base, stage_bristle, fk, fs = (
            np.empty(nc) for _ in range(8)
        )
        return cls(
            bristle_m, tip_velocity, tip_c2, tip_c3, stage_tip, stage_base, stage_bristle, fk, fs
        )


EXPMID_CONTACT = np.dtype(
    [
        ("bristle_m", np.float64),  # z: the state (at the step's start, then its substeps)
        ("trial_bristle_m", np.float64),  # z at the end of the substep, at the Newton iterate
        ("trial_dbristle_s", np.float64),  # its derivative in the iterate
        ("tip_midpoint", np.float64),  # tip velocity at the substep's midpoint
        ("tip_c2", np.float64),  # v_tip = v_k + t (c2 + c3 t) on the sample interval
        ("tip_c3", np.float64),
        ("guess_bristle_m", np.float64),  # z at the end of the next step, at its lagged guess
        ("guess_dbristle_s", np.float64),  # and its derivative in the guess
        ("flow_a0", np.float64),  # _bristle_affine at the next step's lagged guess
        ("flow_a1", np.float64),
        ("flow_b0", np.float64),
        ("flow_b1", np.float64),
        ("flow_c0", np.float64),
        ("flow_c1", np.float64),
        ("flow_d0", np.float64),
        ("flow_d1", np.float64),
        ("f_kinetic_n", np.float64),  # F_C and F_S - F_C at the substep's midpoint (a varying
        ("f_stribeck_n", np.float64),  # normal force only)
    ]
)
"""The per-contact state and scratch of the ``"expmid"`` kernels: one record per contact, so
that a kernel reaches all of a contact's numbers from one base address."""


class ExpmidWork(NamedTuple):
    """The state and scratch of the ``"expmid"`` kernels.

    ``contacts`` holds each contact's bristle state (initial on entry, final on return) and
    scratch (:data:`EXPMID_CONTACT`). ``bristle_record_m`` gets every contact's bristle state at
    every sample; the kernel turns it into the friction force in its last pass. For one contact
    it may be ``record.friction_force_n`` itself, as a ``(1, n_samples)`` view.
    """

    contacts: NDArray[np.void]  # (n_contacts,) of EXPMID_CONTACT
    bristle_record_m: NDArray[np.float64]  # (n_contacts, n_samples)
    counts: NDArray[np.int64]  # (2,): substeps taken, bristle-flow evaluations

    @classmethod
    def empty(
        cls, bristle_m: NDArray[np.float64], bristle_record_m: NDArray[np.float64]
    ) -> ExpmidWork:
        contacts = np.zeros(bristle_m.size, dtype=EXPMID_CONTACT)
        contacts["bristle_m"] = bristle_m
        return cls(contacts, bristle_record_m, np.zeros(2, dtype=np.int64))


# =============================================================================================
# "sdirk2"
# =============================================================================================


@numba.njit(cache=True, inline="always")
def lugre_rate(
    v: float, f_kinetic_n: float, f_static_n: float, sigma0: float, stribeck_velocity: float
) -> tuple[float, float]:
    """Return ``(lam, dlam_dv)``: ``lam = sigma0 |v| / g(v)`` (1/s) and its derivative (1/m).

    ``g(v) = F_C + (F_S - F_C) exp(-(v / v_s)²)`` with ``F_C = f_kinetic_n``,
    ``F_S = f_static_n`` (N), ``sigma0`` in N/m and ``v_s = stribeck_velocity`` in m/s. The
    bristle equation is ``dz/dt = v - lam * z``. At ``v == 0`` the derivative for ``v -> 0+`` is
    returned (``lam`` has a kink there).
    """
    fc, vs = f_kinetic_n, stribeck_velocity
    r = v / vs
    e = math.exp(-r * r)
    g = fc + (f_static_n - fc) * e
    dg = (f_static_n - fc) * e * (-2.0 * r / vs)
    av = abs(v)
    sg = 1.0 if v >= 0.0 else -1.0
    lam = sigma0 * av / g
    dlam = sigma0 * (sg * g - av * dg) / (g * g)
    return lam, dlam


@numba.njit(cache=True)
def _lugre_stage(
    bv: float,
    bz: NDArray[np.float64],
    bt: NDArray[np.float64],
    gh: float,
    vguess: float,
    m: float,
    law: LuGreLaw,
    zout: NDArray[np.float64],
    f_kin: NDArray[np.float64],
    f_sta: NDArray[np.float64],
) -> float:
    """Solve ``v = bv + gh f_v``, ``z_i = bz_i + gh f_z,i`` at tip velocities ``bt``.

    For a given ``v`` every ``z_i`` follows in closed form (the stage equation is linear in
    ``z_i``), leaving one increasing scalar equation ``r(v) = 0`` with kinks at ``v = bt_i``.
    Newton with one-sided derivatives at the kinks, never stepping over a kink, safeguarded by
    the Illinois false-position method on the bracket found so far. ``f_kin``, ``f_sta``: each
    contact's friction levels at the stage's time.
    """
    vs = law.stribeck_velocity_m_per_s
    sigma0, sigma1, sigma2 = law.sigma0_n_per_m, law.sigma1_n_s_per_m, law.sigma2_n_s_per_m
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
            lam, dlam = lugre_rate(w, f_kin[i], f_sta[i], sigma0, vs)
            den = 1.0 + gh * lam
            zi = (bz[i] + gh * w) / den
            dzi = gh * (1.0 - zi * dlam) / den
            zdot = w - lam * zi
            dzdot = 1.0 - dlam * zi - lam * dzi
            r += gh / m * (sigma0 * zi + sigma1 * zdot + sigma2 * w)
            dr += gh / m * (sigma0 * dzi + sigma1 * dzdot + sigma2)
            if w == 0.0:  # derivative for w -> 0- differs by this amount
                kink += gh / m * 2.0 * zi * dlam * (sigma0 * gh + sigma1)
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
        lam, _ = lugre_rate(w, f_kin[i], f_sta[i], sigma0, vs)
        zout[i] = (bz[i] + gh * w) / (1.0 + gh * lam)
    return v


@numba.njit(cache=True)
def sdirk2_kernel(
    tips: Tips,
    body: BodyConstants,
    start: Start,
    law: LuGreLaw,
    substeps: int,
    record: Record,
    work: SdirkWork,
) -> int:
    """SDIRK2 (L-stable, order 2) for ``(v, z_i)`` with trapezoid-consistent position update.

    Returns the number of stick/slip transitions (may exceed the record's capacity). A varying
    normal force (``tips.normal_ratio``) scales each contact's friction levels at each stage's
    time.
    """
    p, vt, h_sample = tips.position_m, tips.velocity_m_per_s, tips.sample_interval_s
    nr = tips.normal_ratio
    m = body.effective_mass_kg
    f_kin, f_sta, vs = law.f_kinetic_n, law.f_static_n, law.stribeck_velocity_m_per_s
    sigma0, sigma1, sigma2 = law.sigma0_n_per_m, law.sigma1_n_s_per_m, law.sigma2_n_s_per_m
    out_s, out_v, out_f, out_stick = (
        record.position,
        record.velocity,
        record.friction_force_n,
        record.stick,
    )
    ev_t, ev_stick = record.transition_t_s, record.transition_to_stick
    z, cc1, cc2, cc3 = work.bristle_m, work.tip_velocity, work.tip_c2, work.tip_c3
    bt, bz, z1 = work.stage_tip_velocity, work.stage_base, work.stage_bristle_m
    fka, fsa = work.f_kinetic_n, work.f_static_n
    nc, n = p.shape
    h = h_sample / substeps
    gam = 1.0 - 1.0 / math.sqrt(2.0)
    gh = gam * h
    vtol = _LUGRE_STICK_FRACTION * vs
    cap = ev_t.size
    nrec = 0
    s = start.position_m
    v = start.velocity_m_per_s

    stuck = True
    f = 0.0
    for i in range(nc):
        w = v - vt[i, 0]
        if abs(w) >= vtol:
            stuck = False
        ri = normal_ratio_at(nr, i, 0, 0.0)
        lam, _ = lugre_rate(w, f_kin * ri, f_sta * ri, sigma0, vs)
        f -= sigma0 * z[i] + sigma1 * (w - lam * z[i]) + sigma2 * w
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
                ri = normal_ratio_at(nr, i, k, t1 / h_sample)
                fka[i] = f_kin * ri
                fsa[i] = f_sta * ri
            v1 = _lugre_stage(v, z, bt, gh, v, m, law, z1, fka, fsa)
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
                ri = normal_ratio_at(nr, i, k, t2 / h_sample)
                fka[i] = f_kin * ri
                fsa[i] = f_sta * ri
            v2 = _lugre_stage(bv, bz, bt, gh, v + (v1 - v) / gam, m, law, z, fka, fsa)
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
            lam, _ = lugre_rate(w, fka[i], fsa[i], sigma0, vs)
            f -= sigma0 * z[i] + sigma1 * (w - lam * z[i]) + sigma2 * w
        out_s[k + 1] = s
        out_v[k + 1] = v
        out_f[k + 1] = f
        out_stick[k + 1] = stuck
    return nrec


# =============================================================================================
# "expmid": compiled pieces
# =============================================================================================


_EXP_TABLE = np.array([2.0 ** (j / 256.0) for j in range(256)])  # 2**(j/256), j = 0..255
_EXP_SHIFT = 6755399441055744.0  # 1.5 * 2**52: adding it rounds to an integer
_LOG2E = 1.4426950408889634
_LN2_HI = 6.93147180369123816490e-01  # ln 2 in two parts, the first with trailing zero bits
_LN2_LO = 1.90821492927058770002e-10


@numba.njit(cache=True, inline="always")
def _exp_neg(x: float) -> float:
    """``exp(-x)`` for ``x >= 0``, inline (no call, so the kernels keep their registers; what
    that buys is measured in ``benchmarks/bench_sweep.py``).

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
    return (tj + tj * em1) * np.int64(((kk >> 8) + 1023) << 52).view(np.float64)  # 2**(kk // 256)


class _Bristle(NamedTuple):
    """The constants of one contact's bristle flow, as the ``"expmid"`` kernels use them."""

    f_kinetic_n: float  # F_C
    f_stribeck_n: float  # F_S - F_C
    sigma0: float  # N/m
    sigma1: float  # N s/m
    sigma2: float  # N s/m
    inv_stribeck_velocity: float  # 1 / v_s (s/m)


@numba.njit(cache=True, inline="always")
def _bristle_constants(law: LuGreLaw) -> _Bristle:
    return _Bristle(
        law.f_kinetic_n,
        law.f_static_n - law.f_kinetic_n,
        law.sigma0_n_per_m,
        law.sigma1_n_s_per_m,
        law.sigma2_n_s_per_m,
        1.0 / law.stribeck_velocity_m_per_s,
    )


@numba.njit(cache=True, inline="always")
def _scaled(br: _Bristle, ratio: float) -> _Bristle:
    """The bristle constants under ``ratio`` times the static normal force."""
    return _Bristle(
        br.f_kinetic_n * ratio,
        br.f_stribeck_n * ratio,
        br.sigma0,
        br.sigma1,
        br.sigma2,
        br.inv_stribeck_velocity,
    )


@numba.njit(cache=True, inline="always")
def _lugre_rate_fast(w: float, br: _Bristle) -> tuple[float, float]:
    """:func:`lugre_rate` with ``1 / v_s`` precomputed.

    Returns ``(lam, dlam_dw)``, the derivative for ``w -> 0+`` at 0.
    """
    ivs = br.inv_stribeck_velocity
    sigma0 = br.sigma0
    r = w * ivs
    r2 = r * r
    de = br.f_stribeck_n * _exp_neg(r2)
    ig = 1.0 / (br.f_kinetic_n + de)
    lam = sigma0 * abs(w) * ig
    # d(sigma0 |w| / g)/dw = (sigma0 sign(w) - lam g'(w)) / g, with g'(w) = -2 w de / v_s²
    s0s = sigma0 if w >= 0.0 else -sigma0
    dlam = (s0s + lam * (2.0 * ivs * ivs) * w * de) * ig
    return lam, dlam


@numba.njit(cache=True, inline="always")
def _friction_force(w: float, z: float, br: _Bristle) -> float:
    """The friction force of a contact on the body along ``+``: ``-(sigma0 z + sigma1 z' +
    sigma2 w)`` with ``z' = w - lam(w) z``."""
    lam, _ = _lugre_rate_fast(w, br)
    return 0.0 - (br.sigma0 * z + br.sigma1 * (w - lam * z) + br.sigma2 * w)


@numba.njit(cache=True, inline="always")
def _ephi(x: float) -> tuple[float, float, float, float]:
    """``exp(-x)``, ``phi_1(-x)``, ``phi_2(-x)``, ``phi_3(-x)`` for ``x >= 0``
    (``phi_k(z) = sum_i z^i / (i + k)!``).

    Truncated Taylor series of ``phi_3`` below ``x = 0.1`` (no cancellation as ``x -> 0``, where
    ``phi_k -> 1/k!``), the closed forms from ``exp`` above. ``phi_3`` only enters derivatives.
    """
    if x < 0.1:
        z = -x
        if x < 1e-3:  # truncation x^5 / 7! < 2e-19 (relative to phi_2)
            p3 = (((z * (1.0 / 5040.0) + (1.0 / 720.0)) * z + (1.0 / 120.0)) * z + (1.0 / 24.0)) * z
        else:  # truncation x^9 / 11! < 3e-17
            p3 = (1.0 / 39916800.0) * z + (1.0 / 3628800.0)
            p3 = p3 * z + (1.0 / 362880.0)
            p3 = p3 * z + (1.0 / 40320.0)
            p3 = p3 * z + (1.0 / 5040.0)
            p3 = p3 * z + (1.0 / 720.0)
            p3 = p3 * z + (1.0 / 120.0)
            p3 = (p3 * z + (1.0 / 24.0)) * z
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
    w: float, hh: float, br: _Bristle
) -> tuple[float, float, float, float, float, float, float, float]:
    """One bristle over an ``"expmid"`` substep of length ``hh`` with ``w`` frozen, as affine
    functions of the bristle state ``z`` at the substep's start.

    Returns ``(a0, a1, b0, b1, c0, c1, d0, d1)``: the state at the end ``zn = a0 + a1 z``
    (advanced exactly), the impulse the contact takes from the body over the substep
    ``imp = b0 + b1 z`` (``int sigma0 z + sigma1 z' + sigma2 w``), and their derivatives in
    ``w``, ``dzn = c0 + c1 z`` and ``dimp = d0 + d1 z``. Computed from ``w`` alone, so that a
    kernel can evaluate it before ``z`` is known.
    """
    sigma0, sigma1, sigma2 = br.sigma0, br.sigma1, br.sigma2
    lam, dlam = _lugre_rate_fast(w, br)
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
    b0 = sigma0 * hh * wh * p2 + sigma1 * a0 + sigma2 * wh
    b1 = (sigma0 * hh - sigma1 * x) * p1
    d0 = sigma0 * hh * (hh * p2 - wh * (p2 - 2.0 * p3) * dx) + sigma1 * c0 + sigma2 * hh
    d1 = sigma1 * c1 - sigma0 * hh * q1 * dx
    return a0, e, b0, b1, c0, c1, d0, d1


# =============================================================================================
# "expmid": the kernel
# =============================================================================================


def _make_expmid_kernel(single: bool) -> Any:
    """The ``"expmid"`` kernel, compiled for one contact (``single``: every per-contact loop
    has one pass that the compiler unrolls) or for any number of contacts (one source)."""

    @numba.njit(cache=True, error_model="numpy", fastmath={"contract"})
    def kernel(
        tips: Tips,
        body: BodyConstants,
        start: Start,
        law: LuGreLaw,
        substeps: int,
        record: Record,
        work: ExpmidWork,
    ) -> int:
        """The ``"expmid"`` scheme (the module docstring) for ``(v, z_i)``; returns the number of
        stick/slip transitions (which may exceed the record's capacity), or -1 if a tip
        position is NaN or inf, -2 if a tip velocity is.

        Per substep of length ``hh`` the unknown is the midpoint velocity ``vm``: every bristle
        state is advanced exactly with ``w_i = vm - v_tip,i(t + hh/2)`` frozen, the body takes
        the exact impulse of that bristle motion and ``vm = (v + v_new) / 2`` closes the scalar
        equation, solved by safeguarded Newton. An unrefined sample starts from the lagged
        prediction of its ``vm`` (``_LAG_*``): the bristle flows there are evaluated one step
        early, as :func:`_bristle_affine` of bristle states not yet known, so that their long
        chain (two exponentials, two divisions) overlaps the previous step, and a step that
        takes the first-order correction there costs a few multiply-adds and one division on
        its critical path. Newton goes on from there (its step and bracket) when that guess is
        not good enough; other steps (refined ones, the first four samples, more than one
        substep per sample) start from the velocity extrapolated from the last substep.

        The tips are not checked beforehand: on a NaN or inf the integration stops where the
        body velocity turns NaN or inf (within a step or two of the first bad sample) and fills
        the rest of the record with NaN; before that nothing depends on the tips being finite
        (every loop is bounded, the refinement is clipped before it is rounded, ``_exp_neg``
        maps NaN to 0). The last pass checks them and finishes the record: the friction force
        from the recorded bristle states, the sample times, the body units.
        """
        p, vt, h_sample = tips.position_m, tips.velocity_m_per_s, tips.sample_interval_s
        nrat = tips.normal_ratio
        varying = nrat.shape[1] > 0  # a varying normal force scales F_C, F_S - F_C per contact
        nc = 1 if single else p.shape[0]
        n = p.shape[1]
        m = body.effective_mass_kg
        lever = body.lever_m
        br = _bristle_constants(law)
        vs = law.stribeck_velocity_m_per_s
        out_t, out_s, out_v = record.t_s, record.position, record.velocity
        out_f, out_stick = record.friction_force_n, record.stick
        ev_t, ev_stick = record.transition_t_s, record.transition_to_stick
        cs, zrec = work.contacts, work.bristle_record_m
        ih = 1.0 / h_sample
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
        s = start.position_m
        v = start.velocity_m_per_s
        acc = 0.0  # body acceleration of the last substep, for the predictor
        vk1 = vk2 = vk3 = v  # the body velocity at the last three samples
        stuck = True
        for i in range(nc):
            if abs(v - vt[i, 0]) >= vtol:
                stuck = False
            zrec[i, 0] = cs[i].bristle_m  # bristle states for now, friction forces at the end
        out_s[0] = s
        out_v[0] = v
        out_stick[0] = stuck
        # the lagged first guess of this step: its midpoint velocity, and its impulse and
        # derivative at the bristle states of the step's start (each contact's end state and
        # its derivative are in guess_bristle_m, guess_dbristle_s)
        ready = False
        g_vm = g_imp = g_dimp = 0.0
        for k in range(n - 1):
            vk = v
            # --- the next step's lagged guess: the bristle flows there, off this step's
            # critical path (completed at this step's end, when the bristle states are known)
            n_ready = False
            n_vm = 0.0
            if substeps == 1 and 3 <= k < n - 2:
                n_vm = _LAG_1 * v + _LAG_2 * vk1 + _LAG_3 * vk2 + _LAG_4 * vk3
                n_ready = True
                for i in range(nc):
                    n_bt = tip_midpoint(p[i, k + 1], p[i, k + 2], vt[i, k + 1], vt[i, k + 2], ih)
                    if n_vm == n_bt:  # on the kink of |w|: no guess
                        n_ready = False
                    bri = _scaled(br, normal_ratio_at(nrat, i, k + 1, 0.5)) if varying else br
                    a0, a1, b0, b1, c0, c1, d0, d1 = _bristle_affine(n_vm - n_bt, h_sample, bri)
                    c = cs[i]
                    c.flow_a0, c.flow_a1, c.flow_b0, c.flow_b1 = a0, a1, b0, b1
                    c.flow_c0, c.flow_c1, c.flow_d0, c.flow_d1 = c0, c1, d0, d1
            # --- this step; refine where a relative velocity sweeps the Stribeck range quickly
            nref = 1
            for i in range(nc):
                wa = v - vt[i, k]
                wb = v + acc * h_sample - vt[i, k + 1]
                wlo = min(wa, wb)
                whi = max(wa, wb)
                if wlo < wband and whi > -wband and whi - wlo > dwmax:
                    # clipped before the rounding: the tips are not checked yet, and inf must
                    # not reach it
                    nr = math.ceil(min((whi - wlo) / dwmax, float(_EXPMID_MAX_REFINE)))
                    nref = max(nref, nr)
            nsub = substeps * nref
            nsub_total += nsub
            go_on = False  # Newton goes on from the lagged guess: its next iterate and bracket
            go_vm = go_rlo = go_rhi = 0.0
            go_lo = -math.inf
            go_hi = math.inf
            fast = False  # this step takes the lagged guess
            corrected = False  # to first order, by dv_fast
            dv_fast = 0.0
            if nsub == 1 and ready:
                # the first Newton iterate, at the lagged guess
                imp = g_imp
                dimp = g_dimp
                r = (g_vm - v) + hm * imp
                dr = 1.0 + hm * dimp
                nev += 1
                rtol = 1e-13 * (abs(v) + vs)
                if abs(r) <= rtol:
                    fast = True
                else:
                    vn = g_vm - r / dr if dr > 0.0 else g_vm - r
                    crossed = False
                    for i in range(nc):  # never step over a kink of |w_i|: stop on it
                        b = tip_midpoint(p[i, k], p[i, k + 1], vt[i, k], vt[i, k + 1], ih)
                        if (g_vm - b) * (vn - b) < 0.0:
                            vn = b
                            crossed = True
                    dv = vn - g_vm
                    if not crossed and dr > 0.0 and abs(dv) <= accept:
                        imp += dimp * dv
                        dv_fast = dv
                        corrected = fast = True
                    else:  # not good enough: Newton goes on from this step, the guess an end
                        if r > 0.0:
                            go_hi = g_vm
                            go_rhi = r
                        else:
                            go_lo = g_vm
                            go_rlo = r
                        go_vm, go_rlo, go_rhi, _ = safeguard(
                            vn, go_lo, go_hi, go_rlo, go_rhi, r, dr, 0, rtol
                        )
                        go_on = True
                if fast:
                    for i in range(nc):  # the new bristle states
                        c = cs[i]
                        if corrected:
                            c.bristle_m = c.guess_bristle_m + c.guess_dbristle_s * dv_fast
                        else:
                            c.bristle_m = c.guess_bristle_m
                    vnew = v - imp * im
                    s += tm1 * (v + vnew)
                    acc = (vnew - v) * ih
                    v = vnew
                    now_stuck = True
                    for i in range(nc):
                        if abs(v - vt[i, k + 1]) >= vtol:
                            now_stuck = False
                    if now_stuck != stuck:
                        if nrec < cap:
                            ev_t[nrec] = (k + 1) * h_sample
                            ev_stick[nrec] = now_stuck
                        nrec += 1
                        stuck = now_stuck
            if not fast:
                if nsub > 1:
                    for i in range(nc):  # v_tip = v_k + t (c2 + c3 t) on the interval
                        c = cs[i]
                        d = (p[i, k + 1] - p[i, k]) * ih
                        va = vt[i, k]
                        vb = vt[i, k + 1]
                        c.tip_c2 = 2.0 * (3.0 * d - 2.0 * va - vb) * ih
                        c.tip_c3 = 3.0 * (va + vb - 2.0 * d) * ih * ih
                hh = h_sample / nsub
                ihh = 1.0 / hh
                for q in range(nsub):
                    tm = (q + 0.5) * hh
                    for i in range(nc):
                        c = cs[i]
                        if nsub == 1:
                            c.tip_midpoint = tip_midpoint(
                                p[i, k], p[i, k + 1], vt[i, k], vt[i, k + 1], ih
                            )
                        else:
                            c.tip_midpoint = vt[i, k] + tm * (c.tip_c2 + c.tip_c3 * tm)  # COUPLING
                        if varying:
                            ri = normal_ratio_at(nrat, i, k, tm * ih)
                            c.f_kinetic_n = br.f_kinetic_n * ri
                            c.f_stribeck_n = br.f_stribeck_n * ri
                    # --- solve r(vm) = vm - v + imp(vm) / (2 m) = 0
                    vm = go_vm if go_on else v + 0.5 * acc * hh
                    lo = go_lo
                    hi = go_hi
                    rlo = go_rlo
                    rhi = go_rhi
                    go_on = False
                    go_lo = -math.inf
                    go_hi = math.inf
                    side = 0
                    rtol = 1e-13 * (abs(v) + vs)
                    imp = 0.0
                    for _ in range(60):
                        imp = dimp = kink = 0.0
                        for i in range(nc):
                            c = cs[i]
                            w = vm - c.tip_midpoint
                            zi = c.bristle_m
                            bri = br
                            if varying:
                                bri = _Bristle(
                                    c.f_kinetic_n,
                                    c.f_stribeck_n,
                                    br.sigma0,
                                    br.sigma1,
                                    br.sigma2,
                                    br.inv_stribeck_velocity,
                                )
                            a0, a1, b0, b1, c0, c1, d0, d1 = _bristle_affine(w, hh, bri)
                            c.trial_bristle_m = a0 + a1 * zi
                            c.trial_dbristle_s = c0 + c1 * zi
                            if i == 0:
                                imp = b0 + b1 * zi
                                dimp = d0 + d1 * zi
                            else:
                                imp += b0 + b1 * zi
                                dimp += d0 + d1 * zi
                            if w == 0.0:  # the derivative for w -> 0- exceeds this one by
                                kink += (
                                    2.0 * br.sigma0 * zi * hh * (0.5 * br.sigma0 * hh + br.sigma1)
                                ) / (bri.f_kinetic_n + bri.f_stribeck_n)
                        r = (vm - v) + hm * imp
                        dr = 1.0 + hm * dimp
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
                            b = cs[i].tip_midpoint
                            if (vm - b) * (vn - b) < 0.0:
                                vn = b
                                crossed = True
                        dv = vn - vm
                        if not crossed and dr > 0.0 and abs(dv) <= accept:
                            # small correction: first order in dv is exact to O(dv²)
                            imp += dimp * dv
                            for i in range(nc):
                                c = cs[i]
                                c.trial_bristle_m += c.trial_dbristle_s * dv
                            break
                        vn, rlo, rhi, side = safeguard(vn, lo, hi, rlo, rhi, r, dr, side, rtol)
                        if hi - lo <= rtol:
                            break
                        vm = vn
                    vnew = v - imp * im
                    s += 0.5 * hh * (v + vnew)
                    acc = (vnew - v) * ihh
                    v = vnew
                    t2 = (q + 1) * hh
                    now_stuck = True
                    for i in range(nc):
                        c = cs[i]
                        c.bristle_m = c.trial_bristle_m
                        if q == nsub - 1:
                            b = vt[i, k + 1]
                        else:
                            b = vt[i, k] + t2 * (c.tip_c2 + c.tip_c3 * t2)
                        if abs(v - b) >= vtol:
                            now_stuck = False
                    if now_stuck != stuck:
                        if nrec < cap:
                            ev_t[nrec] = (k + t2 * ih) * h_sample
                            ev_stick[nrec] = now_stuck
                        nrec += 1
                        stuck = now_stuck
            # record the new bristle states; the next step's lagged guess at them
            n_imp = n_dimp = 0.0
            for i in range(nc):
                c = cs[i]
                zi = c.bristle_m
                zrec[i, k + 1] = zi
                if n_ready:
                    c.guess_bristle_m = c.flow_a0 + c.flow_a1 * zi
                    c.guess_dbristle_s = c.flow_c0 + c.flow_c1 * zi
                    if i == 0:
                        n_imp = c.flow_b0 + c.flow_b1 * zi
                        n_dimp = c.flow_d0 + c.flow_d1 * zi
                    else:
                        n_imp += c.flow_b0 + c.flow_b1 * zi
                        n_dimp += c.flow_d0 + c.flow_d1 * zi
            vk3 = vk2
            vk2 = vk1
            vk1 = vk
            ready = n_ready
            g_vm = n_vm
            g_imp = n_imp
            g_dimp = n_dimp
            out_s[k + 1] = s
            out_v[k + 1] = v
            out_stick[k + 1] = stuck
            if not abs(v) <= DBL_MAX:  # NaN or inf: from here on the record is NaN (a non-
                for j in range(k + 2, n):  # finite tip is refused after the last pass): stop
                    out_s[j] = out_v[j] = math.nan
                    for i in range(nc):
                        zrec[i, j] = math.nan
                    out_stick[j] = False
                break
        # the last pass: check the tips; friction forces, sample times, body units
        finite_p = finite_v = True
        for k in range(n):
            f = 0.0
            for i in range(nc):
                finite_p &= abs(p[i, k]) <= DBL_MAX
                finite_v &= abs(vt[i, k]) <= DBL_MAX
                bri = _scaled(br, normal_ratio_at(nrat, i, k, 0.0)) if varying else br
                fi = _friction_force(out_v[k] - vt[i, k], zrec[i, k], bri)
                f = fi if i == 0 else f + fi
            out_f[k] = f
            time_and_body_units_at(k, h_sample, lever, out_t, out_s, out_v)
        work.counts[0] = nsub_total
        work.counts[1] = nev
        if not finite_p:
            return -1
        if not finite_v:
            return -2
        return nrec

    return kernel


expmid_kernel = _make_expmid_kernel(False)
"""The ``"expmid"`` kernel for any number of contacts."""
expmid_kernel_single = _make_expmid_kernel(True)
"""The ``"expmid"`` kernel compiled for one contact (the lumped identical actuators)."""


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
