"""The default Fig. 8 sweep on the LuGre device: ours against scipy ``solve_ivp`` (LSODA).

Run: ``python benchmarks/bench_sweep.py`` (``make bench`` calls :func:`main`); with ``--coupled``
only the default comparison and the same with the vertical coupling on (issue 14).

The sweep is 18 driving frequencies (30..200 Hz, step 10) x 2 feedforward methods ("dc-gain",
"inverse"), 24 cycles from rest at 100 kHz tip samples (``Drive(steady_state="from-rest")``: a
fixed workload, the same for both integrators), on ``Device(RotaryDisk.paper_like(), LuGre())``.
``stickslip sweep`` itself puts the body on its periodic steady state (a handful of block
simulations per point, :mod:`stickslip._motor.steady`); its end-to-end time is printed last, for
information. Both sides get the same input: the actuator-tip
motion of every point is computed once (timed separately) and handed to

* ours: :func:`~stickslip._device.simulate_device` with its default LuGre scheme ("expmid",
  1 substep per sample plus its own refinement where a relative velocity sweeps the Stribeck
  range) and, for comparison, the "sdirk2" scheme at its default 2 substeps per sample;
* the baseline: ``solve_ivp(method="LSODA")`` on the same ODE, written the way a user would:
  contact coordinate ``s``, velocity ``v`` and one bristle state ``z`` (identical actuators are
  one contact carrying the total normal force, as in ``simulate_device``)::

      w = v - v_tip(t),  g = F_C + (F_S - F_C) exp(-(w / v_s)^2),  z' = w - sigma0 |w| z / g,
      m_eff v' = -(sigma0 z + sigma1 z' + sigma2 w),  s' = v,

  with ``v_tip`` the same cubic Hermite interpolant of the sampled tip position and velocity.
  The mean speed is ``(s(t_b) - s(t_a)) / (t_b - t_a) / R`` over the same last 12 cycles.

Same accuracy: everything is compared with a tight reference (sdirk2 at 64 substeps, itself
checked against LSODA at ``rtol=1e-10``); for each of our schemes the LSODA tolerances are the
cheapest of a small grid whose worst speed error on four points is no larger than that scheme's
there, and the errors of both over the whole sweep are printed. Nothing asserts a time. Both
sides are timed over windows of about the same length (OURS_BLOCK_S, LSODA_REPEATS).

Work against precision: the same comparison with the drive sampled at 50 and 25 kHz
(``Drive(sample_rate_hz=...)``, ours at one substep per sample, ``Drive.substeps``), scored
against the same 100 kHz reference, LSODA again at the cheapest setting as accurate as ours.
LSODA's cost hardly depends on its tolerance, ours falls with the sample count, so the ratio
grows as the accuracy asked for is relaxed; the headline is the default 100 kHz drive.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Any, NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

import stickslip
from stickslip._device.bodies import RotaryDisk
from stickslip._device.friction import LuGre
from stickslip._device.simulate import simulate_device
from stickslip._feedforward.core import METHODS
from stickslip._model.model import ActuatorModel
from stickslip._motor.motor import (
    UM,
    Device,
    Drive,
    motor_speed,
    motor_tips,
    normal_forces,
    tip_motion,
)

sys.path.insert(0, str(Path(__file__).parent))
from _timing import best_of, block_mean

# Micro-optimisations of the "expmid" kernel (stickslip._device.lugre), each kept because it buys
# at least 10 % of "ours" end to end in this benchmark (the 36 points through simulate_device and
# mean_speed, default 100 kHz drive; CPU time of a variant source tree against the shipped one,
# each in its own process, 3-4 alternated runs each, medians):
#   * the inline exp(-x) (_exp_neg) instead of math.exp, whose call spills the kernel's registers:
#     63.4 ms with it, 70.3 ms with math.exp (+11 %), same speeds to 2e-16 rad/s;
#   * the lagged first guess of an unrefined sample, its bristle flows evaluated a step early:
#     63.9 ms with it, 80.8 ms without (+26 %).
# Dropped for buying less: skipping the Stribeck exponential where (w / v_s)² >= 40 (63.9 ms
# without the skip, 67.5 ms with it: 5.6 %; dropping it changed friction forces by <= 1e-15
# relative and the motion not at all).
FREQS_HZ = tuple(range(30, 201, 10))
METHOD_NAMES = ("dc-gain", "inverse")
# our schemes: (scheme, substeps); None is simulate_device's default (1 for "expmid" here)
SCHEMES: tuple[tuple[str, int | None], ...] = (("expmid", None), ("sdirk2", 2))
REF_SCHEME = "sdirk2"
REF_SUBSTEPS = 64  # reference: 32x smaller substeps than sdirk2's default, error ~1000x smaller
# accuracy points: spread over frequency and both methods; (180, "dc-gain") is the point of the
# sweep where our error is largest, (30, "dc-gain") the longest and slowest-moving run
ACCURACY_POINTS = ((30, "dc-gain"), (80, "inverse"), (130, "inverse"), (180, "dc-gain"))
# extrapolation subset, used only if the full LSODA sweep would take too long
EXTRAPOLATION_POINTS = (
    (30, "inverse"),
    (60, "dc-gain"),
    (100, "inverse"),
    (130, "dc-gain"),
    (170, "inverse"),
    (200, "dc-gain"),
)
RTOLS = (1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 1e-8)
MAX_STEPS_IN_SAMPLES = (50, 20, 5, 1)  # LSODA max_step, in tip sample intervals
FULL_SWEEP_BUDGET_S = 180.0
# timing on a shared machine, whose speed drifts over tens of seconds: LSODA's sweep takes a
# few seconds; ours takes ~50 ms, so it is timed as the mean run of a block of back-to-back
# runs lasting about as long (OURS_BLOCK_S). LSODA_REPEATS rounds of (ours' block, LSODA's
# sweeps) are taken in turn, and each side's best round counts: both are timed over windows of
# the same length, at the same times
OURS_BLOCK_S = 4.0
LSODA_REPEATS = 3

Point = tuple[int, str]
_OURS_TIMING = f"mean run of a ~{OURS_BLOCK_S:g} s block"


class Case(NamedTuple):
    """One sweep point: its tip motion (m, m/s) and the mean-speed window; with the vertical
    coupling on, the normal force at the contact (N per actuator, at the tip samples)."""

    point: Point
    x: NDArray[np.float64]
    v: NDArray[np.float64]
    t_end: float
    t_a: float
    t_b: float
    normal_n: NDArray[np.float64] | None = None

    @property
    def intervals(self) -> int:
        return self.x.size - 1


class Contact(NamedTuple):
    """The LuGre device lumped into one contact (totals over the identical actuators)."""

    m: float
    f_kinetic: float
    f_static: float
    sigma0: float
    sigma1: float
    sigma2: float
    vs: float
    lever: float
    n_actuators: int
    normal_total_n: float


def _contact(disk: RotaryDisk, fr: LuGre) -> Contact:
    n_tot, n_act = disk.normal_force_n, disk.n_actuators
    return Contact(
        m=disk.effective_mass_kg,
        f_kinetic=fr.mu_kinetic * n_tot,
        f_static=fr.mu_static * n_tot,
        sigma0=fr.sigma0_n_per_m * n_act,
        sigma1=fr.sigma1_n_s_per_m * n_act,
        sigma2=fr.sigma2_n_s_per_m * n_act,
        vs=fr.stribeck_velocity_m_per_s,
        lever=disk.contact_radius_m,
        n_actuators=n_act,
        normal_total_n=n_tot,
    )


def _window(n: int, h: float, period: float, steady: int) -> tuple[float, float, float]:
    """End time and the mean-speed window, as DeviceResult.mean_speed takes it."""
    t_end = (n - 1) * h
    n_cycles = math.floor(t_end / period * (1.0 + 1e-12) + 1e-9)
    k = min(steady, n_cycles)
    return t_end, period * (n_cycles - k), min(period * n_cycles, t_end)


# ---------------------------------------------------------------------------------------------
# Ours
# ---------------------------------------------------------------------------------------------


def ours_speed(
    case: Case, disk: RotaryDisk, fr: LuGre, rate: float, substeps: int | None, scheme: str
) -> float:
    res = simulate_device(
        disk,
        case.x,
        case.v,
        rate,
        friction=fr,
        period_s=1.0 / case.point[0],
        substeps=substeps,
        scheme=scheme,
        normal_force_n=case.normal_n,
    )
    return res.mean_speed(min(Drive().steady_cycles, res.n_cycles))


# ---------------------------------------------------------------------------------------------
# Baseline: solve_ivp(LSODA) on the same ODE
# ---------------------------------------------------------------------------------------------


def _tip_coefficients(
    case: Case, h: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """``v_tip(t_k + tau) = a[k] + tau (b[k] + c[k] tau)`` (the cubic Hermite interpolant)."""
    x, v = case.x, case.v
    d = (x[1:] - x[:-1]) / h
    c2 = (3.0 * d - 2.0 * v[:-1] - v[1:]) / h
    c3 = (v[:-1] + v[1:] - 2.0 * d) / (h * h)
    return np.ascontiguousarray(v[:-1]), 2.0 * c2, 3.0 * c3


def normal_ratio(case: Case, c: Contact) -> NDArray[np.float64]:
    """The normal force relative to the static load at the tip samples (floored at 1e-6, as
    simulate_device keeps LuGre's friction levels at a lift-off); linear between samples."""
    assert case.normal_n is not None
    return np.maximum(case.normal_n * (c.n_actuators / c.normal_total_n), 1e-6)


def python_rhs(case: Case, c: Contact, h: float) -> Callable[[float, NDArray[np.float64]], tuple]:
    """Plain-Python scalar RHS (lists and ``math``: the efficient way without a compiler)."""
    if case.normal_n is not None:
        return python_rhs_coupled(case, c, h)
    a_, b_, c_ = (q.tolist() for q in _tip_coefficients(case, h))
    kmax = len(a_) - 1
    inv_h = 1.0 / h
    m, vs, f_kinetic, df_stribeck = c.m, c.vs, c.f_kinetic, c.f_static - c.f_kinetic
    sigma0, sigma1, sigma2 = c.sigma0, c.sigma1, c.sigma2
    exp = math.exp

    def rhs(t: float, y: NDArray[np.float64]) -> tuple[float, float, float]:
        k = min(int(t * inv_h), kmax)
        tau = t - k * h
        v_tip = a_[k] + tau * (b_[k] + c_[k] * tau)
        _, vb, z = y.tolist()
        w = vb - v_tip
        r = w / vs
        zd = w - sigma0 * abs(w) / (f_kinetic + df_stribeck * exp(-r * r)) * z
        return vb, -(sigma0 * z + sigma1 * zd + sigma2 * w) / m, zd

    return rhs


def python_rhs_coupled(
    case: Case, c: Contact, h: float
) -> Callable[[float, NDArray[np.float64]], tuple]:
    """:func:`python_rhs` with the normal force varying: both friction levels scale with
    ``N(t) / N0``, linear between the tip samples (as in simulate_device). A function of its
    own, not a branch in :func:`python_rhs`: the uncoupled baseline keeps its cost per call."""
    a_, b_, c_ = (q.tolist() for q in _tip_coefficients(case, h))
    nr = normal_ratio(case, c).tolist()
    kmax = len(a_) - 1
    inv_h = 1.0 / h
    m, vs, f_kinetic, df_stribeck = c.m, c.vs, c.f_kinetic, c.f_static - c.f_kinetic
    sigma0, sigma1, sigma2 = c.sigma0, c.sigma1, c.sigma2
    exp = math.exp

    def rhs(t: float, y: NDArray[np.float64]) -> tuple[float, float, float]:
        k = min(int(t * inv_h), kmax)
        tau = t - k * h
        v_tip = a_[k] + tau * (b_[k] + c_[k] * tau)
        ratio = nr[k] + tau * inv_h * (nr[k + 1] - nr[k])
        _, vb, z = y.tolist()
        w = vb - v_tip
        r = w / vs
        g = (f_kinetic + df_stribeck * exp(-r * r)) * ratio
        zd = w - sigma0 * abs(w) / g * z
        return vb, -(sigma0 * z + sigma1 * zd + sigma2 * w) / m, zd

    return rhs


@numba.njit
def _rhs_jit_coupled(
    t: float,
    y: NDArray[np.float64],
    tip: NDArray[np.float64],
    nr: NDArray[np.float64],
    p: NDArray[np.float64],
):
    h, m, f_kinetic, df_stribeck = p[0], p[1], p[2], p[3]
    sigma0, sigma1, sigma2, vs = p[4], p[5], p[6], p[7]
    k = min(max(int(t / h), 0), tip.shape[1] - 1)
    tau = t - k * h
    v_tip = tip[0, k] + tau * (tip[1, k] + tip[2, k] * tau)
    ratio = nr[k] + tau / h * (nr[k + 1] - nr[k])
    vb = y[1]
    z = y[2]
    w = vb - v_tip
    r = w / vs
    zd = w - sigma0 * abs(w) / ((f_kinetic + df_stribeck * math.exp(-r * r)) * ratio) * z
    out = np.empty(3)
    out[0] = vb
    out[1] = -(sigma0 * z + sigma1 * zd + sigma2 * w) / m
    out[2] = zd
    return out


@numba.njit
def _rhs_jit(t: float, y: NDArray[np.float64], tip: NDArray[np.float64], p: NDArray[np.float64]):
    h, m, f_kinetic, df_stribeck = p[0], p[1], p[2], p[3]
    sigma0, sigma1, sigma2, vs = p[4], p[5], p[6], p[7]
    k = min(max(int(t / h), 0), tip.shape[1] - 1)
    tau = t - k * h
    v_tip = tip[0, k] + tau * (tip[1, k] + tip[2, k] * tau)
    vb = y[1]
    z = y[2]
    w = vb - v_tip
    r = w / vs
    zd = w - sigma0 * abs(w) / (f_kinetic + df_stribeck * math.exp(-r * r)) * z
    out = np.empty(3)
    out[0] = vb
    out[1] = -(sigma0 * z + sigma1 * zd + sigma2 * w) / m
    out[2] = zd
    return out


def jit_rhs(case: Case, c: Contact, h: float) -> Callable[[float, NDArray[np.float64]], object]:
    """The same RHS compiled with numba (a fairer baseline: no interpreter in the RHS)."""
    tip = np.ascontiguousarray(np.vstack(_tip_coefficients(case, h)))
    p = np.array(
        [h, c.m, c.f_kinetic, c.f_static - c.f_kinetic, c.sigma0, c.sigma1, c.sigma2, c.vs]
    )
    if case.normal_n is not None:
        nr = np.ascontiguousarray(normal_ratio(case, c))
        return lambda t, y: _rhs_jit_coupled(t, y, tip, nr, p)
    return lambda t, y: _rhs_jit(t, y, tip, p)


def lugre_initial_state(case: Case, c: Contact) -> list[float]:
    """Body at rest at s = 0, bristles in steady sliding, as simulate_device starts LuGre."""
    w0 = -float(case.v[0])
    z0 = 0.0
    r0 = 1.0 if case.normal_n is None else float(normal_ratio(case, c)[0])
    if w0 != 0.0:
        g0 = c.f_kinetic + (c.f_static - c.f_kinetic) * math.exp(-((w0 / c.vs) ** 2))
        g0 *= r0
        z0 = math.copysign(g0, w0) / c.sigma0
    return [0.0, 0.0, z0]


def _atol_scale(c: Contact) -> NDArray[np.float64]:
    """Absolute scales of (s, v, z): 1 mrad at the contact radius, v_s, F_C / sigma0."""
    return np.array([1e-3 * c.lever, c.vs, c.f_kinetic / c.sigma0])


def lsoda_speed(
    case: Case,
    c: Contact,
    h: float,
    rtol: float,
    max_step: float,
    *,
    make_rhs: Callable[[Case, Contact, float], Callable[..., object]] = python_rhs,
    method: str = "LSODA",
) -> tuple[float, int]:
    """Mean speed (rad/s) and the number of RHS evaluations."""
    atol = rtol * _atol_scale(c)
    sol = solve_ivp(
        make_rhs(case, c, h),
        (0.0, case.t_end),
        lugre_initial_state(case, c),
        method=method,
        rtol=rtol,
        atol=atol,
        max_step=max_step,
        t_eval=[case.t_a, case.t_b],
    )
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed at {case.point}: {sol.message}")
    speed = (sol.y[0, 1] - sol.y[0, 0]) / (case.t_b - case.t_a) / c.lever
    return float(speed), int(sol.nfev)


def lsoda_unlimited(case: Case, c: Contact, h: float, rtol: float) -> tuple[float, float]:
    """LSODA with no ``max_step`` (numba RHS): mean speed and its longest step (s)."""
    atol = rtol * _atol_scale(c)
    sol = solve_ivp(
        jit_rhs(case, c, h),
        (0.0, case.t_end),
        lugre_initial_state(case, c),
        method="LSODA",
        rtol=rtol,
        atol=atol,
        dense_output=True,
    )
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed at {case.point}: {sol.message}")
    sa, sb = sol.sol(np.array([case.t_a, case.t_b]))[0]
    return float((sb - sa) / (case.t_b - case.t_a) / c.lever), float(np.max(np.diff(sol.t)))


# ---------------------------------------------------------------------------------------------
# The benchmark
# ---------------------------------------------------------------------------------------------


SETTLE_RTOL = 0.01  # the accuracy criterion: 1 % in mean speed (or 1e-3 rad/s near 0)
SETTLE_MAX_S = 3.0  # the longest run from rest given to LSODA


def settled_comparison(
    model: ActuatorModel,
    disk: RotaryDisk,
    fr: LuGre,
    c: Contact,
    h: float,
    rtol: float,
    max_step: float,
) -> str:
    """The settled speed on EXTRAPOLATION_POINTS: ours (block map) against LSODA from rest.

    ``stickslip sweep`` reports the speed of the settled motor. Ours finds it as the fixed point
    of the block map (:func:`stickslip._steady.periodic_orbit`, device part timed); a
    hand-written LSODA model has to run from rest until the speed of each block stays within
    SETTLE_RTOL of the settled value (ours, itself checked against long runs in the tests),
    and is timed for exactly that run (at most SETTLE_MAX_S; a point that has not settled by
    then counts with that time, so the ratio is then a lower bound). Tip motions are computed
    outside both timings.
    """
    from stickslip._motor.motor import periodic_record, tip_motions
    from stickslip._motor.steady import periodic_orbit

    print(
        f"  settled speeds ({len(EXTRAPOLATION_POINTS)} points): ours (block map) vs LSODA "
        f"from rest until every later block is within {SETTLE_RTOL:.0%} (rtol {rtol:.0e}, "
        f"max_step {max_step * 1e6:.0f} us, numba RHS)"
    )
    t_ours = t_ls = 0.0
    lower_bound = False
    for f, meth in EXTRAPOLATION_POINTS:
        cyc, n, blocks, rec = periodic_record(Drive(), f)
        y, dy, _, _ = tip_motions(model, f, METHODS[meth], rec)
        p, v = np.ascontiguousarray(y[0] * UM), np.ascontiguousarray(dy[0] * UM)
        solve = partial(
            periodic_orbit,
            disk,
            p,
            v,
            1.0 / h,
            period_s=1.0 / f,
            block_samples=n,
            measured_blocks=blocks,
            friction=fr,
        )
        best = best_of(solve, repeats=3)
        orb = solve()
        t_ours += best
        settled = orb.speed
        # LSODA from rest: block speeds over SETTLE_MAX_S
        n_blocks = math.ceil(SETTLE_MAX_S * f / cyc)
        y, dy, _, _ = tip_motions(model, f, METHODS[meth], Drive(cycles=n_blocks * cyc + 1))
        x_l, v_l = np.ascontiguousarray(y[0] * UM), np.ascontiguousarray(dy[0] * UM)
        t_end = n_blocks * n * h
        case = Case((f, meth), x_l, v_l, t_end, 0.0, t_end)
        rhs = jit_rhs(case, c, h)

        def lsoda(t_stop: float, t_eval: Sequence[float], rhs: Callable = rhs, case=case) -> Any:
            return solve_ivp(
                rhs,
                (0.0, t_stop),
                lugre_initial_state(case, c),
                method="LSODA",
                rtol=rtol,
                atol=rtol * _atol_scale(c),
                max_step=max_step,
                t_eval=t_eval,
            )

        sol = lsoda(t_end, np.arange(n_blocks + 1) * n * h)
        sp = np.diff(sol.y[0]) / (n * h) / c.lever
        ok = np.abs(sp - settled) <= SETTLE_RTOL * max(abs(settled), 0.1)
        bad = np.nonzero(~ok)[0]
        j = 0 if bad.size == 0 else int(bad[-1]) + 1  # first block from which all are within
        need = n_blocks if j >= n_blocks else j + 1
        if j >= n_blocks:
            lower_bound = True
        t_need = need * n * h
        dt = best_of(partial(lsoda, t_need, [t_need]), repeats=LSODA_REPEATS)
        t_ls += dt
        print(
            f"    {_fmt_point((f, meth))}: settled {settled:+.4f} rad/s; ours {best * 1e3:6.1f} ms "
            f"({orb.evaluations} block simulations); LSODA needs "
            f"{'> ' if j >= n_blocks else ''}{t_need:.2f} s from rest: {dt:6.2f} s"
        )
    bound = " (a lower bound: a point had not settled)" if lower_bound else ""
    line = (
        f"settled speeds on {len(EXTRAPOLATION_POINTS)} points at {SETTLE_RTOL:.0%}: LSODA from "
        f"rest {t_ls:.2f} s / ours {t_ours:.3f} s = {t_ls / t_ours:.0f}x{bound}"
    )
    print(f"  {line}")
    return line


def _fmt_point(p: Point) -> str:
    return f"{p[0]:3d} Hz {p[1]:8s}"


def _timed(fn: Callable[[], object]) -> tuple[float, object]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def _lsoda_points(
    cases: Sequence[Case], c: Contact, h: float, rtol: float, max_step: float, make_rhs=python_rhs
) -> tuple[float, dict[Point, float], int]:
    speeds: dict[Point, float] = {}
    nfev = 0
    t0 = time.perf_counter()
    for case in cases:
        speeds[case.point], nf = lsoda_speed(case, c, h, rtol, max_step, make_rhs=make_rhs)
        nfev += nf
    return time.perf_counter() - t0, speeds, nfev


def sweep_cases(
    model: ActuatorModel, drive: Drive, points: Sequence[Point], device: Device | None = None
) -> dict[Point, Case]:
    """Every point's tip motion (m, m/s) under ``drive`` and its mean-speed window; for a
    ``device`` with a vertical coupling also its normal force (:func:`normal_forces`)."""
    h = 1.0 / drive.sample_rate_hz
    cases: dict[Point, Case] = {}
    for f, meth in points:
        normal = None
        if device is not None and device.vertical is not None:
            tips = motor_tips(device, model, f, meth, drive)
            y, dy = tips.pos_m / UM, tips.vel_m_per_s / UM
            nf = normal_forces(device, tips)
            assert nf is not None
            normal = np.ascontiguousarray(nf[0])
        else:
            y, dy, _, _ = tip_motion(model, f, METHODS[meth], drive)
        t_end, t_a, t_b = _window(y.size, h, 1.0 / f, drive.steady_cycles)
        x = np.ascontiguousarray(y * UM)
        v = np.ascontiguousarray(dy * UM)
        cases[(f, meth)] = Case((f, meth), x, v, t_end, t_a, t_b, normal)
    return cases


def coupled_comparison(
    model: ActuatorModel, disk: RotaryDisk, fr: LuGre, contact: Contact, drive: Drive
) -> str:
    """The default comparison (expmid against LSODA at the same accuracy) with the shipped paper
    device's vertical coupling on (issue 14): the normal force ``N(t)`` of every point, from the
    tip motion's periodic spectrum (:func:`normal_forces`, computed with the tips, outside both
    timings), scales both friction levels on both sides, linear between the tip samples.
    Reference: sdirk2 at REF_SUBSTEPS with the same ``N(t)``."""
    from stickslip._motor.devicefile import load_device, paper_device_path

    coupling = load_device(paper_device_path())[0].vertical
    device = Device(disk, fr, vertical=coupling)
    points: list[Point] = [(f, m) for f in FREQS_HZ for m in METHOD_NAMES]
    cases = sweep_cases(model, drive, points, device)
    rate = drive.sample_rate_hz
    h = 1.0 / rate
    intervals = sum(cs.intervals for cs in cases.values())
    lo = min(float(np.min(cs.normal_n)) for cs in cases.values() if cs.normal_n is not None)
    hi = max(float(np.max(cs.normal_n)) for cs in cases.values() if cs.normal_n is not None)
    n0 = contact.normal_total_n / contact.n_actuators
    print(
        f"  --- the vertical coupling on (the shipped device's: {coupling}): N / N0 from "
        f"{lo / n0:.2f} to {hi / n0:.2f} over the sweep"
    )
    mine: dict[Point, float] = {}

    def run() -> None:
        mine.update({p: ours_speed(cs, disk, fr, rate, None, "expmid") for p, cs in cases.items()})

    run()
    ref = {p: ours_speed(cs, disk, fr, rate, REF_SUBSTEPS, REF_SCHEME) for p, cs in cases.items()}
    acc_cases = [cases[p] for p in ACCURACY_POINTS]
    _, tight, _ = _lsoda_points(acc_cases, contact, h, 1e-10, h, make_rhs=jit_rhs)
    ref_check = max(abs(tight[p] - ref[p]) for p in ACCURACY_POINTS)
    print(
        f"  reference: {REF_SCHEME} at {REF_SUBSTEPS} substeps with N(t); max |ref - LSODA(rtol "
        f"1e-10, max_step 10 us)| on 4 points = {ref_check:.1e} rad/s"
    )
    err_acc = max(abs(mine[p] - ref[p]) for p in ACCURACY_POINTS)
    lsoda = LsodaSweep(cases, contact, h)
    rtol, max_step, _, lsoda_acc = lsoda.cheapest(ref, err_acc, "expmid's (coupled)")
    _, sp_py, _, _ = lsoda.sweep(rtol, max_step, python_rhs)
    t_mine, t_py, t_jit, how = lsoda.interleaved(rtol, max_step, run)
    both = [p for p in points if p in sp_py]
    e_ours = max(abs(mine[p] - ref[p]) for p in both)
    e_ls = max(abs(sp_py[p] - ref[p]) for p in both)
    print(
        f"  LSODA rtol {rtol:.0e}, max_step {max_step * 1e6:.0f} us: Python RHS {t_py:.2f} s, "
        f"numba RHS {t_jit:.2f} s ({how}); ours (expmid, coupled), best {_OURS_TIMING}: "
        f"{t_mine:.3f} s ({t_mine / intervals * 1e9:.0f} ns per tip sample); max |error| over "
        f"{len(both)} points: ours {e_ours:.1e}, LSODA {e_ls:.1e} rad/s"
    )
    for p in ACCURACY_POINTS:
        print(
            f"    {_fmt_point(p)}  {ref[p]:12.8f}   {mine[p] - ref[p]:10.1e}   "
            f"{lsoda_acc.get(p, math.nan) - ref[p]:10.1e}"
        )
    extrapolated = " (extrapolated)" if "EXTRA" in how else ""
    line = (
        f"vertical coupling on: ratio LSODA / ours (expmid): Python RHS {t_py / t_mine:.1f}x, "
        f"numba RHS {t_jit / t_mine:.1f}x{extrapolated}"
    )
    print(f"  {line}")
    return line


COARSE_RATES_HZ = (50_000.0, 25_000.0)  # the drive sampled coarser: ours at 1 substep per sample


def coarse_comparison(
    model: ActuatorModel,
    disk: RotaryDisk,
    fr: LuGre,
    contact: Contact,
    drive: Drive,
    rate: float,
    ref: dict[Point, float],
) -> str:
    """Work against precision: the same sweep with the drive sampled at ``rate``.

    ``Drive(sample_rate_hz=rate)`` (a device file's ``[drive] sample_rate_hz``) gives coarser
    tip samples; ours runs "expmid" at one substep per sample (``Drive.substeps``). Both sides
    integrate that same tip motion, and both are scored against the same reference as the main
    comparison (100 kHz tips), so the coarser sampling counts as error; LSODA gets the cheapest
    setting of the grid that is as accurate as ours on the accuracy points.
    """
    coarse = replace(drive, sample_rate_hz=rate)
    cases = sweep_cases(model, coarse, list(ref))
    intervals = sum(cs.intervals for cs in cases.values())
    mine: dict[Point, float] = {}

    def run() -> None:
        mine.update({p: ours_speed(cs, disk, fr, rate, 1, "expmid") for p, cs in cases.items()})

    run()  # the speeds (timed below, in turn with LSODA)
    err_acc = max(abs(mine[p] - ref[p]) for p in ACCURACY_POINTS)
    e_ours = max(abs(mine[p] - ref[p]) for p in mine)
    print(
        f"  --- the drive sampled at {rate / 1e3:.0f} kHz ({intervals} tip intervals): ours "
        f"(expmid, 1 substep) max |error| {e_ours:.1e} rad/s over {len(mine)} points"
    )
    lsoda = LsodaSweep(cases, contact, 1.0 / rate)
    rtol, max_step, _, _ = lsoda.cheapest(ref, err_acc, "ours")
    _, sp_py, _, _ = lsoda.sweep(rtol, max_step, python_rhs)
    best, t_py, t_jit, how = lsoda.interleaved(rtol, max_step, run)
    e_ls = max(abs(sp_py[p] - ref[p]) for p in sp_py)
    print(
        f"  LSODA rtol {rtol:.0e}, max_step {max_step * 1e6:.0f} us: Python RHS {t_py:.2f} s, "
        f"numba RHS {t_jit:.2f} s ({how}); max |error| {e_ls:.1e} rad/s; ours, best "
        f"{_OURS_TIMING} of those rounds: {best:.3f} s"
    )
    extrapolated = " (extrapolated)" if "EXTRA" in how else ""
    line = (
        f"drive sampled at {rate / 1e3:.0f} kHz (ours max |error| {e_ours:.1e}, LSODA "
        f"{e_ls:.1e} rad/s): ratio LSODA / ours: Python RHS {t_py / best:.1f}x, numba RHS "
        f"{t_jit / best:.1f}x{extrapolated}"
    )
    print(f"  {line}")
    return line


class LsodaSweep:
    """LSODA on the sweep's cases: the tolerance scan and the timed sweep (both cached)."""

    def __init__(self, cases: dict[Point, Case], contact: Contact, h: float) -> None:
        self.cases, self.contact, self.h = cases, contact, h
        self.sim_seconds = sum(cs.t_end for cs in cases.values())
        self._scan: dict[tuple[int, float], tuple[float, dict[Point, float]]] = {}
        self._sweep: dict[tuple[float, float, str], tuple[float, dict[Point, float], int, str]] = {}
        self._runs: dict[tuple[float, float], tuple[list[float], list[float]]] = {}

    def scan_point(self, n_ms: int, rtol: float) -> tuple[float, dict[Point, float]]:
        """Time and speeds of the accuracy points at ``rtol``, ``max_step`` = ``n_ms`` samples."""
        if (n_ms, rtol) not in self._scan:
            acc = [self.cases[p] for p in ACCURACY_POINTS]
            dt, sp_acc, _ = _lsoda_points(acc, self.contact, self.h, rtol, n_ms * self.h)
            self._scan[(n_ms, rtol)] = (dt, sp_acc)
        return self._scan[(n_ms, rtol)]

    def retime_points(self, n_ms: int, rtol: float) -> float:
        """One more timed run of the accuracy points at this setting."""
        acc = [self.cases[p] for p in ACCURACY_POINTS]
        return _lsoda_points(acc, self.contact, self.h, rtol, n_ms * self.h)[0]

    def cheapest(
        self, ref: dict[Point, float], err_acc: float, whose: str
    ) -> tuple[float, float, float, dict[Point, float]]:
        """The cheapest (rtol, max_step) of the grid whose worst error on the accuracy points is
        at most ``err_acc`` (for each max_step the loosest passing rtol; the cheapest of those by
        the best of LSODA_REPEATS runs); printed as it goes."""
        print(
            f"  LSODA tolerance scan on {len(ACCURACY_POINTS)} points (Python RHS; atol = rtol * "
            f"[1 mrad * R, v_s, F_C / sigma0]); need max |error| <= {whose} = {err_acc:.1e} rad/s"
        )
        passing: list[tuple[int, float, dict[Point, float]]] = []
        for n_ms in MAX_STEPS_IN_SAMPLES:
            for rtol in RTOLS:
                dt, sp_acc = self.scan_point(n_ms, rtol)
                err = max(abs(sp_acc[p] - ref[p]) for p in ACCURACY_POINTS)
                ok = err <= err_acc
                print(
                    f"    max_step {n_ms:2d} samples, rtol {rtol:.0e}: max |error| {err:.1e} "
                    f"rad/s, {dt:6.2f} s{'  <- passes' if ok else ''}"
                )
                if ok:
                    passing.append((n_ms, rtol, sp_acc))
                    break
        # one run of each setting decides nothing on a shared machine: the passing settings are
        # timed again, and the best of LSODA_REPEATS runs of each picks the cheapest
        chosen: tuple[float, float, float, dict[Point, float]] | None = None
        for n_ms, rtol, sp_acc in passing:
            dt = min(self.retime_points(n_ms, rtol) for _ in range(LSODA_REPEATS - 1))
            dt = min(dt, self.scan_point(n_ms, rtol)[0])
            print(f"    passing: max_step {n_ms:2d} samples, rtol {rtol:.0e}: best {dt:6.2f} s")
            if chosen is None or dt < chosen[2]:
                chosen = (rtol, n_ms * self.h, dt, sp_acc)
        if chosen is None:
            print("  no LSODA setting of the grid reaches this accuracy; timing the tightest one")
            chosen = (RTOLS[-1], self.h, math.inf, {})
        return chosen

    def interleaved(
        self, rtol: float, max_step: float, ours_run: Callable[[], object]
    ) -> tuple[float, float, float, str]:
        """Best times of ours (block means) and of LSODA's sweep with the Python and the numba
        RHS, over LSODA_REPEATS rounds taken in turn (LSODA's runs accumulate over calls):
        ``(ours, python, numba, how LSODA was measured)``."""
        t_py, _, _, note_py = self.sweep(rtol, max_step, python_rhs)
        t_jit, _, _, note_jit = self.sweep(rtol, max_step, jit_rhs)
        measured = "EXTRA" not in note_py + note_jit
        runs = self._runs.setdefault((rtol, max_step), ([t_py], [t_jit]))
        ours = [block_mean(ours_run, OURS_BLOCK_S)]
        for _ in range(LSODA_REPEATS - 1):
            if measured:
                every = list(self.cases.values())
                for times, rhs in zip(runs, (python_rhs, jit_rhs), strict=True):
                    times.append(_lsoda_points(every, self.contact, self.h, rtol, max_step, rhs)[0])
            ours.append(block_mean(ours_run, OURS_BLOCK_S))
        how = note_py if not measured else f"{note_py}, best of {len(runs[0])} runs"
        return min(ours), min(runs[0]), min(runs[1]), how

    def sweep(
        self,
        rtol: float,
        max_step: float,
        make_rhs: Callable[[Case, Contact, float], Callable[..., object]],
    ) -> tuple[float, dict[Point, float], int, str]:
        """LSODA on the whole sweep if affordable, else on a subset, extrapolated per simulated
        second: (time, speeds, RHS evaluations, how it was measured)."""
        key = (rtol, max_step, make_rhs.__name__)
        if key in self._sweep:
            return self._sweep[key]
        c, h, cases = self.contact, self.h, self.cases
        sub = [cases[p] for p in EXTRAPOLATION_POINTS]
        dt_sub, sp_sub, nf_sub = _lsoda_points(sub, c, h, rtol, max_step, make_rhs)
        sub_seconds = sum(cs.t_end for cs in sub)
        projected = dt_sub / sub_seconds * self.sim_seconds
        if projected > FULL_SWEEP_BUDGET_S:
            note = (
                f"EXTRAPOLATED per simulated second from {len(sub)} points "
                f"({sub_seconds:.2f} s simulated, measured {dt_sub:.1f} s)"
            )
            out = (projected, sp_sub, round(nf_sub / sub_seconds * self.sim_seconds), note)
        else:
            rest = [cases[p] for p in cases if p not in sp_sub]
            dt_rest, sp_rest, nf_rest = _lsoda_points(rest, c, h, rtol, max_step, make_rhs)
            note = f"measured, all {len(cases)} points"
            out = (dt_sub + dt_rest, {**sp_sub, **sp_rest}, nf_sub + nf_rest, note)
        self._sweep[key] = out
        return out


def main(coupled_only: bool = False) -> None:
    """The whole benchmark; ``coupled_only`` (``--coupled``): the default comparison (expmid)
    and the same with the vertical coupling on, and nothing else."""
    drive = Drive(steady_state="from-rest")
    model = stickslip.paper_model()
    disk = RotaryDisk.paper_like()
    fr = LuGre()
    contact = _contact(disk, fr)
    rate = drive.sample_rate_hz
    h = 1.0 / rate
    points: list[Point] = [(f, m) for f in FREQS_HZ for m in METHOD_NAMES]

    # 1. tip motions, once, for both sides
    t0 = time.perf_counter()
    cases = sweep_cases(model, drive, points)
    t_tips = time.perf_counter() - t0
    intervals = sum(cs.intervals for cs in cases.values())
    sim_seconds = sum(cs.t_end for cs in cases.values())

    print(
        f"Fig. 8 sweep, LuGre device: {len(FREQS_HZ)} frequencies x {len(METHOD_NAMES)} methods, "
        f"{drive.cycles} cycles at {rate / 1e3:.0f} kHz ({intervals} tip intervals, "
        f"{sim_seconds:.2f} s simulated)"
    )
    print(f"  tip motions (shared input, not in either time)  {t_tips:8.2f} s")

    # 2. ours (warm up the compiled kernels first): the speeds of each scheme; timed in step 3,
    # in turn with LSODA
    first = cases[points[0]]
    ours: dict[str, dict[Point, float]] = {}
    t_ours: dict[str, float] = {}
    runs: dict[str, Callable[[], None]] = {}
    for scheme, sub in SCHEMES:
        simulate_device(disk, first.x[:100], first.v[:100], rate, friction=fr, scheme=scheme)
        speeds: dict[Point, float] = {}

        def run(sub: int | None = sub, scheme: str = scheme, speeds: dict = speeds) -> None:
            speeds.update({p: ours_speed(cases[p], disk, fr, rate, sub, scheme) for p in points})

        run()
        ours[scheme], runs[scheme] = speeds, run
        sub_txt = "default substeps" if sub is None else f"{sub} substeps"
        print(f"  ours: simulate_device {scheme}, {sub_txt} (timed below)")
    default = SCHEMES[0][0]
    check = (100, "inverse")
    sp = motor_speed(Device(disk, fr), model, check[0], check[1], drive)
    same = (
        "identical"
        if sp.speed == ours[default][check]
        else f"differs by {sp.speed - ours[default][check]:.1e}"
    )
    print(
        f"    (motor_speed at {_fmt_point(check).strip()}: {same} to ours ({default}) on the "
        "shared input)"
    )

    # 3a. reference: sdirk2 at REF_SUBSTEPS on every point, cross-checked on the accuracy points
    # by LSODA at rtol 1e-10, one step per tip sample at most (a different integrator)
    t0 = time.perf_counter()
    ref = {p: ours_speed(cases[p], disk, fr, rate, REF_SUBSTEPS, REF_SCHEME) for p in points}
    dt_ref = time.perf_counter() - t0
    acc_cases = [cases[p] for p in ACCURACY_POINTS]
    _rhs_jit(0.0, np.zeros(3), np.zeros((3, 2)), np.ones(8))  # compile
    _, tight, _ = _lsoda_points(acc_cases, contact, h, 1e-10, h, make_rhs=jit_rhs)
    ref_check = max(abs(tight[p] - ref[p]) for p in ACCURACY_POINTS)
    print(
        f"  reference: {REF_SCHEME} at {REF_SUBSTEPS} substeps, all points ({dt_ref:.1f} s); "
        f"max |ref - LSODA(rtol 1e-10, max_step 10 us)| on 4 points = {ref_check:.1e} rad/s"
    )
    # the failure that forces max_step: with no limit LSODA steps over the tip's ~500 Hz ringing
    bad = cases[(180, "dc-gain")]
    free, longest = lsoda_unlimited(bad, contact, h, 1e-10)
    print(
        f"    (LSODA with no max_step, rtol 1e-10 at 180 Hz dc-gain: error "
        f"{free - ref[bad.point]:.1e} rad/s; its longest step, {longest * 1e3:.2f} ms, jumps over "
        "the tip's ~500 Hz ringing)"
    )

    lsoda = LsodaSweep(cases, contact, h)
    summary: list[str] = []
    lsoda_settings: dict[str, tuple[float, float]] = {}
    for scheme, _sub in SCHEMES[:1] if coupled_only else SCHEMES:
        mine = ours[scheme]
        err_acc = max(abs(mine[p] - ref[p]) for p in ACCURACY_POINTS)
        print(f"  --- {scheme}: LSODA at the same accuracy")
        chosen = lsoda.cheapest(ref, err_acc, f"{scheme}'s")
        rtol, max_step, _, lsoda_acc = chosen
        lsoda_settings[scheme] = (rtol, max_step)

        _, sp_py, nf_py, _ = lsoda.sweep(rtol, max_step, python_rhs)
        _, sp_jit, _, _ = lsoda.sweep(rtol, max_step, jit_rhs)
        t_mine, t_py, t_jit, how = lsoda.interleaved(rtol, max_step, runs[scheme])
        t_ours[scheme] = t_mine  # the blocks taken between LSODA's runs
        setting = f"LSODA rtol {rtol:.0e}, max_step {max_step * 1e6:.0f} us"
        for label, t_ls in (("Python RHS", t_py), ("numba RHS ", t_jit)):
            print(
                f"  {setting}, {label} {t_ls:8.2f} s  "
                f"{t_ls / intervals * 1e9:.0f} ns per tip sample ({how})"
            )
        print(f"    {nf_py} RHS evaluations ({nf_py / intervals:.2f} per tip sample)")
        print(
            f"  ours ({scheme}), best {_OURS_TIMING} of those rounds: {t_ours[scheme]:.3f} s  "
            f"{t_ours[scheme] / intervals * 1e9:.0f} ns per tip sample"
        )

        # 4. report
        extrapolated = " (extrapolated)" if "EXTRA" in how else ""
        line = (
            f"ratio LSODA / ours ({scheme}): Python RHS {t_py / t_ours[scheme]:.1f}x, "
            f"numba RHS {t_jit / t_ours[scheme]:.1f}x{extrapolated}"
        )
        print(f"  {line}")
        summary.append(line)
        print("  accuracy (mean speed, rad/s) against the reference:")
        print(f"    point            reference   {scheme:>6s} error   LSODA error")
        for p in ACCURACY_POINTS:
            print(
                f"    {_fmt_point(p)}  {ref[p]:12.8f}   {mine[p] - ref[p]:10.1e}   "
                f"{lsoda_acc.get(p, math.nan) - ref[p]:10.1e}"
            )
        both = [p for p in points if p in sp_py]
        e_ours = max(abs(mine[p] - ref[p]) for p in both)
        e_ls = max(abs(sp_py[p] - ref[p]) for p in both)
        d_jit = max((abs(sp_jit[p] - sp_py[p]) for p in both if p in sp_jit), default=float("nan"))
        print(
            f"    max |error| over the {len(both)} LSODA-timed points: {scheme} {e_ours:.1e}, "
            f"LSODA {e_ls:.1e} rad/s (numba vs Python RHS: {d_jit:.0e})"
        )
        verdict = "at least as accurate as" if e_ls <= e_ours else "LESS accurate than"
        print(f"    LSODA at this setting is {verdict} {scheme} over those points")
    if coupled_only:
        summary.append(coupled_comparison(model, disk, fr, contact, drive))
        print("  summary:")
        for line in summary:
            print(f"    {line}")
        return
    # 3c. the vertical coupling on (issue 14)
    summary.append(coupled_comparison(model, disk, fr, contact, drive))
    # 3d. work against precision: the drive sampled coarser, both sides as accurate as each other
    for coarse_rate in COARSE_RATES_HZ:
        summary.append(coarse_comparison(model, disk, fr, contact, drive, coarse_rate, ref))
    # 4. settled speeds: what the sweep reports, both ways, at the same accuracy
    rtol, max_step = lsoda_settings[SCHEMES[0][0]]
    summary.append(settled_comparison(model, disk, fr, contact, h, rtol, max_step))

    # 5. for information: the default sweep end to end, as `stickslip sweep` runs it
    from stickslip._studies.speedsweep import speed_sweep

    def best_sweep_s(dev: Device) -> float:
        best = math.inf
        for _ in range(2):
            t0 = time.perf_counter()
            speed_sweep(dev, model, Drive(), executor="serial", progress=False)
            best = min(best, time.perf_counter() - t0)
        return best

    t_sw = best_sweep_s(Device(disk, fr))
    summary.append(
        f"default sweep end to end (tip motions + periodic steady states, serial): {t_sw:.2f} s"
    )
    # 6. the cost of the vertical coupling (issue 14): the same sweep with the shipped device's
    # participation of the 454 Hz mode (the LSODA comparison above runs without it)
    from stickslip._device.vertical import VerticalCoupling

    t_v = best_sweep_s(Device(disk, fr, vertical=VerticalCoupling((-0.085,))))
    summary.append(
        f"the same with the vertical coupling on (participation -0.085 of the 454 Hz mode): "
        f"{t_v:.2f} s ({t_v / t_sw:.2f}x the time without)"
    )
    print("  summary:")
    for line in summary:
        print(f"    {line}")


if __name__ == "__main__":
    main(coupled_only="--coupled" in sys.argv[1:])
