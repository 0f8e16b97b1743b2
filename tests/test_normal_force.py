"""Normal-force modulation (issue 14): the vertical tip motion and a varying normal force in
every friction scheme."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import stickslip as ss
from stickslip._errors import StickslipError
from stickslip._motor.motor import motor_tips, normal_forces

FS = 100_000.0
DISK = ss.RotaryDisk(inertia_kg_m2=1.44e-5, contact_radius_m=0.027, mass_kg=0.034)


def _tips(f0: float = 150.0, n: int = 1501) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A smooth periodic tip motion (a few sawtooth harmonics) and its acceleration."""
    t = np.arange(n) / FS
    k = np.arange(1, 6)[:, None]
    w = 2 * np.pi * f0 * k
    a = 16e-6 / k
    return (
        (a * np.sin(w * t)).sum(0),
        (a * w * np.cos(w * t)).sum(0),
        (-a * w * w * np.sin(w * t)).sum(0),
    )


def _normal(n: int, depth: float, f_hz: float = 450.0) -> np.ndarray:
    """The static load per contact modulated by ``depth`` at ``f_hz`` (N)."""
    t = np.arange(n) / FS
    return DISK.normal_force_n / 3 * (1.0 + depth * np.sin(2 * np.pi * f_hz * t + 0.3))


CASES = [
    ("event", ss.Coulomb(0.6, 0.2), False),
    ("timestep", ss.Coulomb(0.6, 0.2, 0.01), True),
    ("expmid", ss.LuGre(mu_static=0.6, mu_kinetic=0.2), False),
    ("expmid", ss.LuGre(mu_static=0.6, mu_kinetic=0.2), True),
    ("sdirk2", ss.LuGre(mu_static=0.6, mu_kinetic=0.2), True),
]


