"""Hold-aware inversion against an independent sampled simulation.

The reference is scipy's exact discretization (``scipy.signal.cont2discrete`` with ``"zoh"`` or
``"foh"``) of the model's state space, simulated with ``scipy.signal.dlsim`` from rest for long
enough to reach the periodic steady state: nothing of stickslip's simulator or held model is
used there. Paper numbers: the sampling zero of the zero-order-hold model is at z = -3.84 at
10 kHz, -1.65 at 100 kHz, -1.31 at 200 kHz (PHYSICS.md); the cubic (smooth) exact input played
through a zero-order hold misses the 200 Hz sawtooth (ramp fraction 0.8, 50 um) by 0.24 um at
100 kHz, 1.17 um at 20 kHz and 2.34 um at 10 kHz (issue 12).
"""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
import scipy.signal
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import stickslip as ss
from _helpers import run
from stickslip._errors import StickslipError
from stickslip._feedforward.held import HeldInverse, HeldModel, inversion_response
from stickslip._feedforward.registry import NAMES, method_for
from stickslip._feedforward.stable import held_preview_needed_s

RATES = (10_000.0, 20_000.0, 100_000.0)


def _traj(fs, periodic=True, **kw):
    args = dict(frequency_hz=200.0, amplitude=50.0, sample_rate_hz=fs, derivatives=3)
    args.update(kw)
    if periodic:
        return ss.periodic_trajectory(ss.Sawtooth(0.8), cycles=1, **args)
    return ss.finite_move(ss.Sawtooth(0.8), cycles=2, **args)


def _discrete(model, fs, hold):
    s = model.state_space()
    return scipy.signal.cont2discrete((s.a, s.b, s.c, np.array([[s.d]])), 1 / fs, method=hold)


def _dlsim_steady(model, u_period, fs, hold, periods=None):
    """The last period of the response to the repeated period, from rest (scipy only)."""
    a, b, c, d, _ = _discrete(model, fs, hold)
    reps = periods or 1 + int(np.ceil(model.settling_time_s(1e-12) * fs / u_period.size))
    u = np.tile(u_period, reps)
    _, y, _ = scipy.signal.dlsim((a, b, c, d, 1 / fs), u[:, None])
    return y[-u_period.size :, 0]


def _dlsim(model, u, fs, hold):
    a, b, c, d, _ = _discrete(model, fs, hold)
    _, y, _ = scipy.signal.dlsim((a, b, c, d, 1 / fs), np.asarray(u)[:, None])
    return y[:, 0]


# ---------------------------------------------------------------------------- the held model
@pytest.mark.parametrize("hold", ["zoh", "foh"])
@pytest.mark.parametrize("fs", RATES)
def test_held_response_is_scipys_discretization(paper, hold, fs):
    a, b, c, d, _ = _discrete(paper, fs, hold)
    f = np.array([0.0, 13.0, 200.0, 455.0, 466.0, 508.0, 1900.0, 0.45 * fs])
    z = np.exp(2j * np.pi * f / fs)
    eye = np.eye(a.shape[0])
    ref = np.array([(c @ np.linalg.solve(zi * eye - a, b) + d)[0, 0] for zi in z])
    got = HeldModel.of(paper, fs, hold).frequency_response(f)
    np.testing.assert_allclose(got, ref, rtol=1e-9)
    assert got[0].real == pytest.approx(paper.dc_gain, rel=1e-12)


@pytest.mark.parametrize(("fs", "zero"), [(10e3, -3.84), (100e3, -1.65), (200e3, -1.31)])
def test_sampling_zero_is_the_papers(paper, fs, zero):
    inv = HeldInverse.of(paper, fs, "zoh")
    assert inv.outside_zeros.size == 1
    assert inv.outside_zeros[0].real == pytest.approx(zero, abs=0.006)
    # the taps of B^-1 sum to its unit DC gain and decay like |z|^-m
    h = inv.taps(200)
    assert np.sum(h) == pytest.approx(1.0, abs=1e-12)
    assert abs(h[11] / h[10]) == pytest.approx(1 / abs(inv.outside_zeros[0]), rel=1e-9)


def test_cubic_response_is_the_continuous_one(paper):
    f = np.array([10.0, 200.0, 500.0])
    np.testing.assert_array_equal(
        inversion_response(paper, f, 1e5, "cubic"), paper.frequency_response(f)
    )


# ---------------------------------------------------------------------------- the target
def test_smooth_input_through_a_zoh_misses_as_the_issue_says(paper):
    """The baseline: today's (cubic) exact input, played through a zero-order hold."""
    for fs, miss in ((100e3, 0.24), (20e3, 1.17), (10e3, 2.34)):
        tr = _traj(fs)
        u = ss.feedforward(paper, tr, ss.ExactInverse()).input
        err = np.max(np.abs(_dlsim_steady(paper, u, fs, "zoh") - tr.y))
        assert err == pytest.approx(miss, rel=0.03)


