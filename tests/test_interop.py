"""Models from and to python-control and scipy.signal, at every boundary (issue 16 item 2)."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.signal

import stickslip as ss
from stickslip._model.model import as_model

F = np.array([0.0, 50.0, 300.0, 454.0, 508.0, 2000.0])


@pytest.fixture(scope="module")
def paper_systems(paper_rad_s):
    m = paper_rad_s
    z, p, k = m.zeros_rad_s(), m.poles_rad_s(), m.gain_rad_s()
    return {
        "control.ss": m.to_control(),
        "control.tf": control.tf(*scipy.signal.zpk2tf(z, p, k)),
        "scipy.zpk": scipy.signal.ZerosPolesGain(z, p, k),
        "scipy.tf": scipy.signal.TransferFunction(*scipy.signal.zpk2tf(z, p, k)),
        # a well-conditioned realization (a companion form in rad/s spans ~25 orders of
        # magnitude and loses the response: that is the caller's numerics, not ours)
        "scipy.ss": scipy.signal.StateSpace(*(lambda s: (s.a, s.b, s.c, s.d))(m.state_space())),
    }


@pytest.fixture(scope="module")
def paper_rad_s():
    return ss.paper_model()


@pytest.mark.parametrize("kind", ["control.ss", "control.tf", "scipy.zpk", "scipy.tf", "scipy.ss"])
def test_every_constructor_takes_every_kind(paper_systems, paper_rad_s, kind):
    system = paper_systems[kind]
    want = paper_rad_s.frequency_response(F)
    for build in (as_model, ss.ActuatorModel.from_control, ss.ActuatorModel.from_scipy):
        got = build(system).frequency_response(F)
        np.testing.assert_allclose(got, want, rtol=1e-6)


@pytest.mark.parametrize("kind", ["control.tf", "scipy.zpk"])
def test_feedforward_and_motor_take_foreign_models(paper_systems, paper_rad_s, kind):
    system = paper_systems[kind]
    traj = ss.periodic_trajectory(
        ss.Sawtooth(0.8), frequency_hz=200, amplitude=50, sample_rate_hz=100_000, cycles=2
    )
    ours = ss.feedforward(paper_rad_s, traj, ss.ExactInverse())
    theirs = ss.feedforward(system, traj, ss.ExactInverse())
    np.testing.assert_allclose(theirs.input, ours.input, rtol=1e-5, atol=1e-6)
    device, drive = ss.load_device(ss.paper_device_path())
    a = ss.motor_speed(device, paper_rad_s, 180.0, "inverse", drive)
    b = ss.motor_speed(device, system, 180.0, "inverse", drive)
    assert b.speed == pytest.approx(a.speed, rel=1e-4)


@pytest.mark.parametrize(
    ("system", "message"),
    [
        (control.tf([1.0], [1.0, 0.5], 1e-3), "discrete-time"),
        (scipy.signal.dlti([1.0], [1.0, 0.5], dt=1e-3), "discrete-time"),
        (control.ss(-np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2))), "2 inputs and 2 outputs"),
        ([1, 2, 3], "expected an actuator model, got list"),
    ],
)
def test_discrete_mimo_and_other_objects_are_refused(system, message):
    with pytest.raises(ss.ModelError, match=message) as info:
        as_model(system)
    assert "\n" not in str(info.value)


def test_discrete_model_converts_back(paper_rad_s):
    d = paper_rad_s.discretize(20_000.0)
    f = np.array([10.0, 200.0, 480.0, 3000.0])
    z = np.exp(2j * np.pi * f / 20_000.0)
    s_sys, c_sys = d.to_scipy(), d.to_control()
    assert s_sys.dt == c_sys.dt == pytest.approx(1 / 20_000.0)
    for a, b, c, dd in ((s_sys.A, s_sys.B, s_sys.C, s_sys.D), (c_sys.A, c_sys.B, c_sys.C, c_sys.D)):
        n = a.shape[0]
        h = [(c @ np.linalg.solve(zk * np.eye(n) - a, b))[0, 0] + dd[0, 0] for zk in z]
        np.testing.assert_allclose(h, d.frequency_response(f), rtol=1e-8)


def test_simulate_takes_foreign_models(paper_systems, paper_rad_s):
    u = np.sin(2 * np.pi * 300 * np.arange(2000) / 100_000.0)
    want = ss.simulate(paper_rad_s, u, 100_000.0).y
    got = ss.simulate(paper_systems["control.ss"], u, 100_000.0).y
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-9 * np.max(np.abs(want)))
