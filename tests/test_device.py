"""Tests of the stick-slip device simulator (stickslip._device: simulate, bodies, result, coulomb,
lugre, friction).

Reference solutions are independent of the simulator: the tip motion is an exact Fourier series
(not the Hermite interpolant of samples), Coulomb is integrated by solve_ivp (DOP853) with event
location for re-stick and root finding on the exact tip acceleration for breakaway, and LuGre
by solve_ivp (Radau) with an analytic Jacobian.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math

import numba
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from stickslip._device import lugre, numerics, result
from stickslip._device import simulate as _simulate
from stickslip._device.arguments import BodyConstants, Record, Start, Tips
from stickslip._device.bodies import G_M_PER_S2, LinearSlider, RotaryDisk
from stickslip._device.friction import Coulomb, LuGre
from stickslip._device.simulate import simulate_device

DISK = RotaryDisk.paper_like()
R = DISK.contact_radius_m
M_EFF = DISK.effective_mass_kg
N_TOT = DISK.normal_force_n
FS_HZ = 100e3
LUGRE_SCHEMES = ("expmid", "sdirk2")


# ---------------------------------------------------------------------------------------------
# Tip motion: sawtooth (0..A, ramp fraction rho) through a zero-phase Butterworth magnitude
# ---------------------------------------------------------------------------------------------


class Sawtooth:
    """Sawtooth Fourier series times ``1/sqrt(1 + (f/fc)^(2 order))``, exact derivatives."""

    def __init__(self, amplitude_m, freq_hz, rho=0.8, fc_hz=500.0, order=4, kmax_factor=20):
        self.f = freq_hz
        w = 2 * math.pi * freq_hz
        k = np.arange(1, math.ceil(kmax_factor * fc_hz / freq_hz) + 1)
        period = 1.0 / freq_hz
        # complex Fourier coefficients of y' (piecewise constant), then of y
        dy = (
            amplitude_m
            * (1 - np.exp(-2j * np.pi * k * rho))
            / (1j * k * w * period**2 * rho * (1 - rho))
        )
        gain = 1.0 / np.sqrt(1.0 + (k * freq_hz / fc_hz) ** (2 * order))
        self.c = 2 * dy / (1j * k * w) * gain
        self.kw = k * w
        self.mean = amplitude_m / 2

    def _e(self, t):
        return np.exp(1j * np.outer(np.atleast_1d(t), self.kw))

    def pos(self, t):
        return self.mean + (self._e(t) @ self.c).real

    def vel(self, t):
        return (self._e(t) @ (1j * self.kw * self.c)).real

    def acc(self, t):
        return (self._e(t) @ (-(self.kw**2) * self.c)).real

    def samples(self, fs_hz, duration_s):
        t = np.arange(math.floor(duration_s * fs_hz * (1 + 1e-12)) + 1) / fs_hz
        return t, self.pos(t), self.vel(t)


def coulomb_reference(saw, m, f_s, f_k, duration):
    """Exact-tip Coulomb reference; returns a function t -> contact position (m)."""
    period = 1.0 / saw.f
    grid = 2e-7
    tg = np.arange(0.0, period, grid)
    ag = saw.acc(tg)
    a_s, a_k = f_s / m, f_k / m
    acc = lambda t: saw.acc(t)[0]  # noqa: E731
    vel = lambda t: saw.vel(t)[0]  # noqa: E731
    end = duration * (1 + 1e-9) + 1e-9
    t, s, v = 0.0, 0.0, vel(0.0)
    stuck = abs(acc(0.0)) <= a_s
    sig = -np.sign(acc(0.0))
    segs = []
    while t < end:
        if stuck:
            d = s - saw.pos(t)[0]
            base = t - t % period
            tb = None
            for rep in range(3):  # first grid point after t with |a| > a_s, refined by brentq
                tt = tg + base + rep * period
                over = np.nonzero((np.abs(ag) > a_s) & (tt > t))[0]
                if over.size:
                    i = over[0]
                    lo = max(t, tt[i] - grid)
                    sg = np.sign(ag[i])
                    tb = brentq(lambda q, sg=sg: acc(q) - sg * a_s, lo, tt[i], xtol=1e-16)
                    break
            if tb is None or tb >= end:
                segs.append((t, end, "stick", d))
                break
            segs.append((t, tb, "stick", d))
            t, s, v, sig, stuck = tb, saw.pos(tb)[0] + d, vel(tb), -np.sign(acc(tb)), False
        else:

            def rhs(tt, y, sig=sig):
                return [y[1], -sig * a_k]

            def ev(tt, y):
                return y[1] - vel(tt)

            ev.terminal, ev.direction = True, -sig  # type: ignore[attr-defined]
            sol = solve_ivp(
                rhs,
                (t, end),
                [s, v],
                method="DOP853",
                rtol=1e-13,
                atol=[1e-18, 1e-15],
                events=ev,
                dense_output=True,
                first_step=1e-9,
                max_step=2e-5,  # well below the 0.3 ms features of the tip: no missed crossing
            )
            segs.append((t, sol.t[-1], "slip", sol.sol))
            t, s = sol.t[-1], sol.y[0, -1]
            if sol.status == 1:
                v = vel(t)
                if abs(acc(t)) <= a_s:
                    stuck = True
                else:
                    sig = -np.sign(acc(t))

    def position(tq):
        tq = np.atleast_1d(tq)
        out = np.full(tq.size, np.nan)
        for a, b, kind, data in segs:
            sel = (tq >= a) & (tq <= b)
            if sel.any():
                out[sel] = saw.pos(tq[sel]) + data if kind == "stick" else data(tq[sel])[0]
        return out

    return position


def lugre_reference(saw, m, fr: LuGre, n_tot, n_contacts, duration):
    """Exact-tip LuGre reference (Radau); identical contacts lumped; returns t -> position (m)."""
    f_kin, f_sta = fr.mu_kinetic * n_tot, fr.mu_static * n_tot
    sigma0, sigma1, sigma2 = (
        n_contacts * x for x in (fr.sigma0_n_per_m, fr.sigma1_n_s_per_m, fr.sigma2_n_s_per_m)
    )
    vs = fr.stribeck_velocity_m_per_s

    def parts(t, y):
        w = y[1] - saw.vel(t)[0]
        e = math.exp(-((w / vs) ** 2))
        g = f_kin + (f_sta - f_kin) * e
        lam = sigma0 * abs(w) / g
        dlam = (
            sigma0
            * (math.copysign(1.0, w) * g - abs(w) * (f_sta - f_kin) * e * (-2 * w / vs**2))
            / g**2
        )
        return w, lam, dlam

    def rhs(t, y):
        w, lam, _ = parts(t, y)
        zd = w - lam * y[2]
        return [y[1], -(sigma0 * y[2] + sigma1 * zd + sigma2 * w) / m, zd]

    def jac(t, y):
        _, lam, dlam = parts(t, y)
        dzv = 1 - dlam * y[2]
        return [
            [0, 1, 0],
            [0, -(sigma1 * dzv + sigma2) / m, -(sigma0 - sigma1 * lam) / m],
            [0, dzv, -lam],
        ]

    sol = solve_ivp(
        rhs,
        (0.0, duration * (1 + 1e-9) + 1e-9),
        [0.0, saw.vel(0.0)[0], 0.0],
        method="Radau",
        rtol=1e-10,
        atol=[1e-14, 1e-12, 1e-15],
        jac=jac,
        dense_output=True,
    )
    assert sol.success
    return lambda tq: sol.sol(tq)[0]


CYCLES = {50: 4, 120: 8, 200: 10}


@functools.cache
def _case(model: str, freq: int):
    saw = Sawtooth(50e-6, freq)
    dur = CYCLES[freq] / freq
    fr = Coulomb() if model == "coulomb" else LuGre()
    if isinstance(fr, Coulomb):
        ref = coulomb_reference(saw, M_EFF, fr.mu_static * N_TOT, fr.mu_kinetic * N_TOT, dur)
    else:
        ref = lugre_reference(saw, M_EFF, fr, N_TOT, DISK.n_actuators, dur)
    return saw, dur, fr, ref


def _ref_speed(ref, freq):
    n = CYCLES[freq]
    tb = np.array([n // 2, n]) / freq
    xb = ref(tb)
    return (xb[1] - xb[0]) / (tb[1] - tb[0]) / R


def _sim(saw, dur, fr, fs_hz=FS_HZ, **kw):
    _, x, v = saw.samples(fs_hz, dur)
    return simulate_device(
        DISK, x, v, fs_hz, friction=fr, period_s=1 / saw.f, initial_velocity=v[0] / R, **kw
    )


def _slope(steps, errors):
    """Least-squares order p in error ~ step^p."""
    return float(np.polyfit(np.log(steps), np.log(errors), 1)[0])


# ---------------------------------------------------------------------------------------------
# Closed-form physics
# ---------------------------------------------------------------------------------------------


def test_paper_like_disk_stick_limit_matches_formula():
    r_g = math.sqrt(DISK.inertia_kg_m2 / DISK.mass_kg)
    expected = 0.5 * G_M_PER_S2 * (R / r_g) ** 2
    assert DISK.stick_acceleration_limit_m_per_s2() == pytest.approx(expected, rel=1e-12)
    assert 2.5 <= expected <= 3.0  # PHYSICS.md: stick limit about 2.5-3 m/s²
    loaded = dataclasses.replace(DISK, preload_n=0.1)
    factor = 1 + 0.1 / (DISK.mass_kg * G_M_PER_S2)
    assert loaded.stick_acceleration_limit_m_per_s2() == pytest.approx(expected * factor)


@pytest.mark.parametrize("preload", [0.0, 0.2])
def test_sinusoid_sticks_below_limit_and_slips_above(preload):
    disk = dataclasses.replace(DISK, preload_n=preload)
    a_lim = disk.stick_acceleration_limit_m_per_s2()
    amp = 20e-6
    t = np.arange(4001) / FS_HZ
    for ratio, expect_stick in ((0.95, True), (1.05, False)):
        w = math.sqrt(ratio * a_lim / amp)
        x, v = amp * np.sin(w * t), amp * w * np.cos(w * t)
        res = simulate_device(disk, x, v, FS_HZ, initial_velocity=amp * w / R)
        err = np.abs(res.position * R - x).max()
        if expect_stick:
            assert res.stick.all() and res.transition_t_s.size == 0
            assert err < 1e-15
        else:
            assert not res.stick.all() and err > 1e-3 * amp
        for scheme in LUGRE_SCHEMES:
            lug = simulate_device(
                disk, x, v, FS_HZ, friction=LuGre(), initial_velocity=amp * w / R, scheme=scheme
            )
            pre_slide = disk.normal_force_n * 0.5 / (3 * LuGre().sigma0_n_per_m)  # F_s / sigma0
            lug_err = np.abs(lug.position * R - x).max()
            if expect_stick:  # LuGre: only pre-sliding (bristle) displacement and its drift
                assert lug_err < 5 * pre_slide
            else:
                assert lug_err > 20 * pre_slide


def test_sinusoid_slip_onset_time_is_exact():
    """Above the limit the first breakaway is where amp*w^2*|sin| first reaches the limit."""
    a_lim = DISK.stick_acceleration_limit_m_per_s2()
    amp, ratio = 20e-6, 1.5
    w = math.sqrt(ratio * a_lim / amp)
    t = np.arange(3001) / FS_HZ
    res = simulate_device(
        DISK, amp * np.sin(w * t), amp * w * np.cos(w * t), FS_HZ, initial_velocity=amp * w / R
    )
    t_break = math.asin(1 / ratio) / w
    # Hermite acceleration error is O(H^2 amp w^4); breakaway time error is that over the jerk
    tol = 2 * (1 / FS_HZ) ** 2 * w**2 / math.sqrt(1 - 1 / ratio**2)
    assert not res.transition_to_stick[0]
    assert res.transition_t_s[0] == pytest.approx(t_break, abs=tol)


def _ideal_sawtooth(amp, n_ramp, n_ret, n_cycles):
    """Linear ramp over n_ramp samples, linear retrace over n_ret samples, C1 at the corners.

    Ramp samples carry the ramp velocity (also at both corners), retrace samples the retrace
    velocity; between them the Hermite interpolant is a smooth, very fast turn-around.
    """
    h = 1 / FS_HZ
    v_r, v_b = amp / (n_ramp * h), -amp / (n_ret * h)
    k = np.arange(n_ramp + n_ret)
    x1 = np.where(k <= n_ramp, v_r * k * h, amp + v_b * (k - n_ramp) * h)
    v1 = np.where((k <= n_ramp), v_r, v_b)
    x = np.concatenate([np.tile(x1, n_cycles), [0.0]])
    v = np.concatenate([np.tile(v1, n_cycles), [v_r]])
    return x, v, v_r


def test_ideal_sawtooth_advances_by_ramp_amplitude():
    amp, n_ramp, n_ret = 50e-6, 1998, 2  # 50 Hz at 100 kHz, retrace 20 µs (2.5 m/s)
    x, v, v_r = _ideal_sawtooth(amp, n_ramp, n_ret, 6)
    period = (n_ramp + n_ret) / FS_HZ
    res = simulate_device(
        DISK, x, v, FS_HZ, period_s=period, initial_velocity=v_r / R, initial_position=0.0
    )
    steps = res.cycle_step * R
    # Stuck on the ramp (speed v_r); the slip lasts at most twice the retrace time delta,
    # with body acceleration <= a_k, so the loss is at most 2 a_k delta^2; the ramp speed is
    # A/T_ramp, so the step is A T/T_ramp - loss: |step - A| <= A delta/T_ramp + 2 a_k delta^2.
    delta = n_ret / FS_HZ
    a_k = Coulomb().mu_kinetic * N_TOT / M_EFF
    assert res.n_cycles == 6
    assert np.all(steps <= v_r * period * (1 + 1e-9))
    assert np.all(steps >= v_r * period - 2 * a_k * delta**2)
    assert np.all(np.abs(steps - amp) <= amp * n_ret / n_ramp + 2 * a_k * delta**2)
    assert np.all(res.cycle_back_slip == 0.0)  # the body never moves backwards
    assert res.mean_speed() == pytest.approx(amp / period / R, rel=2 * n_ret / n_ramp)
    assert 0.99 < res.stick_fraction < 1.0


@pytest.mark.parametrize(
    "device",
    [LinearSlider(mass_kg=0.01, preload_n=0.05), DISK],
    ids=["slider", "disk"],
)
def test_velocity_jump_slip_time_and_distance(device):
    """Tip jumps from rest to speed V: the body slips with a_k = mu_k N / m_eff until v = V.

    Slip time t* = V / a_k (= V / (mu_k g_eff), g_eff = g (1 + P/(m g)) (R/R_g)^2 for a disk),
    body travel a_k t*^2 / 2, tip travel V t*, so the tip leads by V^2 / (2 a_k) afterwards.
    """
    fr = Coulomb(mu_static=0.5, mu_kinetic=0.3)
    a_k = fr.mu_kinetic * device.normal_force_n / device.effective_mass_kg
    vel = 5e-3
    t = np.arange(2001) / FS_HZ
    lever = device.lever_m
    res = simulate_device(device, vel * t, np.full_like(t, vel), FS_HZ, friction=fr)
    t_star = vel / a_k
    assert res.transition_t_s.size == 1 and res.transition_to_stick[0]
    assert res.transition_t_s[0] == pytest.approx(t_star, rel=1e-12)
    lag = vel * t - res.position * lever
    after = t > t_star
    assert np.allclose(lag[after], vel**2 / (2 * a_k), rtol=1e-10, atol=0)
    assert np.allclose(res.friction_force_n[~after], a_k * device.effective_mass_kg, rtol=1e-12)
    # the differing-actuator (time-stepping) scheme converges to the same answer
    if device.n_actuators > 1:
        tips = np.tile(vel * t, (device.n_actuators, 1))
        errs = []
        for sub in (2, 8, 32):
            r2 = simulate_device(
                device,
                tips,
                np.full_like(tips, vel),
                FS_HZ,
                friction=fr,
                substeps=sub,
                scheme="timestep",
            )
            errs.append(np.abs(r2.position - res.position).max() * lever)
        # first order in general; here the only event is a re-stick with the tip at constant
        # speed, where sticking up to (a_s/a_k) substeps early costs O(h^2)
        assert errs[-1] < 1e-6 * vel**2 / (2 * a_k)
        assert _slope(1 / np.array([2, 8, 32]), errs) > 0.8


@pytest.mark.parametrize("model", ["coulomb", "lugre-expmid", "lugre-sdirk2"])
def test_free_deceleration_energy_balance(model):
    """Tip at rest, body launched: the work of friction equals the kinetic energy lost."""
    fs_hz, v0 = 1e6, 10e-3  # m/s at the contact radius
    t = np.arange(12001) / fs_hz
    zeros = np.zeros_like(t)
    if model == "coulomb":
        fr: Coulomb | LuGre = Coulomb(viscous_n_s_per_m=1.0)
        scheme = "auto"
    else:
        fr = LuGre()
        scheme = model.split("-")[1]
    res = simulate_device(
        DISK, zeros, zeros, fs_hz, friction=fr, initial_velocity=v0 / R, scheme=scheme
    )
    power = res.friction_force_n * res.velocity * R  # W
    work = float(np.sum(0.5 * (power[1:] + power[:-1])) / fs_hz)
    ke_lost = 0.5 * DISK.inertia_kg_m2 * (res.velocity[0] ** 2 - res.velocity[-1] ** 2)
    assert ke_lost > 0.99 * 0.5 * M_EFF * v0**2  # the body has (almost) stopped
    assert -work == pytest.approx(ke_lost, rel=1e-5)
    if isinstance(fr, Coulomb):  # closed form with viscous damping lam = c/m
        a_k = fr.mu_kinetic * N_TOT / M_EFF
        lam = fr.viscous_n_s_per_m * DISK.n_actuators / M_EFF
        t_stop = math.log1p(lam * v0 / a_k) / lam
        assert res.transition_t_s[0] == pytest.approx(t_stop, rel=1e-12)
        assert res.position[-1] * R == pytest.approx((v0 - a_k * t_stop) / lam, rel=1e-12)


# ---------------------------------------------------------------------------------------------
# Agreement with high-accuracy references, and convergence
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("freq", [50, 120, 200])
@pytest.mark.parametrize("model", ["coulomb", "lugre-expmid", "lugre-sdirk2"])
def test_mean_speed_agrees_with_reference(model, freq):
    saw, dur, fr, ref = _case(model.split("-")[0], freq)
    res = _sim(saw, dur, fr, scheme=model.split("-")[1] if "-" in model else "auto")
    v_ref = _ref_speed(ref, freq)
    assert abs(v_ref) > 0.05  # rad/s: a meaningful speed, as in Fig. 8
    assert res.mean_speed(CYCLES[freq] // 2) == pytest.approx(v_ref, rel=0.01)
    # whole trajectories agree too (to < 0.1 % of the travel)
    x_ref = ref(res.t_s)
    assert np.abs(res.position * R - x_ref).max() < 1e-3 * np.abs(x_ref).max()


def test_coulomb_event_scheme_converges_with_order_two():
    """The event scheme is exact for the Hermite-interpolated tip, whose acceleration error is
    O(H^2): breakaway times, hence positions, converge with order 2 in the sample interval."""
    saw, dur, fr, ref = _case("coulomb", 120)
    rates = np.array([25e3, 50e3, 100e3, 200e3])
    errs = []
    for fs in rates:
        res = _sim(saw, dur, fr, fs)
        errs.append(np.abs(res.position * R - ref(res.t_s)).max())
    assert all(e1 < e0 for e0, e1 in itertools.pairwise(errs))
    assert 1.6 < _slope(1 / rates, errs) < 2.8


@pytest.mark.parametrize("freq", [120, 200])
@pytest.mark.parametrize("scheme", LUGRE_SCHEMES)
def test_lugre_scheme_converges_with_order_two(scheme, freq):
    """Self-convergence in the substep at fixed tip sampling isolates the integrator's order.

    Both schemes are second order: SDIRK2 by construction, the exponential midpoint because it
    is symmetric (implicit midpoint in the body velocity, exact bristle flow at the midpoint
    relative velocity). The expmid refinement multiplies every substep count alike.
    """
    saw, dur, fr, _ = _case("lugre", freq)
    fine = _sim(saw, dur, fr, substeps=64, scheme=scheme).position
    subs = np.array([1, 2, 4, 8, 16])
    errs = [
        np.abs(_sim(saw, dur, fr, substeps=int(s), scheme=scheme).position - fine).max()
        for s in subs
    ]
    assert errs[-1] < errs[0] / 50
    assert 1.5 < _slope(1 / subs, errs) < 3.0


@pytest.mark.parametrize("freq", [50, 120, 200])
def test_lugre_expmid_default_accuracy(freq):
    """Against a tight solution (sdirk2 at 64 substeps, same sampled tip) the default expmid run
    has a mean-speed error below 2e-4 relative and a trajectory error below 2e-4 of the travel
    (measured: 7.5e-5 / 5.9e-6 / 1.1e-5 and 7.2e-5 / 1.5e-5 / 1.1e-5 at 50 / 120 / 200 Hz; the
    default sdirk2 run: 1.0e-5 / 8.8e-7 / 5.8e-5 and 8.2e-6 / 2.8e-6 / 4.7e-5)."""
    saw, dur, fr, _ = _case("lugre", freq)
    tight = _sim(saw, dur, fr, substeps=64, scheme="sdirk2")
    ours = _sim(saw, dur, fr)
    assert ours.scheme == "expmid"
    k = CYCLES[freq] // 2
    assert ours.mean_speed(k) == pytest.approx(tight.mean_speed(k), rel=2e-4)
    travel = np.abs(tight.position).max()
    assert np.abs(ours.position - tight.position).max() < 2e-4 * travel


def test_lugre_expmid_substeps_follow_the_contact_resonance():
    """A 100x stiffer, 10x more damped contact: the default substep count grows with
    omega_c h and the damping rate, and stays accurate; explicit counts that are far too
    coarse are refused."""
    saw, dur, _, _ = _case("lugre", 120)
    stiff = LuGre(sigma0_n_per_m=1e8, sigma1_n_s_per_m=1000.0)
    tight = _sim(saw, dur, stiff, substeps=32, scheme="sdirk2")
    ours = _sim(saw, dur, stiff)
    k = CYCLES[120] // 2
    assert ours.mean_speed(k) == pytest.approx(tight.mean_speed(k), rel=1e-3)
    assert np.abs(ours.position - tight.position).max() < 1e-3 * np.abs(tight.position).max()
    with pytest.raises(ValueError, match="too coarse"):
        _sim(saw, dur, LuGre(sigma0_n_per_m=1e11), substeps=1, scheme="expmid")


# ---------------------------------------------------------------------------------------------
# API behaviour
# ---------------------------------------------------------------------------------------------


def test_result_is_immutable_and_labelled():
    saw, dur, fr, _ = _case("coulomb", 200)
    res = _sim(saw, dur, fr)
    assert (res.position_unit, res.velocity_unit, res.scheme) == ("rad", "rad/s", "event")
    for arr in (res.t_s, res.position, res.velocity, res.stick, res.cycle_step):
        with pytest.raises(ValueError):
            arr[0] = 0
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.period_s = 1.0
    assert res.n_cycles == CYCLES[200]
    assert np.all(res.cycle_back_slip >= 0)
    assert np.allclose(np.sum(res.cycle_step), res.position[-1] - res.position[0], atol=1e-12)
    iv = res.stick_intervals()
    assert iv.shape[1] == 2 and np.all(iv[:, 1] >= iv[:, 0])
    slider = simulate_device(LinearSlider(0.01), saw.pos(res.t_s), saw.vel(res.t_s), FS_HZ)
    assert (slider.position_unit, slider.velocity_unit) == ("m", "m/s")
    with pytest.raises(ValueError, match="period_s"):
        slider.mean_speed()


def test_differing_actuators_use_time_stepping():
    saw = Sawtooth(50e-6, 120)
    _, x, v = saw.samples(FS_HZ, 4 / 120)
    same = simulate_device(
        DISK,
        np.tile(x, (3, 1)),
        np.tile(v, (3, 1)),
        FS_HZ,
        period_s=1 / 120,
        initial_velocity=v[0] / R,
    )
    assert same.scheme == "event"  # identical rows collapse to the exact scheme
    dead = np.vstack([x, x, np.zeros_like(x)])  # one actuator does not move
    dv = np.vstack([v, v, np.zeros_like(v)])
    res = simulate_device(DISK, dead, dv, FS_HZ, period_s=1 / 120, initial_velocity=v[0] / R)
    assert res.scheme == "timestep"
    assert 0 < res.mean_speed() < same.mean_speed()


def test_lugre_differing_actuators_schemes_agree():
    """Three contacts, one on a dead actuator: the per-contact expmid path matches sdirk2."""
    saw = Sawtooth(50e-6, 120)
    _, x, v = saw.samples(FS_HZ, 6 / 120)
    dead = np.vstack([x, x, np.zeros_like(x)])
    dv = np.vstack([v, v, np.zeros_like(v)])
    kw = dict(friction=LuGre(), period_s=1 / 120, initial_velocity=v[0] / R)
    ours = simulate_device(DISK, dead, dv, FS_HZ, **kw)
    tight = simulate_device(DISK, dead, dv, FS_HZ, substeps=32, scheme="sdirk2", **kw)
    same = simulate_device(DISK, np.tile(x, (3, 1)), np.tile(v, (3, 1)), FS_HZ, **kw)
    assert ours.scheme == "expmid"
    assert abs(ours.mean_speed()) > 0.01
    assert ours.mean_speed() == pytest.approx(tight.mean_speed(), rel=1e-3)
    assert abs(ours.mean_speed()) < abs(same.mean_speed())


def _expmid_direct(kernel, x, v, n_contacts):
    """The "expmid" kernel called directly on ``n_contacts`` copies of the tips, each contact
    carrying its share of the paper-like disk's normal force and contact parameters, as
    simulate_device would call it for that many contacts (body at rest at 0)."""
    fr = LuGre()
    n = x.size
    share = DISK.n_actuators / n_contacts
    n_i = N_TOT / n_contacts
    law = lugre.LuGreLaw(
        fr.mu_kinetic * n_i,
        fr.mu_static * n_i,
        fr.sigma0_n_per_m * share,
        fr.sigma1_n_s_per_m * share,
        fr.sigma2_n_s_per_m * share,
        fr.stribeck_velocity_m_per_s,
    )
    w0 = -v[0]
    g0 = law.f_kinetic_n + (law.f_static_n - law.f_kinetic_n) * math.exp(
        -((w0 / law.stribeck_velocity_m_per_s) ** 2)
    )
    z0 = math.copysign(g0, w0) / law.sigma0_n_per_m if w0 != 0.0 else 0.0
    tips = Tips(np.tile(x, (n_contacts, 1)), np.tile(v, (n_contacts, 1)), 1.0 / FS_HZ)
    record = Record.empty(n)
    work = lugre.ExpmidWork.empty(np.full(n_contacts, z0), np.empty((n_contacts, n)))
    nrec = kernel(tips, BodyConstants(M_EFF, R), Start(0.0, 0.0), law, 1, record, work)
    return record, nrec


@pytest.mark.parametrize("freq", [50, 200])
def test_lugre_expmid_single_contact_specialisation_is_the_general_kernel(freq):
    """Identical actuators (one lumped contact) run the "expmid" kernel compiled for one
    contact; the kernel compiled for any number of contacts, on that one contact, gives the
    same record bit for bit (one source: the specialisation only unrolls the contact loops)."""
    saw = Sawtooth(50e-6, freq)
    _, x, v = saw.samples(FS_HZ, 8 / freq)
    ours = simulate_device(DISK, x, v, FS_HZ, friction=LuGre(), period_s=1 / freq)
    rec, nrec = _expmid_direct(lugre.expmid_kernel, x, v, 1)
    assert ours.transition_t_s.size == nrec > 0
    for got, want in (
        (ours.t_s, rec.t_s),
        (ours.position, rec.position),
        (ours.velocity, rec.velocity),
        (ours.friction_force_n, rec.friction_force_n),
        (ours.stick, rec.stick),
        (ours.transition_t_s, rec.transition_t_s[:nrec]),
        (ours.transition_to_stick, rec.transition_to_stick[:nrec]),
    ):
        assert np.array_equal(got, want)


@pytest.mark.parametrize("freq", [50, 200])
def test_lugre_expmid_identical_contacts_agree_with_the_lumped_contact(freq):
    """Three identical contacts, each with a third of the normal force and contact parameters,
    through the general "expmid" kernel: the same motion, friction force, stick flags and
    transitions as the one lumped contact of simulate_device, to rounding (their bristles
    deflect alike, and the three impulses sum to the lumped one)."""
    saw = Sawtooth(50e-6, freq)
    _, x, v = saw.samples(FS_HZ, 8 / freq)
    ours = simulate_device(DISK, x, v, FS_HZ, friction=LuGre(), period_s=1 / freq)
    rec, nrec = _expmid_direct(lugre.expmid_kernel, x, v, 3)
    travel = np.abs(ours.position).max()
    assert np.abs(ours.position - rec.position).max() <= 1e-10 * travel
    assert np.abs(ours.velocity - rec.velocity).max() <= 1e-9 * np.abs(rec.velocity).max()
    f_static = LuGre().mu_static * N_TOT
    assert np.abs(ours.friction_force_n - rec.friction_force_n).max() <= 1e-9 * f_static
    assert np.array_equal(ours.stick, rec.stick)
    assert ours.transition_t_s.size == nrec > 0
    np.testing.assert_allclose(ours.transition_t_s, rec.transition_t_s[:nrec], rtol=0, atol=1e-12)
    assert np.array_equal(ours.transition_to_stick, rec.transition_to_stick[:nrec])


@numba.njit
def _exp_neg_all(x, out):
    for i in range(x.size):
        out[i] = lugre._exp_neg(x[i])


def test_inline_exponential_is_within_two_ulp_of_libm():
    """The kernels' inline exp(-x) agrees with the C library's to 2 units in the last place,
    over the range of the Stribeck factor (x < 40), of the bristle decay, and out to the
    underflow (0 beyond 708)."""
    x = np.concatenate(
        [
            np.linspace(0.0, 1.0, 20_001),
            np.linspace(1.0, 40.0, 20_001),
            np.geomspace(1e-300, 708.0, 4_001),
            [0.5 * math.log(2.0), math.log(2.0), 700.0, 708.0],
        ]
    )
    # where the table entry switches: x = j ln(2) / 256 and its neighbours
    edges = np.arange(1, 4000) * (math.log(2.0) / 256.0)
    x = np.concatenate([x, edges, np.nextafter(edges, 0.0), np.nextafter(edges, 1.0)])
    got = np.empty_like(x)
    _exp_neg_all(x, got)
    want = np.exp(-x)
    assert np.max(np.abs(got - want) / np.spacing(want)) <= 2.0
    beyond = np.array([708.5, 745.0, 1e4, np.inf])
    out = np.empty_like(beyond)
    _exp_neg_all(beyond, out)
    assert np.all(out == 0.0)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_finite_check_of_the_tips(bad):
    """Every sample is checked (the largest finite ones pass), at any place in the record."""
    top = np.finfo(float).max
    ok = np.array([[top, -top, 0.0, 5e-324, -1e308]])
    _simulate._check_finite(ok, "tip_position_m")
    for i in range(5):
        x = ok.copy()
        x[0, i] = bad
        with pytest.raises(ValueError, match="tip_position_m contains NaN or inf"):
            _simulate._check_finite(x, "tip_position_m")


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize(
    ("scheme", "rows"),
    [
        ("expmid", 1),
        ("expmid", 3),
        ("expmid", "differ"),
        ("sdirk2", 1),
        ("sdirk2", 3),
        ("event", 1),
        ("event", 3),
        ("timestep", 1),
        ("timestep", "differ"),
    ],
)
def test_simulate_device_refuses_non_finite_tips(bad, scheme, rows):
    """A NaN or inf anywhere in either tip array is refused by every scheme, naming the array
    (the position if both are bad), with equal rows too (NaN != NaN); the single-contact
    "expmid" kernel, which checks in its second pass, agrees. Outside that path the tips are
    refused before any other argument."""
    n = 400
    t = np.arange(n) / 1e5
    x = 1e-6 * np.sin(2 * np.pi * 300 * t)
    v = 2e-6 * np.pi * 300 * np.cos(2 * np.pi * 300 * t)
    friction = LuGre() if scheme in ("expmid", "sdirk2") else Coulomb()
    for name, which in (("tip_position_m", 0), ("tip_velocity_m_per_s", 1)):
        for i in (0, 1, 57, 200, n - 2, n - 1):
            arrays = [x.copy(), v.copy()]
            arrays[which][i] = bad
            if rows == 3:
                arrays = [np.tile(a, (3, 1)) for a in arrays]
            elif rows == "differ":
                arrays = [np.vstack([a, 0.9 * a, 1.1 * a]) for a in arrays]
            with pytest.raises(ValueError, match=f"{name} contains NaN or inf"):
                simulate_device(DISK, *arrays, 1e5, friction=friction, scheme=scheme)
            both = [a.copy() for a in arrays]
            both[1 - which][..., i] = bad
            with pytest.raises(ValueError, match="tip_position_m contains NaN or inf"):
                simulate_device(DISK, *both, 1e5, friction=friction, scheme=scheme)
            if scheme != "expmid" or rows == "differ":
                with pytest.raises(ValueError, match=f"{name} contains NaN or inf"):
                    simulate_device(DISK, *arrays, -1.0, friction=friction, scheme=scheme)


def test_non_finite_tips_are_refused_without_integrating_the_rest():
    """The single-contact "expmid" kernel stops where the state turns NaN: a long record with
    a NaN at its start is refused, and a huge but finite tip velocity at the start is no
    OverflowError in the initial bristle state."""
    n = 400_000
    x, v = np.zeros(n), np.zeros(n)
    v[0] = np.nan
    with pytest.raises(ValueError, match="tip_velocity_m_per_s contains NaN or inf"):
        simulate_device(DISK, x, v, 1e5, friction=LuGre())
    v[0] = 1e200
    res = simulate_device(DISK, x[:50], v[:50], 1e5, friction=LuGre())
    assert res.position.size == 50


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: RotaryDisk(-1.0, 0.02, 0.03), "inertia_kg_m2"),
        (lambda: RotaryDisk(2e-5, 0.0, 0.03), "contact_radius_m"),
        (lambda: RotaryDisk(2e-5, 0.02, 0.03, n_actuators=0), "n_actuators"),
        (lambda: LinearSlider(0.01, preload_n=-1.0), "preload_n"),
        (lambda: Coulomb(mu_static=0.2, mu_kinetic=0.3), "mu_static"),
        (lambda: LuGre(stribeck_velocity_m_per_s=0.0), "stribeck"),
        (lambda: simulate_device(DISK, np.zeros(10), np.zeros(9), 1e5), "shape"),
        (lambda: simulate_device(DISK, np.r_[np.zeros(9), np.nan], np.zeros(10), 1e5), "NaN"),
        (lambda: simulate_device(DISK, np.zeros(10), np.r_[np.inf, np.zeros(9)], 1e5), "NaN"),
        (lambda: simulate_device(DISK, np.zeros((2, 10)), np.zeros((2, 10)), 1e5), "n_actuators"),
        (lambda: simulate_device(DISK, np.zeros(10), np.zeros(10), 1e5, substeps=0), "substeps"),
        (
            lambda: simulate_device(
                DISK, np.zeros(10), np.zeros(10), 1e5, friction=LuGre(), scheme="event"
            ),
            "scheme",
        ),
        (lambda: simulate_device(DISK, np.zeros(10), np.zeros(10), 1e5, scheme="expmid"), "LuGre"),
        (
            lambda: simulate_device(
                DISK, np.zeros(10), np.zeros(10), 1e5, friction=LuGre(), substeps=0
            ),
            "substeps",
        ),
    ],
)
def test_validation_messages(make, match):
    with pytest.raises(ValueError, match=match) as info:
        make()
    assert "\n" not in str(info.value)


def _cycle_metrics_by_merging(t, x, v, period):
    """Independent reference for _cycle_metrics: boundary positions by scipy's cubic Hermite
    spline, backward travel by walking the merged sequence of samples and boundaries."""
    from scipy.interpolate import CubicHermiteSpline

    n_cycles = math.floor((t[-1] - t[0]) / period * (1.0 + 1e-12) + 1e-9)
    tb = t[0] + period * np.arange(n_cycles + 1)
    tb[-1] = min(tb[-1], t[-1])
    xb = CubicHermiteSpline(t, x, v)(tb)
    # merged in time order, a boundary after a sample at the same time
    samples = [(ti, 0, xi) for ti, xi in zip(t, x, strict=True)]
    bounds = [(tj, 1, xj) for tj, xj in zip(tb, xb, strict=True)]
    events = sorted(samples + bounds)
    back = np.zeros(n_cycles)
    j = -1
    prev = None
    for _, is_boundary, xi in events:
        if prev is not None and 0 <= j < n_cycles:
            back[j] += max(prev - xi, 0.0)
        prev = xi
        if is_boundary:
            j += 1
    return tb[:-1], np.diff(xb), back


@given(
    steps=st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=60),
    period_samples=st.floats(0.7, 25.0),
    on_grid=st.booleans(),
)
@settings(max_examples=200, deadline=None)
def test_cycle_metrics_against_merging(steps, period_samples, on_grid):
    """Cycle steps and back-slips equal an independent merge of samples and boundaries, also
    with boundaries on sample times (on_grid) and cycles shorter than a sample interval."""
    h = 1e-5
    x = np.cumsum(np.r_[0.0, steps])
    v = np.gradient(x, h) * np.cos(np.arange(x.size))  # any velocities: only interpolated
    t = np.arange(x.size) * h
    period = (round(period_samples) or 1) * h if on_grid else period_samples * h
    n_cycles = math.floor((t[-1] - t[0]) / period * (1.0 + 1e-12) + 1e-9)
    assume(n_cycles >= 1)
    start, step, back = result.cycle_metrics(t, x, v, period)
    r_start, r_step, r_back = _cycle_metrics_by_merging(t, x, v, period)
    np.testing.assert_allclose(start, r_start, rtol=0, atol=1e-18)
    np.testing.assert_allclose(step, r_step, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(back, r_back, rtol=1e-12, atol=1e-12)
    assert np.all(back >= 0.0)


@numba.njit
def _rate_fast_all(w, law, lam, dlam):
    bristle = lugre._bristle_constants(law)
    for i in range(w.size):
        lam[i], dlam[i] = lugre._lugre_rate_fast(w[i], bristle)


def test_kernels_lugre_rate_against_the_friction_module():
    """The expmid kernels' lam(w) = sigma0 |w| / g(w) and its derivative equal lugre_rate's (the
    plain form sdirk2 uses) to rounding, the derivative also a central difference of lam, on
    both sides of 0 and where the Stribeck exponential falls under the rounding of F_C
    (|w| = 6.32 v_s)."""
    from stickslip._device.lugre import lugre_rate

    fr = LuGre()
    n = DISK.normal_force_n
    f_kin, f_sta = fr.mu_kinetic * n, fr.mu_static * n
    sigma0, vs = fr.sigma0_n_per_m * DISK.n_actuators, fr.stribeck_velocity_m_per_s
    law = lugre.LuGreLaw(f_kin, f_sta, sigma0, 0.0, 0.0, vs)
    w = np.concatenate(
        [
            np.linspace(-8 * vs, 8 * vs, 4001),
            [0.0, 1e-300, -1e-300, 1e-12 * vs, -1e-12 * vs],
            math.sqrt(40.0) * vs * np.array([1 - 1e-9, 1 + 1e-9, -1 + 1e-9, -1 - 1e-9]),
        ]
    )
    lam, dlam = np.empty_like(w), np.empty_like(w)
    _rate_fast_all(w, law, lam, dlam)
    ref = np.array([lugre_rate(x, f_kin, f_sta, sigma0, vs) for x in w])
    np.testing.assert_allclose(lam, ref[:, 0], rtol=1e-14, atol=0)
    np.testing.assert_allclose(dlam, ref[:, 1], rtol=1e-13, atol=1e-16 * sigma0 / f_kin)
    away = np.abs(w) > 1e-3 * vs  # off the kink: the derivative of the computed lam
    dw = 1e-6 * vs
    lp, lm, tmp = np.empty_like(w), np.empty_like(w), np.empty_like(w)
    _rate_fast_all(w + dw, law, lp, tmp)
    _rate_fast_all(w - dw, law, lm, tmp)
    np.testing.assert_allclose(((lp - lm) / (2 * dw))[away], dlam[away], rtol=1e-6)


@numba.njit
def _tip_midpoint_all(p0, p1, v0, v1, ih, out):
    for i in range(p0.size):
        out[i] = numerics.tip_midpoint(p0[i], p1[i], v0[i], v1[i], ih)


def test_tip_midpoint_is_the_hermite_velocity_halfway():
    """The kernels' closed form of the tip velocity at a sample's midpoint equals the derivative
    of scipy's cubic Hermite spline there."""
    from scipy.interpolate import CubicHermiteSpline

    rng = np.random.default_rng(3)
    h = 1e-5
    p0, p1 = rng.normal(size=(2, 200)) * 1e-6
    v0, v1 = rng.normal(size=(2, 200)) * 1e-1
    got = np.empty(200)
    _tip_midpoint_all(p0, p1, v0, v1, 1.0 / h, got)
    want = [
        CubicHermiteSpline([0.0, h], [a, b], [c, d])(0.5 * h, 1)
        for a, b, c, d in zip(p0, p1, v0, v1, strict=True)
    ]
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
