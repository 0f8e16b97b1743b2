"""Stick-slip device simulator: a body driven through friction by imposed actuator-tip motion.

Two devices are modelled:

* :class:`RotaryDisk` -- the paper's device (Section II-A, Fig. 2): a glass disk resting on
  steel balls carried by ``n_actuators`` piezo actuators at equal angles (three at 120°), all
  driven with the same voltage. Actuator tip ``i`` moves tangentially by ``x_tip,i(t)`` (m) at
  the contact radius ``R`` (m). With disk angle ``theta`` (rad) and rotational inertia ``J``
  (kg·m²)::

      J theta'' = R * sum_i F_i,      v_rel,i = R theta' - x_tip,i'(t),

  where ``F_i`` is the friction force on the disk at contact ``i`` (opposing ``v_rel,i``). The
  normal force per contact is ``N_i = (m g + preload_n) / n_actuators`` with ``g = 9.81 m/s²``.
* :class:`LinearSlider` -- a mass ``m`` (kg) on one or more actuators: ``m x'' = sum_i F_i``
  with ``v_rel,i = x' - x_tip,i'(t)``.

Internally both are the same problem in *contact coordinates*: ``s = R theta`` (or ``s = x``),
an effective mass ``m_eff = J / R²`` (or ``m``), and ``m_eff s'' = sum_i F_i``.

Actuator coupling: the reaction of friction on the actuators is neglected, as in the paper;
the tip motion is an imposed input (kinematic drive). A compliant actuator would add its own
states driven by ``-F_i``; the place where that coupling would enter is marked
``COUPLING`` in the kernels below (the tip velocity used in each contact law).

Numerical schemes (``scheme`` argument of :func:`simulate_device`):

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

Everything inside the time loop is compiled with numba and allocation-free. Identical actuators
are lumped into one contact carrying the totals; for ``"expmid"`` that single contact runs a
kernel specialised to one contact (scalar state), which agrees with the general per-contact
kernel to rounding.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic
from numpy.typing import ArrayLike, NDArray

from .._device.friction import Coulomb, FrictionModel, LuGre, lugre_rate
from .._errors import StickslipError

__all__ = [
    "G_M_PER_S2",
    "DeviceResult",
    "LinearSlider",
    "RotaryDisk",
    "simulate_device",
]

G_M_PER_S2 = 9.81
"""Gravitational acceleration used for the normal force (m/s²)."""

_MAX_EVENTS_PER_INTERVAL = 16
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
_DBL_MAX = float(np.finfo(np.float64).max)  # |x| <= this: x is neither NaN nor inf
# lagged prediction of an unrefined sample's midpoint velocity v(t_k + h/2): the cubic through
# the body velocity at t_k-1 .. t_k-4 (known a step early, so that the compiled kernel can
# evaluate the bristle flow there while it is still finishing the previous step)
_LAG_1, _LAG_2, _LAG_3, _LAG_4 = 6.5625, -11.8125, 8.4375, -2.1875


# =============================================================================================
# Devices
# =============================================================================================


def _positive(name: str, value: Any, fix: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise StickslipError(f"{name} must be a number, got {value!r}; {fix}") from None
    if not (math.isfinite(x) and x > 0.0):
        raise StickslipError(f"{name} must be finite and > 0, got {value!r}; {fix}")
    return x


def _nonnegative(name: str, value: Any, fix: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise StickslipError(f"{name} must be a number, got {value!r}; {fix}") from None
    if not (math.isfinite(x) and x >= 0.0):
        raise StickslipError(f"{name} must be finite and >= 0, got {value!r}; {fix}")
    return x


def _count(name: str, value: Any, fix: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise StickslipError(f"{name} must be an integer >= 1, got {value!r}; {fix}")
    return int(value)


@dataclass(frozen=True, slots=True)
class RotaryDisk:
    """A disk resting on ``n_actuators`` actuator tips at contact radius ``R`` (the paper's device).

    Args:
        inertia_kg_m2: rotational inertia ``J`` about the axis (kg·m²). A uniform disk of mass
            ``m`` and radius ``a`` has ``J = m a² / 2``.
        contact_radius_m: radius ``R`` of the contact points (m); of the order of 1-2 cm for the
            paper's device.
        mass_kg: disk mass ``m`` (kg); sets the normal force.
        preload_n: extra normal force pressing the disk on the contacts, total over all
            contacts (N); default 0 (the disk rests under its own weight).
        n_actuators: number of actuators (contacts); default 3 (the paper's 120° layout).

    The disk sticks to identical tips while the tip acceleration stays below
    ``mu_s g (R / R_g)² (1 + preload / (m g))`` with ``J = m R_g²``
    (see :meth:`stick_acceleration_limit_m_per_s2`).
    """

    inertia_kg_m2: float
    contact_radius_m: float
    mass_kg: float
    preload_n: float = 0.0
    n_actuators: int = 3

    def __post_init__(self) -> None:
        _positive("inertia_kg_m2", self.inertia_kg_m2, "give J in kg m^2, e.g. 2.5e-5")
        _positive("contact_radius_m", self.contact_radius_m, "give R in metres, e.g. 0.02")
        _positive("mass_kg", self.mass_kg, "give the disk mass in kg, e.g. 0.034")
        _nonnegative("preload_n", self.preload_n, "use 0 for a disk resting under its weight")
        _count("n_actuators", self.n_actuators, "use 3 for the paper's device")

    @classmethod
    def paper_like(cls) -> RotaryDisk:
        """A plausible version of the paper's device (not measured values).

        Glass disk (density 2500 kg/m³) of radius 38 mm and thickness 3 mm: mass 0.0340 kg,
        ``J = m a² / 2 = 2.45e-5 kg·m²`` (radius of gyration 26.9 mm); contacts at
        ``R = 20 mm`` on three actuators; no preload. With ``mu_s = 0.5`` the stick limit is
        about 2.7 m/s² (PHYSICS.md: 2.5-3 m/s²).
        """
        radius, thickness, density = 0.038, 0.003, 2500.0
        mass = density * math.pi * radius**2 * thickness
        return cls(
            inertia_kg_m2=0.5 * mass * radius**2,
            contact_radius_m=0.020,
            mass_kg=mass,
            preload_n=0.0,
            n_actuators=3,
        )

    @property
    def lever_m(self) -> float:
        """Contact displacement per unit of body coordinate: ``R`` (m/rad)."""
        return float(self.contact_radius_m)

    @property
    def effective_mass_kg(self) -> float:
        """Mass seen at the contact radius, ``J / R²`` (kg)."""
        return float(self.inertia_kg_m2) / float(self.contact_radius_m) ** 2

    @property
    def normal_force_n(self) -> float:
        """Total normal force on all contacts, ``m g + preload`` (N)."""
        return float(self.mass_kg) * G_M_PER_S2 + float(self.preload_n)

    @property
    def position_unit(self) -> str:
        return "rad"

    @property
    def velocity_unit(self) -> str:
        return "rad/s"

    def stick_acceleration_limit_m_per_s2(self, friction: FrictionModel | None = None) -> float:
        """Largest tip acceleration (m/s², tangential) the disk follows without slipping.

        ``mu_s (m g + preload) / (J / R²) = mu_s g (R/R_g)² (1 + preload/(m g))`` for identical
        tips; ``friction`` defaults to ``Coulomb()``.
        """
        mu_s = (friction or Coulomb()).mu_static
        return mu_s * self.normal_force_n / self.effective_mass_kg


@dataclass(frozen=True, slots=True)
class LinearSlider:
    """A mass carried by ``n_actuators`` tips moving along one axis.

    Args:
        mass_kg: slider mass ``m`` (kg).
        n_actuators: number of actuators (contacts); default 1.
        preload_n: extra normal force pressing the slider on the contacts, total (N); default 0.

    Stick limit for identical tips: ``mu_s g (1 + preload / (m g))``.
    """

    mass_kg: float
    n_actuators: int = 1
    preload_n: float = 0.0

    def __post_init__(self) -> None:
        _positive("mass_kg", self.mass_kg, "give the slider mass in kg, e.g. 0.01")
        _count("n_actuators", self.n_actuators, "use 1 for a slider on one actuator")
        _nonnegative("preload_n", self.preload_n, "use 0 for a slider resting under its weight")

    @property
    def lever_m(self) -> float:
        """Contact displacement per unit of body coordinate: 1 (m/m)."""
        return 1.0

    @property
    def effective_mass_kg(self) -> float:
        return float(self.mass_kg)

    @property
    def normal_force_n(self) -> float:
        """Total normal force on all contacts, ``m g + preload`` (N)."""
        return float(self.mass_kg) * G_M_PER_S2 + float(self.preload_n)

    @property
    def position_unit(self) -> str:
        return "m"

    @property
    def velocity_unit(self) -> str:
        return "m/s"

    def stick_acceleration_limit_m_per_s2(self, friction: FrictionModel | None = None) -> float:
        """Largest tip acceleration (m/s²) the slider follows without slipping (identical tips)."""
        mu_s = (friction or Coulomb()).mu_static
        return mu_s * self.normal_force_n / self.effective_mass_kg


Device = RotaryDisk | LinearSlider


# =============================================================================================
# Result
# =============================================================================================


def _frozen(a: NDArray[Any]) -> NDArray[Any]:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, slots=True)
class DeviceResult:
    """Body motion sampled at the tip sample times.

    Attributes:
        t_s: sample times (s), ``k / sample_rate_hz``.
        position: body position at ``t_s`` (rad for a disk, m for a slider).
        velocity: body velocity at ``t_s`` (rad/s or m/s).
        position_unit, velocity_unit: ``"rad"``/``"rad/s"`` or ``"m"``/``"m/s"``.
        friction_force_n: total friction force on the body along the positive direction at the
            contacts (N; multiply by ``R`` for the torque on a disk). For Coulomb while stuck it
            is the force needed to follow the tip.
        stick: ``True`` where the body sticks to (at least one) actuator tip at ``t_s``. For
            LuGre this is a diagnostic: ``|v_rel| < 10 %`` of the Stribeck velocity.
        transition_t_s: times (s) at which the body switched between stick and slip; exact for
            the ``"event"`` scheme, at substep resolution otherwise.
        transition_to_stick: ``True`` where that switch was slip -> stick.
        transitions_truncated: ``True`` if more transitions occurred than could be recorded.
        scheme: ``"event"``, ``"timestep"``, ``"sdirk2"`` or ``"expmid"`` (see the module
            docstring).
        period_s: drive period given to :func:`simulate_device` (s), or ``None``.
        cycle_start_s: start time of each complete cycle (s); empty without ``period_s``.
        cycle_step: net advance per complete cycle (rad or m), ``position(t+T) - position(t)``
            with positions at cycle boundaries from cubic Hermite interpolation of the samples.
        cycle_back_slip: backward travel within each cycle, the sum of the decreases of the
            sampled position (rad or m, >= 0; "backward" is the negative direction).
    """

    t_s: NDArray[np.float64]
    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    position_unit: str
    velocity_unit: str
    friction_force_n: NDArray[np.float64]
    stick: NDArray[np.bool_]
    transition_t_s: NDArray[np.float64]
    transition_to_stick: NDArray[np.bool_]
    transitions_truncated: bool
    scheme: str
    period_s: float | None = None
    cycle_start_s: NDArray[np.float64] = field(default_factory=lambda: _frozen(np.empty(0)))
    cycle_step: NDArray[np.float64] = field(default_factory=lambda: _frozen(np.empty(0)))
    cycle_back_slip: NDArray[np.float64] = field(default_factory=lambda: _frozen(np.empty(0)))

    @property
    def n_cycles(self) -> int:
        """Number of complete drive cycles in the record."""
        return int(self.cycle_step.size)

    @property
    def stick_fraction(self) -> float:
        """Fraction of the samples at which the body sticks."""
        return float(np.mean(self.stick))

    def mean_speed(self, steady_cycles: int | None = None) -> float:
        """Mean speed over the last ``steady_cycles`` complete cycles (rad/s or m/s).

        ``None`` uses the last half of the cycles (at least one). Needs ``period_s``.
        """
        if self.period_s is None:
            raise StickslipError("mean_speed needs cycles; pass period_s to simulate_device")
        n = self.n_cycles
        if n == 0:
            raise StickslipError(
                "the record holds no complete cycle; simulate for longer than period_s"
            )
        if steady_cycles is None:
            steady_cycles = max(1, n // 2)
        k = _count("steady_cycles", steady_cycles, f"use 1..{n} (the record has {n} cycles)")
        if k > n:
            raise StickslipError(
                f"steady_cycles={k} exceeds the {n} complete cycles; use 1..{n} or simulate longer"
            )
        return float(np.sum(self.cycle_step[n - k :]) / (k * self.period_s))

    def stick_intervals(self) -> NDArray[np.float64]:
        """Stick intervals as a ``(k, 2)`` array of ``[start, end]`` times (s)."""
        t0, t1 = float(self.t_s[0]), float(self.t_s[-1])
        starts: list[float] = [t0] if bool(self.stick[0]) else []
        ends: list[float] = []
        for t, to_stick in zip(self.transition_t_s, self.transition_to_stick, strict=True):
            if to_stick:
                starts.append(float(t))
            elif starts and len(ends) < len(starts):
                ends.append(float(t))
        if len(ends) < len(starts):
            ends.append(t1)
        return np.column_stack([np.asarray(starts), np.asarray(ends)]).reshape(-1, 2)


# =============================================================================================
# Compiled helpers
# =============================================================================================


@numba.njit(cache=True, inline="always")
def _hermite(p0: float, v0: float, p1: float, v1: float, h: float) -> tuple[float, float]:
    """Return ``(c2, c3)`` of ``x(t) = p0 + v0 t + c2 t² + c3 t³`` on ``[0, h]``."""
    d = (p1 - p0) / h
    c2 = (3.0 * d - 2.0 * v0 - v1) / h
    c3 = (v0 + v1 - 2.0 * d) / (h * h)
    return c2, c3


@numba.njit(cache=True)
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


@numba.njit(cache=True)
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


@numba.njit(cache=True)
def _root(ua: float, b: float, jk: float, lam: float, lo: float, hi: float, deriv: bool) -> float:
    """Root of ``u`` (or of ``u'`` if ``deriv``) on a sign-changing bracket ``[lo, hi]``."""
    u, du, ddu, _ = _seg(lo, ua, b, jk, lam)
    flo = du if deriv else u
    u, du, ddu, _ = _seg(hi, ua, b, jk, lam)
    fhi = du if deriv else u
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
        f = sgn * (du if deriv else u)
        df = sgn * (ddu if deriv else du)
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


@numba.njit(cache=True)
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
        return _root(ua, b, jk, lam, 0.0, rmax, False)
    re = _root(ua, b, jk, lam, 0.0, rmax, True)
    if wp0 < 0.0:  # convex: minimum at re
        ue, _, _, _ = _seg(re, ua, b, jk, lam)
        if sig * ue > 0.0:
            return -1.0
        if w0 <= 0.0:
            return 0.0
        return _root(ua, b, jk, lam, 0.0, re, False)
    # concave: maximum at re
    if w1 > 0.0:
        return -1.0
    return _root(ua, b, jk, lam, re, rmax, False)


@numba.njit(cache=True)
def _coulomb_event_kernel(
    p: NDArray[np.float64],
    vt: NDArray[np.float64],
    h: float,
    m: float,
    fs: float,
    fk: float,
    c: float,
    s0: float,
    v0: float,
    out_s: NDArray[np.float64],
    out_v: NDArray[np.float64],
    out_f: NDArray[np.float64],
    out_stick: NDArray[np.bool_],
    ev_t: NDArray[np.float64],
    ev_stick: NDArray[np.bool_],
) -> int:
    """Exact stick/slip for identical tips; returns the number of transitions (may exceed cap)."""
    n = p.size
    a_s = fs / m
    a_k = fk / m
    lam = c / m
    tol = 1e-12
    cap = ev_t.size
    nrec = 0
    s = s0
    v = v0
    if n >= 2:
        c2, c3 = _hermite(p[0], vt[0], p[1], vt[1], h)
    else:
        c2, c3 = 0.0, 0.0
    u0 = v - vt[0]
    d = 0.0
    sig = 1.0
    if u0 != 0.0:
        stuck = False
        sig = 1.0 if u0 > 0.0 else -1.0
    elif abs(2.0 * c2) <= a_s * (1.0 + tol):
        stuck = True
        d = s - p[0]
    else:
        stuck = False
        sig = -1.0 if c2 > 0.0 else 1.0
    out_s[0] = s
    out_v[0] = v
    out_stick[0] = stuck
    out_f[0] = m * 2.0 * c2 if stuck else -sig * fk - c * u0
    for k in range(n - 1):
        pk = p[k]
        vk = vt[k]
        c2, c3 = _hermite(pk, vk, p[k + 1], vt[k + 1], h)
        jk = 6.0 * c3
        tau = 0.0
        nev = 0
        while True:
            if stuck:
                a_now = 2.0 * c2 + jk * tau
                if abs(a_now) > a_s * (1.0 + tol):
                    tb = tau
                elif jk > 0.0:
                    tb = max(tau, (a_s - 2.0 * c2) / jk)
                elif jk < 0.0:
                    tb = max(tau, (-a_s - 2.0 * c2) / jk)
                else:
                    tb = 2.0 * h
                if tb >= h or nev >= _MAX_EVENTS_PER_INTERVAL:
                    s = p[k + 1] + d
                    v = vt[k + 1]
                    break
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
                b = sig * a_k + aa
                rmax = h - tau
                if nev >= _MAX_EVENTS_PER_INTERVAL:
                    r = -1.0
                else:
                    r = _first_crossing(ua, b, jk, lam, sig, rmax)
                xa = pk + tau * (vk + tau * (c2 + tau * c3))
                if r < 0.0:
                    u, _, _, iu = _seg(rmax, ua, b, jk, lam)
                    s = s + (p[k + 1] - xa) + iu
                    v = vt[k + 1] + u
                    break
                _, _, _, iu = _seg(r, ua, b, jk, lam)
                tau = tau + r
                xb = pk + tau * (vk + tau * (c2 + tau * c3))
                s = s + (xb - xa) + iu
                v = vk + tau * (2.0 * c2 + 3.0 * c3 * tau)
                nev += 1
                aa = 2.0 * c2 + jk * tau
                if abs(aa) <= a_s * (1.0 + tol):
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
            out_f[k + 1] = -sig * fk - c * (v - vt[k + 1])
    return nrec


@numba.njit(cache=True)
def _coulomb_step_kernel(
    p: NDArray[np.float64],
    vt: NDArray[np.float64],
    h_sample: float,
    substeps: int,
    m: float,
    fs: float,
    fk: float,
    c: float,
    s0: float,
    v0: float,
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
) -> int:
    """Moreau-Jean time-stepping for Coulomb contacts with tips ``p[i, :]`` (per-contact fs, fk)."""
    nc, n = p.shape
    h = h_sample / substeps
    mh = m / h
    cap = ev_t.size
    nrec = 0
    s = s0
    v = v0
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
            f -= fk * (1.0 if w > 0.0 else -1.0) + c * w
    out_f[0] = f
    for k in range(n - 1):
        for i in range(nc):
            c2, c3 = _hermite(p[i, k], vt[i, k], p[i, k + 1], vt[i, k + 1], h_sample)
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
                        phi += fk + c * dd
                    elif dd < 0.0:
                        phi += -fk + c * dd
                    else:
                        lsum += fs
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
                            phi += fk + c * dd
                        elif dd < 0.0:
                            phi += -fk + c * dd
                    sj = 1.0 if phi < 0.0 else -1.0  # v+ > bj if Phi(bj) < 0
                    num += -fk * sj + c * bj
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
        vn, rlo, rhi, side = _safeguard(vn, lo, hi, rlo, rhi, r, dr, side, vtol)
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
def _lugre_kernel(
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
            c2, c3 = _hermite(p[i, k], vt[i, k], p[i, k + 1], vt[i, k + 1], h_sample)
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
    """:func:`~stickslip._friction.lugre_rate` with ``1 / v_s`` precomputed.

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


@numba.njit(cache=True, inline="always")
def _tip_midpoint(p0: float, p1: float, v0: float, v1: float, ih: float) -> float:
    """The cubic Hermite tip velocity halfway between two samples ``(p0, v0)``, ``(p1, v1)``
    ``1 / ih`` apart: 3/2 of the secant slope less a quarter of the end velocities."""
    return (p1 - p0) * (1.5 * ih) - 0.25 * (v0 + v1)


@numba.njit(cache=True, inline="always")
def _time_and_body_units_at(
    k: int,
    h: float,
    lever: float,
    t: NDArray[np.float64],
    s: NDArray[np.float64],
    v: NDArray[np.float64],
) -> None:
    """Sample ``k`` of :func:`_times_and_body_units` (``t[k] = k h``, ``s[k]``, ``v[k]`` divided
    by ``lever``), for kernels that finish their record in a pass of their own."""
    t[k] = k * h
    s[k] = s[k] / lever
    v[k] = v[k] / lever


@numba.njit(cache=True, inline="always")
def _safeguard(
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


@numba.njit(cache=True, fastmath={"contract"})
def _expmid_kernel(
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
                    bt[i] = _tip_midpoint(p[i, k], p[i, k + 1], vt[i, k], vt[i, k + 1], ih)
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
                vn, rlo, rhi, side = _safeguard(vn, lo, hi, rlo, rhi, r, dr, side, rtol)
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
def _expmid_kernel_1(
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
    """:func:`_expmid_kernel` for a single contact (``nc == 1``), every quantity a scalar.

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
            n_bt = _tip_midpoint(p[k + 1], p[k + 2], vt[k + 1], vt[k + 2], ih)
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
                    go_vm, go_rlo, go_rhi, _ = _safeguard(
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
                    bt = _tip_midpoint(p[k], p[k + 1], va, vb, ih)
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
                    vn, rlo, rhi, side = _safeguard(vn, lo, hi, rlo, rhi, r, dr, side, rtol)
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
        if not abs(v) <= _DBL_MAX:  # NaN or inf: from here on the record is NaN (a non-finite
            for j in range(k + 2, n):  # tip is refused after the second pass): stop here
                out_s[j] = out_v[j] = out_f[j] = math.nan
                out_stick[j] = False
            break
    finite_p = finite_v = True
    for k in range(n):  # the second pass: check the tips, friction force, times, body units
        finite_p &= abs(p[k]) <= _DBL_MAX
        finite_v &= abs(vt[k]) <= _DBL_MAX
        w = out_v[k] - vt[k]
        zk = out_f[k]
        lam, _ = _lugre_rate_fast(w, fc, dfs, s0, ivs)
        out_f[k] = 0.0 - (s0 * zk + s1 * (w - lam * zk) + s2 * w)
        _time_and_body_units_at(k, h_sample, lever, t, out_s, out_v)
    stats[0] = nsub_total
    stats[1] = nev
    if not finite_p:
        return -1
    if not finite_v:
        return -2
    return nrec


# =============================================================================================
# Cycle metrics and entry point
# =============================================================================================


def _cycle_metrics(
    t: NDArray[np.float64], x: NDArray[np.float64], v: NDArray[np.float64], period: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Start time, net step and backward travel of each complete cycle of the record."""
    n_cycles = math.floor((t[-1] - t[0]) / period * (1.0 + 1e-12) + 1e-9)
    if n_cycles < 1 or t.size < 2:
        e = np.empty(0)
        return e, e, e
    tb = t[0] + period * np.arange(n_cycles + 1)
    tb[-1] = min(tb[-1], t[-1])
    step = np.empty(n_cycles)
    back = np.empty(n_cycles)
    _cycle_kernel(t, x, v, tb, step, back)
    return tb[:-1], step, back


@numba.njit(cache=True)
def _cycle_kernel(
    t: NDArray[np.float64],
    x: NDArray[np.float64],
    v: NDArray[np.float64],
    tb: NDArray[np.float64],
    step: NDArray[np.float64],
    back: NDArray[np.float64],
) -> None:
    """Per cycle between the boundaries ``tb`` (sorted, within ``[t[0], t[-1]]``, ``t``
    uniform): the net step ``step[j] = xb[j + 1] - xb[j]`` and the backward travel ``back[j]``.

    ``xb`` are the positions at the boundaries, from the cubic Hermite interpolant of the
    samples ``(t, x, v)``. The backward travel of a cycle is the sum of the decreases of the
    samples merged with its two boundary points in time order (a boundary after a sample at
    the same time).
    """
    n = t.size
    nb = tb.size
    h = t[1] - t[0]
    xb = np.empty(nb)
    last = np.empty(nb, dtype=np.int64)  # the last sample at or before each boundary
    for j in range(nb):
        lo = 0
        hi = n
        while lo < hi:  # the first sample after tb[j] (searchsorted side="right")
            mid = (lo + hi) // 2
            if t[mid] <= tb[j]:
                lo = mid + 1
            else:
                hi = mid
        last[j] = max(lo - 1, 0)
        k = min(last[j], n - 2)
        th = (tb[j] - t[k]) / h
        h00 = (1 + 2 * th) * (1 - th) ** 2
        h10 = th * (1 - th) ** 2
        h01 = th**2 * (3 - 2 * th)
        h11 = th**2 * (th - 1)
        xb[j] = h00 * x[k] + h10 * h * v[k] + h01 * x[k + 1] + h11 * h * v[k + 1]
    for j in range(nb - 1):
        step[j] = xb[j + 1] - xb[j]
        a = last[j] + 1  # the cycle's samples: a .. b
        b = last[j + 1]
        if a > b:
            back[j] = max(xb[j] - xb[j + 1], 0.0)
        else:
            back[j] = max(xb[j] - x[a], 0.0) + _decreases(x, a, b) + max(x[b] - xb[j + 1], 0.0)


@numba.njit(cache=True, fastmath={"reassoc", "nsz"})
def _decreases(x: NDArray[np.float64], a: int, b: int) -> float:
    """``sum(max(x[i - 1] - x[i], 0) for i in a + 1 .. b)``, summed in any order (vectorized)."""
    total = 0.0
    for i in range(a + 1, b + 1):
        total += max(x[i - 1] - x[i], 0.0)
    return total


@numba.njit(cache=True)
def _times_and_body_units(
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
        _time_and_body_units_at(k, h, lever, t, s, v)


def _as_tips(a: ArrayLike, name: str, n_act: int) -> NDArray[np.float64]:
    """The tip samples as a C-contiguous ``(rows, n_samples)`` array (NaN/inf not checked:
    :func:`_check_finite`)."""
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None, :]
    elif arr.ndim != 2 or arr.shape[0] != n_act:
        raise StickslipError(
            f"{name} has shape {arr.shape}; give (n_samples,) or (n_actuators={n_act}, n_samples)"
        )
    if arr.shape[1] < 2:
        raise StickslipError(f"{name} has {arr.shape[1]} samples; give at least 2")
    return np.ascontiguousarray(arr)


def _check_finite(arr: NDArray[np.float64], name: str) -> None:
    if not np.isfinite(arr).all():
        raise _not_finite(name)


def _not_finite(name: str) -> StickslipError:
    return StickslipError(f"{name} contains NaN or inf; pass finite tip samples")


def _expmid_substeps(
    friction: LuGre, device: RotaryDisk | LinearSlider, h: float, substeps: int | None
) -> int:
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
    k = _count("substeps", substeps, "use e.g. 4, or None for the default")
    worst = max(omega * h, damp * h) / k
    if worst > _EXPMID_LIMIT:
        least = math.ceil(max(omega * h, damp * h) / _EXPMID_LIMIT)
        raise StickslipError(
            f"substeps={k} is too coarse for scheme='expmid' with these contact parameters "
            f"(omega_c h = {omega * h / k:.2g}, (sigma1 + sigma2) h / m_eff = {damp * h / k:.2g}, "
            f"limit {_EXPMID_LIMIT:g}); use substeps >= {least} or None for the default"
        )
    return k


def simulate_device(
    device: RotaryDisk | LinearSlider,
    tip_position_m: ArrayLike,
    tip_velocity_m_per_s: ArrayLike,
    sample_rate_hz: float,
    *,
    friction: FrictionModel = Coulomb(),  # noqa: B008 (frozen, immutable default)
    substeps: int | None = None,
    period_s: float | None = None,
    initial_position: float = 0.0,
    initial_velocity: float = 0.0,
    scheme: str = "auto",
) -> DeviceResult:
    """Simulate the body of a stick-slip device driven by sampled actuator-tip motion.

    Args:
        device: a :class:`RotaryDisk` or :class:`LinearSlider`.
        tip_position_m: tangential tip displacement (m), shape ``(n_samples,)`` (all actuators
            identical) or ``(n_actuators, n_samples)``.
        tip_velocity_m_per_s: tip velocity (m/s), same shape. Between samples the tip motion is
            the cubic Hermite interpolant of position and velocity.
        sample_rate_hz: tip sample rate (Hz); samples are at ``k / sample_rate_hz``.
        friction: :class:`~stickslip._friction.Coulomb` (default) or
            :class:`~stickslip._friction.LuGre`, same law at every contact.
        substeps: integration substeps per sample interval. Ignored by the exact ``"event"``
            scheme; default 16 for ``"timestep"`` (first order: on the paper device with one
            actuator 5 % off resonance, 60-200 Hz in 10 Hz steps, the settled speed is within
            about 0.3 % of a 256-substep run, against about 1 % with 4 substeps, whose coarser
            stick decisions also left the periodic-orbit map with steps that flagged two points
            unsettled) and 2 for
            ``"sdirk2"`` (second order; at 100 kHz tip samples this resolves the bristle
            dynamics of the defaults).
            For ``"expmid"`` (second order) the default resolves the contact resonance and
            damping (1 at 100 kHz for the default LuGre on the paper-like disk) and it is a
            base count that the scheme refines where a relative velocity sweeps quickly
            through the Stribeck range.
        period_s: drive period (s); enables ``cycle_step``, ``cycle_back_slip`` and
            :meth:`DeviceResult.mean_speed`.
        initial_position: body position at t = 0 (rad or m).
        initial_velocity: body velocity at t = 0 (rad/s or m/s). Coulomb: the body starts stuck
            if this equals the tip velocity (and the tip acceleration is within the stick
            limit). LuGre: the bristles start undeflected (z = 0) if the body moves with the tip,
            otherwise in steady sliding (``z = sign(v_rel) g(v_rel) / sigma0``).
        scheme: ``"auto"`` (``"event"`` for Coulomb with identical tips, ``"timestep"`` for
            Coulomb with differing tips, ``"expmid"`` for LuGre), one of those names, or
            ``"sdirk2"`` (LuGre, L-stable SDIRK; about 10x slower than ``"expmid"``).

    Returns:
        A :class:`DeviceResult`. The reaction of friction on the actuators is neglected: the
        tip motion is an imposed input.
    """
    if not isinstance(device, (RotaryDisk, LinearSlider)):
        raise StickslipError(
            f"device must be a RotaryDisk or LinearSlider, got {type(device).__name__}"
        )
    if not isinstance(friction, (Coulomb, LuGre)):
        raise StickslipError(
            f"friction must be Coulomb(...) or LuGre(...), got {type(friction).__name__}"
        )
    n_act = device.n_actuators
    p = _as_tips(tip_position_m, "tip_position_m", n_act)
    vt = _as_tips(tip_velocity_m_per_s, "tip_velocity_m_per_s", n_act)
    if p.shape != vt.shape:
        raise StickslipError(
            f"tip_position_m {p.shape} and tip_velocity_m_per_s {vt.shape} differ in shape; "
            "give both the same shape"
        )
    identical = p.shape[0] == 1 or (bool(np.all(p == p[:1])) and bool(np.all(vt == vt[:1])))
    # NaN/inf in the tips: refused here, before any other argument, except on the path of the
    # single-contact "expmid" kernel, which checks them in its second pass (one pass less over
    # the record; it stops integrating where the state turns NaN, and the error is the same)
    finished_by_kernel = isinstance(friction, LuGre) and scheme in ("auto", "expmid") and identical
    if not finished_by_kernel:
        _check_finite(p, "tip_position_m")
        _check_finite(vt, "tip_velocity_m_per_s")
    fs_hz = _positive("sample_rate_hz", sample_rate_hz, "give the tip sample rate in Hz")
    if period_s is not None:
        period_s = _positive("period_s", period_s, "give the drive period in seconds or None")
    for name, val in (
        ("initial_position", initial_position),
        ("initial_velocity", initial_velocity),
    ):
        if not math.isfinite(float(val)):
            raise StickslipError(f"{name} must be finite, got {val!r}")
    valid = ("auto", "event", "timestep", "sdirk2", "expmid")
    if scheme not in valid:
        raise StickslipError(f"scheme={scheme!r} is unknown; use one of {valid}")
    if scheme == "auto":
        if isinstance(friction, LuGre):
            scheme = "expmid"
        else:
            scheme = "event" if identical else "timestep"
    if scheme in ("sdirk2", "expmid") and not isinstance(friction, LuGre):
        raise StickslipError(f"scheme={scheme!r} is for LuGre friction; use 'event' or 'timestep'")
    if scheme in ("event", "timestep") and not isinstance(friction, Coulomb):
        raise StickslipError(
            f"scheme={scheme!r} is for Coulomb friction; use 'expmid' or 'sdirk2' for LuGre"
        )
    if scheme == "event" and not identical:
        raise StickslipError("scheme='event' needs identical tips; use 'timestep' or 'auto'")

    n = p.shape[1]
    h = 1.0 / fs_hz
    lever = device.lever_m
    m = device.effective_mass_kg
    n_tot = device.normal_force_n
    if scheme == "expmid":
        assert isinstance(friction, LuGre)
        substeps = _expmid_substeps(friction, device, h, substeps)
    elif substeps is None:
        substeps = {"event": 1, "timestep": 16, "sdirk2": 2}[scheme]
    substeps = _count("substeps", substeps, "use e.g. 4")
    s0 = float(initial_position) * lever
    v0 = float(initial_velocity) * lever
    # an initial velocity equal to a tip velocity up to unit-conversion rounding means "stuck"
    d_v = np.abs(v0 - vt[:, 0])
    j_near = int(np.argmin(d_v))
    if d_v[j_near] <= 1e-12 * max(abs(v0), abs(float(vt[j_near, 0]))):
        v0 = float(vt[j_near, 0])
    out_s = np.empty(n)
    out_v = np.empty(n)
    out_f = np.empty(n)
    out_stick = np.empty(n, dtype=np.bool_)
    t: NDArray[np.float64] = np.empty(n)
    cap = max(64, n // 2 + 64)
    ev_t = np.empty(cap)
    ev_stick = np.empty(cap, dtype=np.bool_)

    if scheme == "event":
        assert isinstance(friction, Coulomb)
        nrec = _coulomb_event_kernel(
            p[0],
            vt[0],
            h,
            m,
            friction.mu_static * n_tot,
            friction.mu_kinetic * n_tot,
            friction.viscous_n_s_per_m * n_act,
            s0,
            v0,
            out_s,
            out_v,
            out_f,
            out_stick,
            ev_t,
            ev_stick,
        )
    else:
        # identical tips collapse into one contact carrying the totals
        nc = 1 if identical else n_act
        pc = p[:1] if identical else p
        vc = vt[:1] if identical else vt
        n_i = n_tot / nc
        scale = n_act / nc
        cc1, cc2, cc3, bt = (np.empty(nc) for _ in range(4))
        if scheme == "timestep":
            assert isinstance(friction, Coulomb)
            nrec = _coulomb_step_kernel(
                pc,
                vc,
                h,
                substeps,
                m,
                friction.mu_static * n_i,
                friction.mu_kinetic * n_i,
                friction.viscous_n_s_per_m * scale,
                s0,
                v0,
                out_s,
                out_v,
                out_f,
                out_stick,
                ev_t,
                ev_stick,
                cc1,
                cc2,
                cc3,
                bt,
            )
        else:
            assert isinstance(friction, LuGre)
            # bristles: undeflected at rest, else steady sliding z = sign(w) g(w) / sigma0
            z = np.zeros(nc)
            fc_i, fs_i = friction.mu_kinetic * n_i, friction.mu_static * n_i
            for i in range(nc):
                w0 = v0 - float(vc[i, 0])
                if w0 != 0.0:
                    r0 = w0 / friction.stribeck_velocity_m_per_s
                    g0 = fc_i + (fs_i - fc_i) * math.exp(-(r0 * r0))  # not **: no OverflowError
                    z[i] = math.copysign(g0, w0) / (friction.sigma0_n_per_m * scale)
            law = (
                friction.mu_kinetic * n_i,
                friction.mu_static * n_i,
                friction.sigma0_n_per_m * scale,
                friction.sigma1_n_s_per_m * scale,
                friction.sigma2_n_s_per_m * scale,
                friction.stribeck_velocity_m_per_s,
            )
            stats = np.zeros(2, dtype=np.int64)
            if finished_by_kernel:
                nrec = _expmid_kernel_1(
                    pc[0], vc[0], h, substeps, m, *law, s0, v0, float(z[0]),
                    out_s, out_v, out_f, out_stick, ev_t, ev_stick, stats, t, lever,
                )  # fmt: skip
                if nrec < 0:
                    raise _not_finite("tip_position_m" if nrec == -1 else "tip_velocity_m_per_s")
            else:
                args = (
                    pc, vc, h, substeps, m, *law, s0, v0, z,
                    out_s, out_v, out_f, out_stick, ev_t, ev_stick,
                    cc1, cc2, cc3, bt, np.empty(nc), np.empty(nc),
                )  # fmt: skip
                if scheme == "expmid":
                    nrec = _expmid_kernel(*args, stats)
                else:
                    nrec = _lugre_kernel(*args)

    if not finished_by_kernel:
        _times_and_body_units(h, lever, t, out_s, out_v)
    pos, vel = out_s, out_v
    kept = min(nrec, cap)
    if period_s is not None:
        c_start, c_step, c_back = _cycle_metrics(t, pos, vel, period_s)
    else:
        c_start = c_step = c_back = np.empty(0)
    return DeviceResult(
        t_s=_frozen(t),
        position=_frozen(pos),
        velocity=_frozen(vel),
        position_unit=device.position_unit,
        velocity_unit=device.velocity_unit,
        friction_force_n=_frozen(out_f),
        stick=_frozen(out_stick),
        transition_t_s=_frozen(ev_t[:kept].copy()),
        transition_to_stick=_frozen(ev_stick[:kept].copy()),
        transitions_truncated=bool(nrec > cap),
        scheme=scheme,
        period_s=period_s,
        cycle_start_s=_frozen(c_start),
        cycle_step=_frozen(c_step),
        cycle_back_slip=_frozen(c_back),
    )