@pytest.mark.parametrize("hold", ["zoh", "foh"])
@pytest.mark.parametrize("fs", RATES)
@pytest.mark.parametrize("name", ["inverse", "periodic", "noncausal", "optimal"])
def test_held_inverse_tracks_the_200hz_drive(paper, name, fs, hold):
    """The issue's target: < 1e-6 of the range on the periodic steady state, checked by an
    independent scipy simulation of the held model from rest."""
    tr = _traj(fs)
    ff = ss.feedforward(paper, tr, method_for(name, paper, {"hold": hold}))
    assert ff.hold == hold
    err = np.max(np.abs(_dlsim_steady(paper, np.asarray(ff.input), fs, hold) - tr.y))
    assert err < 1e-6 * tr.range()
    # and the method's initial state is that steady state
    resp = ss.simulate(paper, ff.input, fs, x0=ff.initial_state, hold=hold)
    assert np.max(np.abs(resp.y - tr.y)) < 1e-9 * tr.range()


def test_held_inverse_off_the_sample_grid(paper):
    """180 Hz at 100 kHz: 555.6 samples a period; the samples of the held periodic inverse
    still give the desired samples on the steady state (the state from its series)."""
    tr = ss.periodic_trajectory(
        ss.Sawtooth(0.8), frequency_hz=180.0, amplitude=50.0, sample_rate_hz=1e5, cycles=9
    )
    ff = ss.feedforward(paper, tr, ss.PeriodicInverse(hold="zoh"))
    resp = ss.simulate(paper, ff.input, 1e5, x0=ff.initial_state, hold="zoh")
    assert np.max(np.abs(resp.y - tr.y)) < 1e-9 * tr.range()


@pytest.mark.parametrize("hold", ["zoh", "foh"])
@pytest.mark.parametrize("name", ["inverse", "noncausal"])
def test_held_finite_move_tracks_from_rest(paper, name, hold):
    fs = 20e3
    meth = method_for(name, paper, {"hold": hold})
    tr = _traj(fs, periodic=False, settle_s=meth.finite_move_rest(paper).after_s)
    ff = ss.feedforward(paper, tr, meth)
    assert np.max(np.abs(ff.initial_state)) < 1e-9
    y = _dlsim(paper, ff.input, fs, hold)
    assert np.max(np.abs(y - tr.y)) < 1e-9 * tr.range()


def test_held_exact_needs_no_rest_after_the_motion(paper):
    """Causal in the model's zeros: a move that stops as the motion ends still tracks."""
    tr = _traj(20e3, periodic=False)
    ff = ss.feedforward(paper, tr, ss.ExactInverse(hold="zoh"))
    y = _dlsim(paper, ff.input, 20e3, "zoh")
    assert np.max(np.abs(y - tr.y)) < 1e-9 * tr.range()
    with pytest.raises(StickslipError, match="not settled"):
        ss.feedforward(paper, tr, ss.NoncausalInverse(hold="zoh"))


def test_held_noncausal_on_a_non_minimum_phase_model():
    a, b, c = 2 * np.pi * 300, 2 * np.pi * 200, 2 * np.pi * 1500
    nmp = ss.ActuatorModel.from_zpk([a], [-b, -c], -b * c / a)
    fs = 50e3
    tr = ss.finite_move(
        ss.Sawtooth(0.8),
        frequency_hz=100.0,
        amplitude=1.0,
        sample_rate_hz=fs,
        cycles=2,
        smoothing=ss.Smoothing(500.0, "gaussian"),
        settle_s=0.03,
        derivatives=0,
    )
    with pytest.raises(StickslipError, match="starts before the record"):
        ss.feedforward(nmp, tr, ss.NoncausalInverse(hold="zoh"))
    from stickslip._feedforward.stable import with_lead_in

    tr = with_lead_in(tr, 0.015)
    ff = ss.feedforward(nmp, tr, ss.NoncausalInverse(hold="zoh"))
    y = _dlsim(nmp, ff.input, fs, "zoh")
    assert np.max(np.abs(y - tr.y)) < 1e-6 * tr.range()
    with pytest.raises(StickslipError, match="non-minimum phase"):
        ss.feedforward(nmp, tr, ss.ExactInverse(hold="zoh"))


# ---------------------------------------------------------------------------- preview
def test_held_preview_converges_to_the_noncausal_inverse(paper):
    fs = 100e3
    tr = _traj(fs, periodic=False, settle_s=0.12)
    full = ss.feedforward(paper, tr, ss.NoncausalInverse(hold="zoh")).input
    scale = np.max(np.abs(tr.y)) / paper.dc_gain
    errs = []
    for p in (5, 10, 20, 40):
        u = ss.feedforward(paper, tr, ss.PreviewInverse(p / fs, hold="zoh")).input
        errs.append(np.max(np.abs(u - full)) / scale)
    assert all(b < 0.1 * a for a, b in itertools.pairwise(errs))
    need = held_preview_needed_s(paper, fs, "zoh", 1e-6)
    u = ss.feedforward(paper, tr, ss.PreviewInverse(None, hold="zoh")).input
    assert np.max(np.abs(u - full)) / scale < 1e-6
    assert 10 / fs < need < 100 / fs
    # the periodic steady state of the preview inverse is its own (not the exact one)
    per = _traj(fs)
    ff = ss.feedforward(paper, per, ss.PreviewInverse(need, hold="zoh"))
    y = _dlsim_steady(paper, np.asarray(ff.input), fs, "zoh")
    assert 1e-9 < np.max(np.abs(y - per.y)) / per.range() < 1e-5


