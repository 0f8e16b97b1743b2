"""Coulomb friction: the device kernels of the two Coulomb schemes.

* ``"event"`` -- Coulomb friction, identical actuators. Within a tip sample interval the tip
  motion is the cubic Hermite interpolant of the sampled position and velocity, so the tip
  acceleration is linear in time and every phase is solved in closed form: while stuck the
  body follows the tip (``s'' = a_tip``) as long as ``m_eff |a_tip| <= mu_s N_total``
  (breakaway located exactly, it is a linear equation); while slipping
  ``m_eff s'' = -mu_k N_total sign(v_rel) - c_total v_rel`` is integrated exactly (phi-functions
  for the viscous term) and the zero crossing of ``v_rel`` is located to machine precision by a
  safeguarded Newton iteration (``v_rel`` is convex or concave on each interval, so every
  crossing is found). At a crossing the body re-sticks if ``m_eff |a_tip| <= mu_s N_total``,
  otherwise it slips the other way. The scheme is exact for the interpolated tip motion; the
  only discretisation error is the Hermite interpolation of the tip (acceleration error
  ``O(H²)``), which makes positions converge with order 2 in the sample interval ``H``.
* ``"timestep"`` -- Coulomb friction, actuators that may differ (a Karnopp-type treatment of
  stiction, written as an implicit Moreau-Jean time-stepping): each substep solves, exactly,
  the one-dimensional inclusion ``m_eff (v+ - v)/h in sum_i F_i(v+ - v_tip,i)`` with each
  contact's force set-valued at zero relative velocity (``|F_i| <= mu_s N_i``) and
  ``-mu_k N_i sign - c v_rel`` otherwise; sticking solutions are preferred (stiction).
  Position uses the trapezoidal rule. First order in the substep ``h``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

from .._jit import inner
from .arguments import BodyConstants, Record, Start, Tips
from .numerics import hermite, normal_piece, normal_ratio_at

__all__ = ["CoulombLaw", "StepWork", "coulomb_event_kernel", "coulomb_step_kernel"]

_MAX_EVENTS_PER_INTERVAL = 16


class CoulombLaw(NamedTuple):
    """Coulomb friction at one contact, in forces (what the kernels take; see
    :class:`~stickslip.Coulomb`)."""

    f_static_n: float  # mu_static N (N)
    f_kinetic_n: float  # mu_kinetic N (N)
    viscous_n_s_per_m: float


class StepWork(NamedTuple):
    """Per-contact scratch of :func:`coulomb_step_kernel` (each ``(n_contacts,)``)."""

    tip_velocity: NDArray[np.float64]  # v_tip = c1 + t (2 c2 + 3 c3 t) on a sample interval
    tip_c2: NDArray[np.float64]
    tip_c3: NDArray[np.float64]
    tip_velocity_end: NDArray[np.float64]  # at the end of the substep
    f_static_n: NDArray[np.float64]  # mu_s N_i at the end of the substep
    f_kinetic_n: NDArray[np.float64]  # mu_k N_i at the end of the substep

    @classmethod
    def empty(cls, n_contacts: int) -> StepWork:
        return cls(*(np.empty(n_contacts) for _ in range(6)))


@inner
def _phi123(z: float) -> tuple[float, float, float]:
    """phi_1, phi_2, phi_3 of ``z`` (z <= 0): ``phi_k(z) = sum_i z^i / (i + k)!``."""
    if abs(z) < 0.5:
        acc = 1.0
        for k in range(19, 3, -1):
            acc = 1.0 + z * acc / k
        p3 = acc / 6.0
        p2 = 0.5 + z * p3
        p1 = 1.0 + z * p2
        return p1, p2, p3
    e = math.expm1(z)
    return e / z, (e - z) / (z * z), (e - z - 0.5 * z * z) / (z * z * z)


@inner
def _seg(r: float, ua: float, b: float, jk: float, lam: float) -> tuple[float, float, float, float]:
    """Relative velocity in a slip phase ``r`` seconds after its start.

    Solves ``u' = -lam u - b - jk r`` from ``u(0) = ua``; returns ``(u, u', u'', int_0^r u)``.
    """
    p1, p2, p3 = _phi123(-lam * r)
    u = ua * math.exp(-lam * r) - b * r * p1 - jk * r * r * p2
    iu = ua * r * p1 - b * r * r * p2 - jk * r * r * r * p3
    du = -lam * u - b - jk * r
    ddu = -lam * du - jk
    return u, du, ddu, iu


@inner
def _root(ua: float, b: float, jk: float, lam: float, lo: float, hi: float, deriv: float) -> float:
    """Root of ``u`` (or of ``u'`` if ``deriv`` > 0) on a sign-changing bracket ``[lo, hi]``.

    ``deriv`` is a float (0.0 or 1.0): numba compiles a function once per value of a literal
    bool or int argument, not of a float."""
    on_du = deriv > 0.0
    u, du, ddu, _ = _seg(lo, ua, b, jk, lam)
    flo = du if on_du else u
    u, du, ddu, _ = _seg(hi, ua, b, jk, lam)
    fhi = du if on_du else u
    if flo == 0.0:
        return lo
    if fhi == 0.0:
        return hi
    if flo > 0.0:  # orient so that f(lo) < 0 < f(hi)
        sgn = -1.0
    else:
        sgn = 1.0
    x = 0.5 * (lo + hi)
    for _ in range(200):
        u, du, ddu, _ = _seg(x, ua, b, jk, lam)
        f = sgn * (du if on_du else u)
        df = sgn * (ddu if on_du else du)
        if f == 0.0:
            return x
        if f < 0.0:
            lo = x
        else:
            hi = x
        if hi - lo <= 4e-16 * hi:
            break
        xn = x - f / df if df != 0.0 else 0.5 * (lo + hi)
        if not (lo < xn < hi):
            xn = 0.5 * (lo + hi)
        if abs(xn - x) <= 1e-16 * hi:
            x = xn
            break
        x = xn
    return x


@inner
def _first_crossing(ua: float, b: float, jk: float, lam: float, sig: float, rmax: float) -> float:
    """First ``r`` in ``[0, rmax]`` where ``w = sig * u`` (>= 0 at r = 0) reaches zero; -1 if none.

    ``u'`` is monotone on the interval (``u''`` has a constant sign), so ``w`` is convex or
    concave and has at most two roots; both shapes are handled.
    """
    w0 = sig * ua
    wp0 = sig * (-lam * ua - b)
    if w0 == 0.0 and wp0 < 0.0 and -wp0 <= 1e-12 * (abs(b) + abs(lam * ua) + 1e-300):
        wp0 = 0.0  # rounding at the onset of slip
    u1, du1, _, _ = _seg(rmax, ua, b, jk, lam)
    w1 = sig * u1
    wp1 = sig * du1
    if wp0 >= 0.0 and wp1 >= 0.0:
        return -1.0
    if wp0 <= 0.0 and wp1 <= 0.0:
        if w1 > 0.0:
            return -1.0
        if w0 <= 0.0:
            return 0.0
        return _root(ua, b, jk, lam, 0.0, rmax, 0.0)
    re = _root(ua, b, jk, lam, 0.0, rmax, 1.0)
    if wp0 < 0.0:  # convex: minimum at re
        ue, _, _, _ = _seg(re, ua, b, jk, lam)
        if sig * ue > 0.0:
            return -1.0
        if w0 <= 0.0:
            return 0.0
        return _root(ua, b, jk, lam, 0.0, re, 0.0)
    # concave: maximum at re
    if w1 > 0.0:
        return -1.0
    return _root(ua, b, jk, lam, re, rmax, 0.0)


@numba.njit(cache=True)
def coulomb_event_kernel(
    tips: Tips, body: BodyConstants, start: Start, law: CoulombLaw, record: Record
) -> int:
    """Exact stick/slip for identical tips (one contact, ``law`` in the totals over the
    actuators); returns the number of transitions (may exceed the record's capacity).

    A varying normal force (``tips.normal_ratio``) scales both friction levels; it is linear
    in time between samples and clipped at 0, so on each piece of it the stick limit and the
    slip force stay linear in time and every phase keeps its closed form; a zero crossing of
    the normal force (lift-off, touchdown) ends a piece.
    """
    p, vt, h = tips.position_m[0], tips.velocity_m_per_s[0], tips.sample_interval_s
    nr = tips.normal_ratio
    varying = nr.shape[1] > 0
    m = body.effective_mass_kg
    fk, c = law.f_kinetic_n, law.viscous_n_s_per_m
    out_s, out_v, out_f, out_stick = (
        record.position,
        record.velocity,
        record.friction_force_n,
        record.stick,
    )
    ev_t, ev_stick = record.transition_t_s, record.transition_to_stick
    n = p.size
    a_s = law.f_static_n / m
    a_k = fk / m
    lam = c / m
    tol = 1e-12
    cap = ev_t.size
    nrec = 0
    s = start.position_m
    v = start.velocity_m_per_s
    if n >= 2:
        c2, c3 = hermite(p[0], vt[0], p[1], vt[1], h)
    else:
        c2, c3 = 0.0, 0.0
    n_start = normal_ratio_at(nr, 0, 0, 0.0)
    u0 = v - vt[0]
    d = 0.0
    sig = 1.0
    if u0 != 0.0:
        stuck = False
        sig = 1.0 if u0 > 0.0 else -1.0
    elif abs(2.0 * c2) <= a_s * n_start * (1.0 + tol):
        stuck = True
        d = s - p[0]
    else:
        stuck = False
        sig = -1.0 if c2 > 0.0 else 1.0
    out_s[0] = s
    out_v[0] = v
    out_stick[0] = stuck
    out_f[0] = m * 2.0 * c2 if stuck else -sig * fk * n_start - c * u0
    na, ns, pend = 1.0, 0.0, h  # the normal-force ratio na + ns tau on [.., pend]
    n0 = n1 = n_end = 1.0
    for k in range(n - 1):
        pk = p[k]
        vk = vt[k]
        c2, c3 = hermite(pk, vk, p[k + 1], vt[k + 1], h)
        jk = 6.0 * c3
        tau = 0.0
        nev = 0
        if varying:
            n0, n1 = nr[0, k], nr[0, k + 1]
            na, ns, pend = normal_piece(n0, n1, h, 0.0)
            n_end = n1 if n1 > 0.0 else 0.0
        while True:
            if stuck:
                a_now = 2.0 * c2 + jk * tau
                lim = a_s * (na + ns * tau)
                if abs(a_now) > lim * (1.0 + tol):
                    tb = tau
                else:
                    tb = 2.0 * h
                    du = jk - a_s * ns  # slope of a_tip - limit
                    if du > 0.0:
                        tb = max(tau, (a_s * na - 2.0 * c2) / du)
                    dl = jk + a_s * ns  # slope of a_tip + limit
                    if dl < 0.0:
                        tb = min(tb, max(tau, (-a_s * na - 2.0 * c2) / dl))
                if nev >= _MAX_EVENTS_PER_INTERVAL or (tb >= pend and pend >= h):
                    s = p[k + 1] + d
                    v = vt[k + 1]
                    break
                if tb >= pend:  # the next piece of the normal force, still stuck
                    tau = pend
                    na, ns, pend = normal_piece(n0, n1, h, tau)
                    continue
                tau = tb
                s = pk + tau * (vk + tau * (c2 + tau * c3)) + d
                v = vk + tau * (2.0 * c2 + 3.0 * c3 * tau)
                a_b = 2.0 * c2 + jk * tau
                sig = -1.0 if a_b > 0.0 else 1.0
                stuck = False
                nev += 1
                if nrec < cap:
                    ev_t[nrec] = (k + tau / h) * h
                    ev_stick[nrec] = False
                nrec += 1
            else:
                # COUPLING: a compliant actuator would make vk, c2, c3 states, not inputs.
                vtip = vk + tau * (2.0 * c2 + 3.0 * c3 * tau)
                ua = v - vtip
                aa = 2.0 * c2 + jk * tau
                b = sig * a_k * (na + ns * tau) + aa
                jb = jk + sig * a_k * ns
                rmax = pend - tau
                if nev >= _MAX_EVENTS_PER_INTERVAL:
                    r = -1.0
                else:
                    r = _first_crossing(ua, b, jb, lam, sig, rmax)
                xa = pk + tau * (vk + tau * (c2 + tau * c3))
                if r < 0.0:
                    u, _, _, iu = _seg(rmax, ua, b, jb, lam)
                    if pend >= h:
                        s = s + (p[k + 1] - xa) + iu
                        v = vt[k + 1] + u
                        break
                    # the next piece of the normal force, still slipping
                    tau = pend
                    xb = pk + tau * (vk + tau * (c2 + tau * c3))
                    s = s + (xb - xa) + iu
                    v = vk + tau * (2.0 * c2 + 3.0 * c3 * tau) + u
                    na, ns, pend = normal_piece(n0, n1, h, tau)
                    continue
                _, _, _, iu = _seg(r, ua, b, jb, lam)
                tau = tau + r
                xb = pk + tau * (vk + tau * (c2 + tau * c3))
                s = s + (xb - xa) + iu
                v = vk + tau * (2.0 * c2 + 3.0 * c3 * tau)
                nev += 1
                aa = 2.0 * c2 + jk * tau
                if abs(aa) <= a_s * (na + ns * tau) * (1.0 + tol):
                    stuck = True
                    d = s - xb
                    if nrec < cap:
                        ev_t[nrec] = (k + tau / h) * h
                        ev_stick[nrec] = True
                    nrec += 1
                else:
                    sig = -1.0 if aa > 0.0 else 1.0
        out_s[k + 1] = s
        out_v[k + 1] = v
        out_stick[k + 1] = stuck
        if stuck:
            out_f[k + 1] = m * (2.0 * c2 + jk * h)
        else:
            out_f[k + 1] = -sig * fk * n_end - c * (v - vt[k + 1])
    return nrec


@numba.njit(cache=True)
def coulomb_step_kernel(
    tips: Tips,
    body: BodyConstants,
    start: Start,
    law: CoulombLaw,
    substeps: int,
    record: Record,
    work: StepWork,
) -> int:
    """Moreau-Jean time-stepping for Coulomb contacts with tips ``p[i, :]`` (``law`` per
    contact); returns the number of transitions (may exceed the record's capacity).

    A varying normal force (``tips.normal_ratio``) scales each contact's friction levels at the
    end of each substep, where the implicit step takes its forces."""
    p, vt, h_sample = tips.position_m, tips.velocity_m_per_s, tips.sample_interval_s
    nr = tips.normal_ratio
    varying = nr.shape[1] > 0
    m = body.effective_mass_kg
    c = law.viscous_n_s_per_m
    out_s, out_v, out_f, out_stick = (
        record.position,
        record.velocity,
        record.friction_force_n,
        record.stick,
    )
    ev_t, ev_stick = record.transition_t_s, record.transition_to_stick
    cc1, cc2, cc3, bt = work.tip_velocity, work.tip_c2, work.tip_c3, work.tip_velocity_end
    fsa, fka = work.f_static_n, work.f_kinetic_n
    nc, n = p.shape
    for i in range(nc):
        r0 = normal_ratio_at(nr, i, 0, 0.0)
        fsa[i] = law.f_static_n * r0
        fka[i] = law.f_kinetic_n * r0
    h = h_sample / substeps
    mh = m / h
    cap = ev_t.size
    nrec = 0
    s = start.position_m
    v = start.velocity_m_per_s
    stuck = False
    for i in range(nc):
        if v == vt[i, 0]:
            stuck = True
    out_s[0] = s
    out_v[0] = v
    out_stick[0] = stuck
    f = 0.0
    for i in range(nc):
        w = v - vt[i, 0]
        if w != 0.0:
            f -= fka[i] * (1.0 if w > 0.0 else -1.0) + c * w
    out_f[0] = f
    for k in range(n - 1):
        for i in range(nc):
            c2, c3 = hermite(p[i, k], vt[i, k], p[i, k + 1], vt[i, k + 1], h_sample)
            cc1[i] = vt[i, k]
            cc2[i] = c2
            cc3[i] = c3
        for q in range(substeps):
            tau = (q + 1) * h
            for i in range(nc):
                if q == substeps - 1:
                    bt[i] = vt[i, k + 1]
                else:
                    bt[i] = cc1[i] + tau * (2.0 * cc2[i] + 3.0 * cc3[i] * tau)  # COUPLING
                if varying:
                    ri = normal_ratio_at(nr, i, k, tau / h_sample)
                    fsa[i] = law.f_static_n * ri
                    fka[i] = law.f_kinetic_n * ri
            # stick solutions: v+ = bt[j] with the set-valued force of the contacts at bt[j]
            best = 0.0
            bestdist = math.inf
            for j in range(nc):
                bj = bt[j]
                phi = mh * (bj - v)
                lsum = 0.0
                for i in range(nc):
                    dd = bj - bt[i]
                    if dd > 0.0:
                        phi += fka[i] + c * dd
                    elif dd < 0.0:
                        phi += -fka[i] + c * dd
                    else:
                        lsum += fsa[i]
                if -lsum <= phi <= lsum:
                    dist = abs(bj - v)
                    if dist < bestdist:
                        bestdist = dist
                        best = bj
            if bestdist < math.inf:
                vnew = best
                now_stuck = True
            else:
                # unique slip solution; the side of every breakpoint is known from phi's sign
                num = mh * v
                den = mh
                for j in range(nc):
                    bj = bt[j]
                    phi = mh * (bj - v)
                    for i in range(nc):
                        dd = bj - bt[i]
                        if dd > 0.0:
                            phi += fka[i] + c * dd
                        elif dd < 0.0:
                            phi += -fka[i] + c * dd
                    sj = 1.0 if phi < 0.0 else -1.0  # v+ > bj if Phi(bj) < 0
                    num += -fka[j] * sj + c * bj
                    den += c
                vnew = num / den
                now_stuck = False
            s += 0.5 * h * (v + vnew)
            f = mh * (vnew - v)
            v = vnew
            if now_stuck != stuck:
                if nrec < cap:
                    ev_t[nrec] = (k + tau / h_sample) * h_sample
                    ev_stick[nrec] = now_stuck
                nrec += 1
                stuck = now_stuck
        out_s[k + 1] = s
        out_v[k + 1] = v
        out_stick[k + 1] = stuck
        out_f[k + 1] = f  # total force of the last substep, m (v+ - v) / h
    return nrec
