"""Actuator simulation against closed forms and python-control."""

import control
import numpy as np
import pytest
import scipy.linalg

import stickslip as ss

FS = 100_000.0


def test_first_order_step_zoh_is_exact():
    k, tau = 2.0, 1e-3
    m = ss.ActuatorModel.from_zpk([], [-1 / tau], k / tau)
    u = np.ones(2000)
    r = ss.simulate(m, u, FS, hold="zoh")
    np.testing.assert_allclose(r.y, k * (1 - np.exp(-r.t_s / tau)), atol=1e-13)


def test_second_order_sine_steady_state_cubic_hold():
    wn, zeta = 2 * np.pi * 400, 0.05
    p = -zeta * wn + 1j * wn * np.sqrt(1 - zeta**2)
    m = ss.ActuatorModel.from_zpk([], [p, np.conj(p)], wn**2)
    f = 150.0
    t = np.arange(20000) / FS
    r = ss.simulate(m, np.sin(2 * np.pi * f * t), FS)
    g = m.frequency_response(f)
    expected = np.abs(g) * np.sin(2 * np.pi * f * t + np.angle(g))
    late = t > 0.15  # transient decays as exp(-zeta wn t): e^-18.8
    assert np.max(np.abs(r.y[late] - expected[late])) < 1e-8
    # dy is the exact derivative of y
    dexp = np.abs(g) * 2 * np.pi * f * np.cos(2 * np.pi * f * t + np.angle(g))
    assert np.max(np.abs(r.dy[late] - dexp[late])) < 1e-8 * 2 * np.pi * f


def test_matches_control_forced_response(paper):
    rng = np.random.default_rng(1)
    t = np.arange(5000) / FS
    u = np.cumsum(rng.normal(size=t.size)) * 0.1
    ours = ss.simulate(paper, u, FS, hold="foh")
    ref = control.forced_response(paper.to_control(), T=t, U=u)
    np.testing.assert_allclose(ours.y, np.squeeze(ref.outputs), atol=1e-9 * np.max(np.abs(u)))


def test_cubic_hold_converges_at_fourth_order(paper):
    # a smooth input: error vs a fine-step reference falls ~16x per halving of the step
    def run(fs):
        t = np.arange(int(0.02 * fs)) / fs
        u = np.sin(2 * np.pi * 700 * t) * (1 - np.cos(2 * np.pi * 50 * t))
        return ss.simulate(paper, u, fs).y, int(fs // 10_000)

    ref, _step = run(640_000.0)
    errs = []
    for fs in (20_000.0, 40_000.0, 80_000.0):
        y, _k = run(fs)
        stride = int(640_000 / fs)
        errs.append(np.max(np.abs(y - ref[::stride][: y.size])))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 3.5), orders


def test_free_response_from_given_state(paper):
    st = paper.state_space()
    x0 = np.arange(1.0, 7.0)
    r = ss.simulate(paper, np.zeros(3000), FS, x0=x0)
    for k in (0, 1000, 2999):
        expected = st.c @ scipy.linalg.expm(st.a * k / FS) @ x0
        assert r.y[k] == pytest.approx(expected[0], rel=1e-9, abs=1e-12)


def test_blocks_continue_from_final_state(paper):
    rng = np.random.default_rng(2)
    u = rng.normal(size=4000)
    whole = ss.simulate(paper, u, FS, hold="zoh")
    a = ss.simulate(paper, u[:2000], FS, hold="zoh")
    b = ss.simulate(paper, u[1999:], FS, hold="zoh", x0=a.final_state)
    np.testing.assert_allclose(np.r_[a.y, b.y[1:]], whole.y, rtol=1e-10, atol=1e-12)


def test_bad_inputs(paper):
    with pytest.raises(ss.StickslipError, match="non-finite"):
        ss.simulate(paper, [0.0, np.nan], FS)
    with pytest.raises(ss.StickslipError, match="6 entries"):
        ss.simulate(paper, [0.0, 1.0], FS, x0=[1.0])
    with pytest.raises(ss.StickslipError, match="hold"):
        ss.simulate(paper, [0.0, 1.0, 2.0, 3.0], FS, hold="spline")