# ---------------------------------------------------------------------------- the family
@pytest.mark.parametrize("name", [n for n in NAMES if n != "zpetc"])
def test_cubic_hold_is_todays_input(paper, name):
    settings = {"band_hz": (0.0, 2000.0)} if name == "band-limited" else {}
    tr = _traj(100e3)
    a = ss.feedforward(paper, tr, method_for(name, paper, settings))
    b = ss.feedforward(paper, tr, method_for(name, paper, {**settings, "hold": "cubic"}))
    np.testing.assert_array_equal(a.input, b.input)
    np.testing.assert_array_equal(a.initial_state, b.initial_state)
    assert a.hold == b.hold == "cubic"


@pytest.mark.parametrize("name", ["dc-gain", "input-shaping"])
def test_hold_agnostic_methods_keep_their_input(paper, name):
    tr = _traj(20e3)
    cubic = ss.feedforward(paper, tr, method_for(name, paper))
    zoh = ss.feedforward(paper, tr, method_for(name, paper, {"hold": "zoh"}))
    np.testing.assert_array_equal(cubic.input, zoh.input)
    assert zoh.hold == "zoh"
    # the initial state is the steady state under the zero-order hold
    u = np.append(np.tile(zoh.input, 60), zoh.input[0])  # ends at the start of a period
    x0 = ss.simulate(paper, u, 20e3, hold="zoh").final_state
    np.testing.assert_allclose(zoh.initial_state, x0, atol=1e-8 * np.max(np.abs(x0)))


def test_refusals(paper):
    with pytest.raises(StickslipError, match="unknown hold"):
        ss.ExactInverse(hold="staircase")  # type: ignore[arg-type]
    with pytest.raises(StickslipError, match="zero-order-hold model"):
        method_for("zpetc", paper, {"hold": "foh"})
    with pytest.raises(StickslipError, match="internal_state='zero'"):
        ss.feedforward(paper, _traj(1e5), ss.ExactInverse("zero", hold="zoh"))
    with pytest.raises(StickslipError, match="for a DAC's hold"):
        ss.PreviewInverse(None)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    fs=st.floats(8e3, 4e5),
    duty=st.floats(0.6, 1.0),
    hold=st.sampled_from(["zoh", "foh"]),
)
def test_property_held_periodic_inverse_tracks(paper, fs, duty, hold):
    """Any sample rate (the period need not be whole samples) and ramp fraction: the held
    periodic inverse, simulated from its initial state, gives the desired samples."""
    tr = ss.periodic_trajectory(
        ss.Sawtooth(duty),
        frequency_hz=200.0,
        amplitude=10.0,
        sample_rate_hz=fs,
        cycles=3,
        smoothing=ss.Smoothing(300.0),
    )
    ff = ss.feedforward(paper, tr, ss.PeriodicInverse(hold=hold))
    resp = ss.simulate(paper, ff.input, fs, x0=ff.initial_state, hold=hold)
    assert np.max(np.abs(resp.y - tr.y)) < 1e-8 * tr.range()


# ---------------------------------------------------------------------------- the CLI
def test_invert_hold_zoh_csv_is_the_zoh_response(tmp_path, capsys, paper):
    out = tmp_path / "u.csv"
    code, _, err = run(
        ["invert", "--waveform", "sawtooth", "--duty", "0.8", "--frequency-hz", "200",
         "--amplitude", "50", "--sample-rate-hz", "20000", "--cycles", "2", "--hold", "zoh",
         "-o", str(out)],
        capsys,
    )  # fmt: skip
    assert code == 0, err
    data = np.genfromtxt(out, delimiter=",", names=True)
    side = json.loads(out.with_suffix(".json").read_text())
    assert side["hold"] == "zoh"
    y = _dlsim(paper, data["input"], 20e3, "zoh")
    np.testing.assert_allclose(data["simulated"], y, atol=1e-8 * np.ptp(y))
    assert np.max(np.abs(y - data["desired"])) < 1e-6 * np.ptp(data["desired"])


def test_invert_bad_hold_is_one_line(tmp_path, capsys):
    out = tmp_path / "u.csv"
    code, _, err = run(
        ["invert", "--waveform", "sawtooth", "--frequency-hz", "200", "--amplitude", "50",
         "--hold", "dac", "-o", str(out)],
        capsys,
    )  # fmt: skip
    assert code == 2 and err.count("\n") == 1 and "hold" in err
    assert not out.exists()
    code, _, err = run(
        ["invert", "--waveform", "sawtooth", "--frequency-hz", "200", "--amplitude", "50",
         "--method", "zpetc", "--hold", "foh", "-o", str(out)],
        capsys,
    )  # fmt: skip
    assert code == 2 and err.count("\n") == 1 and "zero-order-hold" in err
    assert not out.exists()