@pytest.mark.parametrize(("scheme", "friction", "differ"), CASES)
def test_static_normal_force_is_bit_identical(scheme, friction, differ):
    x, v, _ = _tips(n=801)
    if differ:
        x, v = np.vstack([x, 1.03 * x, 0.98 * x]), np.vstack([v, 1.03 * v, 0.98 * v])
    n0 = np.full(x.shape, DISK.normal_force_n / 3)
    kw = dict(friction=friction, scheme=scheme, initial_velocity=0.01)
    a = ss.simulate_device(DISK, x, v, FS, **kw)
    b = ss.simulate_device(DISK, x, v, FS, normal_force_n=n0, **kw)
    for name in ("position", "velocity", "friction_force_n", "stick", "transition_t_s"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    # and a modulated force changes the motion
    c = ss.simulate_device(DISK, x, v, FS, normal_force_n=_normal(x.shape[-1], 0.5) + 0 * x, **kw)
    assert not np.allclose(c.velocity, a.velocity, rtol=0, atol=1e-4)


def _lugre_reference(x, v, acc, normal, friction):
    """solve_ivp (Radau, tight tolerance) of the body and one LuGre contact carrying the
    three actuators, the tip motion and the normal force given as smooth functions."""
    t_s = np.arange(x.size) / FS
    m_eff = DISK.effective_mass_kg
    s0, s1, s2 = (3 * friction.sigma0_n_per_m, 3 * friction.sigma1_n_s_per_m, 0.0)
    vs = friction.stribeck_velocity_m_per_s

    def rhs(t, y):
        k = np.arange(1, 6)
        w = 2 * np.pi * 150.0 * k
        vt = (16e-6 / k * w * np.cos(w * t)).sum()
        n_tot = DISK.normal_force_n * (1.0 + 0.5 * np.sin(2 * np.pi * 450.0 * t + 0.3))
        fc, fs = friction.mu_kinetic * n_tot, friction.mu_static * n_tot
        wr = y[1] - vt
        g = fc + (fs - fc) * np.exp(-((wr / vs) ** 2))
        zd = wr - s0 * abs(wr) * y[2] / g
        f = -(s0 * y[2] + s1 * zd + s2 * wr)
        return [y[1], f / m_eff, zd]

    # the scheme's start: the bristles in steady sliding at the initial relative velocity
    v_start = 0.01 * DISK.lever_m
    w0 = v_start - v[0]
    n0 = normal[0] * 3
    g0 = friction.mu_kinetic * n0 + (friction.mu_static - friction.mu_kinetic) * n0 * np.exp(
        -((w0 / vs) ** 2)
    )
    z0 = np.sign(w0) * g0 / s0
    sol = solve_ivp(
        rhs, (0, t_s[-1]), [0.0, v_start, z0], method="Radau",
        t_eval=t_s, rtol=1e-10, atol=1e-14, max_step=2e-6,
    )  # fmt: skip
    assert sol.success
    return sol.y[1] / DISK.lever_m


@pytest.fixture(scope="module")
def lugre_case():
    x, v, acc = _tips(n=601)
    fr = ss.LuGre(mu_static=0.6, mu_kinetic=0.2)
    normal = _normal(x.size, 0.5)
    return x, v, fr, normal, _lugre_reference(x, v, acc, normal, fr)


@pytest.mark.parametrize("scheme", ["expmid", "sdirk2"])
def test_lugre_modulated_normal_force_matches_solve_ivp(scheme, lugre_case):
    x, v, fr, normal, ref = lugre_case
    res = ss.simulate_device(
        DISK, x, v, FS, friction=fr, scheme=scheme, normal_force_n=normal,
        initial_velocity=0.01, substeps=8,
    )  # fmt: skip
    err = np.max(np.abs(res.velocity - ref))
    scale = np.max(np.abs(ref))
    assert err <= 2e-3 * scale, (err, scale)
    static = ss.simulate_device(DISK, x, v, FS, friction=fr, scheme=scheme, initial_velocity=0.01)
    assert np.max(np.abs(static.velocity - ref)) > 10 * err  # the modulation matters


def test_coulomb_event_and_timestep_agree_with_lift_off():
    x, v, _ = _tips(n=1501)
    normal = _normal(x.size, 1.6)  # negative part of every 450 Hz cycle: lift-off
    assert (normal < 0).any()
    fr = ss.Coulomb(0.6, 0.2)
    kw = dict(friction=fr, initial_velocity=0.01, normal_force_n=normal)
    ev = ss.simulate_device(DISK, x, v, FS, scheme="event", **kw)
    ts = ss.simulate_device(DISK, x, v, FS, scheme="timestep", substeps=256, **kw)
    scale = np.max(np.abs(ev.velocity))
    assert np.max(np.abs(ev.velocity - ts.velocity)) <= 1e-3 * scale  # measured ~1e-4
    # while every contact is lifted off, no friction acts: the body coasts
    off = np.flatnonzero((normal[:-1] < 0) & (normal[1:] < 0))
    run = off[np.diff(off, prepend=-2) == 1]  # intervals whose predecessor is lifted off too
    k = run[len(run) // 2]
    assert ev.velocity[k + 1] == pytest.approx(ev.velocity[k], rel=1e-12, abs=1e-15)
    assert ev.friction_force_n[k + 1] == 0.0


def test_normal_force_refused_with_a_clear_message():
    x, v, _ = _tips(n=101)
    with pytest.raises(StickslipError, match="normal_force_n has shape"):
        ss.simulate_device(DISK, x, v, FS, normal_force_n=np.ones(50))
    bad = np.ones(101)
    bad[3] = np.nan
    with pytest.raises(StickslipError, match="NaN"):
        ss.simulate_device(DISK, x, v, FS, normal_force_n=bad)


def test_modal_residues_are_the_limits_of_the_model():
    model = ss.paper_model()
    pairs = ss.modal_pairs(model)
    assert [round(abs(p) * model.s_scale / 2 / np.pi) for p, _ in pairs] == [454, 508]
    for p, r in pairs:
        eps = 1e-7 * abs(p)
        s = p + eps
        f_hz = s * model.s_scale / (2j * np.pi)
        from stickslip._model.model import _eval_zpk

        g = _eval_zpk(np.array([s]), model.zeros, model.poles, model.gain)[0]
        assert (s - p) * g == pytest.approx(r, rel=1e-5), f_hz


@pytest.fixture(scope="module")
def paper():
    dev, drv = ss.load_device(ss.paper_device_path())
    return dev, drv, ss.paper_model()


def test_vertical_basis_is_the_tip_acceleration(paper):
    dev, drv, model = paper
    dev = replace(dev, vertical=None)  # the shipped device's coupling off: the static load
    d = replace(dev, vertical=ss.VerticalCoupling())
    tips = motor_tips(d, model, 120.0, "dc-gain", drv)
    basis = tips.vertical_basis
    assert basis is not None and basis.shape[0] == 4  # two modes, tilt, tracking error
    # the tilt term is the tip acceleration: the derivative of the simulated tip velocity
    acc = np.gradient(tips.vel_m_per_s, 1 / drv.sample_rate_hz) / 1e-6
    inner = slice(5, -5)
    scale = np.max(np.abs(basis[2, 0]))
    assert np.max(np.abs(basis[2, 0][inner] - acc[inner])) <= 2e-3 * scale
    # the tip is the sum of its modal terms and the rest: the modes carry the ringing
    assert np.max(np.abs(basis[0, 0])) > 0.1 * scale
    # all-zero coupling: the static load, the same speed as no coupling
    assert normal_forces(d, tips) is None
    _, p0 = ss.simulate_motor(dev, model, 120.0, "dc-gain", drv)
    _, p1 = ss.simulate_motor(d, model, 120.0, "dc-gain", drv, tips=tips)
    assert p1.speed == p0.speed
    # a participation of the 454 Hz mode moves the normal force and the speed
    d2 = replace(dev, vertical=ss.VerticalCoupling(participations=(-0.04,)))
    nf = normal_forces(d2, tips)
    assert nf is not None and np.ptp(nf) > 0.1 * dev.body.normal_force_n / 3
    _, p2 = ss.simulate_motor(d2, model, 120.0, "dc-gain", drv, tips=tips)
    assert abs(p2.speed - p0.speed) > 0.02
    with pytest.raises(StickslipError, match="at most 2"):
        normal_forces(replace(dev, vertical=ss.VerticalCoupling((0.1, 0.1, 0.1))), tips)
    with pytest.raises(StickslipError, match="without the vertical motion"):
        normal_forces(d2, motor_tips(dev, model, 120.0, "dc-gain", drv))


def test_vertical_table_round_trips_and_bad_tables_are_refused(tmp_path, paper):
    from stickslip._motor.devicefile import device_from_dict, device_to_dict

    dev, drv, _ = paper
    dev = replace(dev, vertical=None)
    d = replace(dev, vertical=ss.VerticalCoupling((-0.04, 0.01), tilt=0.002, tracking=-0.03))
    path = tmp_path / "d.toml"
    ss.save_device(d, path, drive=drv)
    assert "[vertical]" in path.read_text()
    assert ss.load_device(path)[0] == d
    assert "vertical" not in device_to_dict(dev)  # no table without a coupling
    data = device_to_dict(d)
    for bad, msg in (
        ({"participations": "x"}, "participations must be an array"),
        ({"tilt": "x"}, "tilt in \\[vertical\\] must be a finite number"),
        ({"spin": 1.0}, "spin"),
    ):
        with pytest.raises(StickslipError, match=msg):
            device_from_dict({**data, "vertical": bad}, source="d.toml")


def test_vertical_parameters_are_sweep_axes_and_free_names(paper):
    from stickslip._motor.parameters import (
        FREE_PARAMETERS,
        MOTOR_AXES,
        SIGNED_PARAMETERS,
        get_parameter,
        set_parameters,
    )

    dev, drv, _ = paper
    dev = replace(dev, vertical=None)
    names = ("participation_1", "participation_2", "tilt", "tracking")
    assert set(names) <= set(MOTOR_AXES) and set(names) <= set(FREE_PARAMETERS)
    assert set(names) == SIGNED_PARAMETERS
    assert get_parameter(dev, drv, "participation_2") == 0.0  # no coupling: all zero
    d, _ = set_parameters(dev, drv, {"participation_2": -0.05, "tracking": 0.01})
    assert d.vertical == ss.VerticalCoupling((0.0, -0.05), tracking=0.01)
    assert get_parameter(d, drv, "participation_2") == -0.05
    assert d.friction == dev.friction and d.body == dev.body


def test_calibrate_fits_a_signed_participation(paper):
    dev, drv, model = paper
    dev = replace(dev, vertical=None)
    truth = replace(dev, vertical=ss.VerticalCoupling((-0.03,)))
    f, m = 110.0, "dc-gain"
    speed = ss.motor_speed(truth, model, f, m, drv).speed
    data = ss.SpeedData(np.array([f]), (m,), np.array([speed]), np.array([1.0]))
    cal = ss.calibrate(
        data, model, dev, drv, free=("participation_1",), max_evaluations=24, n_global=8
    )
    fitted = cal.device.vertical.participations[0]
    assert fitted < 0  # the sign the speed asks for, from a start at 0
    assert abs(cal.points[0]["fitted"] - speed) < 0.01


def test_tracking_term_with_actuator_gains_is_each_tips_own_error(paper):
    """With gains g_i the tip is g_i y: its tracking error is (g_i y - y_d), and the mode and
    tilt terms scale with g_i (review finding: the tracking term was scaled whole)."""
    dev, drv, model = paper
    gains = (1.0, 0.9, 1.1)
    coupling = ss.VerticalCoupling(tilt=0.002, tracking=0.01)
    d = replace(dev, vertical=coupling, actuator_gains=gains)
    tips = motor_tips(d, model, 120.0, "dc-gain", drv)
    basis = tips.vertical_basis
    assert basis is not None
    t_dd, err_dd = basis[2, 0], basis[3, 0]  # y'' and (y - y_d)'' of the ungained tip, um/s^2
    yd_dd = t_dd - err_dd
    nf = normal_forces(d, tips)
    n0 = dev.body.normal_force_n / dev.body.n_actuators
    m_i = dev.body.mass_kg / dev.body.n_actuators
    for i, g in enumerate(gains):
        z_dd = g * coupling.tilt * t_dd + coupling.tracking * (g * t_dd - yd_dd)
        expected = n0 + m_i * z_dd * 1e-6
        assert np.allclose(nf[i], expected, rtol=1e-12, atol=1e-12 * n0)
    # a gain of 1 is the device without gains
    ref = normal_forces(replace(d, actuator_gains=None), tips)
    assert np.allclose(nf[0], ref[0], rtol=1e-12, atol=1e-12 * n0)
