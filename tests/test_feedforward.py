"""Feedforward: closed forms, paper model agreement, streaming, limits, properties."""

import itertools
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import stickslip as ss

FS = 100_000.0


def _traj(f=200.0, cycles=40, duty=0.8, amplitude=50.0, **kw):
    return ss.periodic_trajectory(
        ss.Sawtooth(duty),
        frequency_hz=f,
        amplitude=amplitude,
        sample_rate_hz=FS,
        cycles=cycles,
        **kw,
    )


def test_dc_gain_is_eq1(paper):
    tr = _traj(cycles=2)
    ff = ss.feedforward(paper, tr, ss.DCGain())
    np.testing.assert_allclose(ff.input, tr.y * 0.7143, rtol=2e-4)
    np.testing.assert_allclose(ff.input, tr.y / paper.dc_gain, rtol=1e-14)


def test_first_order_inverse_closed_form():
    k, tau = 2.0, 1e-3
    m = ss.ActuatorModel.from_zpk([], [-1 / tau], k / tau)
    tr = _traj(f=100, cycles=2)
    ff = ss.feedforward(m, tr, ss.ExactInverse())
    np.testing.assert_allclose(
        ff.input, (tau * tr.derivative(1) + tr.y) / k, rtol=1e-10, atol=1e-10
    )


def test_second_order_inverse_closed_form():
    wn, zeta = 2 * np.pi * 400, 0.05
    p = -zeta * wn + 1j * wn * np.sqrt(1 - zeta**2)
    m = ss.ActuatorModel.from_zpk([], [p, np.conj(p)], wn**2)
    tr = _traj(f=100, cycles=2)
    ff = ss.feedforward(m, tr, ss.ExactInverse())
    expected = (tr.derivative(2) + 2 * zeta * wn * tr.derivative(1) + wn**2 * tr.y) / wn**2
    np.testing.assert_allclose(ff.input, expected, rtol=1e-9, atol=1e-9 * np.ptp(expected))


def test_internal_dynamics_closed_form():
    # G = (s + a) / ((s + b)(s + c)): relative degree 1, internal dynamics eta' = -a eta + ...
    # y_d = sin(w t) on its periodic steady state: u = Re[e^{jwt} / G(jw)] exactly
    a, b, c = 2000.0, 3000.0, 9000.0
    m = ss.ActuatorModel.from_zpk([-a], [-b, -c], 1.0)
    assert ss.NormalForm.of(m).n_internal == 1
    nf = ss.NormalForm.of(m)
    np.testing.assert_allclose(np.linalg.eigvals(nf.a_eta) * nf.time_scale, [-a])
    tr = ss.periodic_trajectory(
        ss.Sawtooth(0.5),
        frequency_hz=100,
        amplitude=1,
        sample_rate_hz=FS,
        cycles=3,
        smoothing=ss.Smoothing(150, "gaussian"),
    )
    ff = ss.feedforward(m, tr, ss.ExactInverse())
    per = ss.feedforward(m, tr, ss.PeriodicInverse())
    assert np.max(np.abs(ff.input - per.input)) < 1e-9 * np.ptp(per.input)


def test_normal_form_eigenvalues_are_the_zeros(paper):
    nf = ss.NormalForm.of(paper)
    eig = np.sort_complex(np.linalg.eigvals(nf.a_eta * nf.time_scale))
    np.testing.assert_allclose(eig, np.sort_complex(paper.zeros_rad_s()), rtol=1e-6)
    assert nf.r == 2
    assert nf.cab * nf.time_scale**2 == pytest.approx(paper.gain_rad_s(), rel=1e-12)


@pytest.mark.parametrize("f", [50.0, 200.0])
def test_exact_and_periodic_inverse_agree_and_track(paper, f):
    tr = _traj(f=f)
    ex = ss.feedforward(paper, tr, ss.ExactInverse("zero"))  # causal start, settles
    pe = ss.feedforward(paper, tr, ss.PeriodicInverse())
    last = slice(-int(FS / f), None)
    rng_u = np.ptp(pe.input)
    assert np.max(np.abs(ex.input[last] - pe.input[last])) < 1e-6 * rng_u
    for ff in (ex, pe):
        y = ss.simulate(paper, ff.input, FS, x0=ff.initial_state).y
        assert np.max(np.abs(y[last] - tr.y[last])) < 1e-6 * tr.range()


def test_dc_gain_rings_at_200hz_not_at_50hz(paper):
    out = {}
    for f in (50.0, 200.0):
        tr = _traj(f=f, cycles=40)
        ff = ss.feedforward(paper, tr, ss.DCGain())
        y = ss.simulate(paper, ff.input, FS).y
        last = slice(-int(FS / f), None)
        out[f] = np.max(np.abs(y[last] - tr.y[last])) / tr.amplitude
    # PHYSICS.md table, ramp fraction 0.8: 0.09 at 50 Hz, 0.30-0.34 at 200 Hz (of the amplitude)
    assert out[50.0] == pytest.approx(0.10, abs=0.02)
    assert 0.30 <= out[200.0] <= 0.40


def test_finite_move_tracks_from_rest(paper):
    mv = ss.finite_move(
        ss.Sawtooth(0.8), frequency_hz=200, amplitude=50, sample_rate_hz=FS, cycles=10
    )
    ff = ss.feedforward(paper, mv, ss.ExactInverse())
    assert np.max(np.abs(ff.initial_state)) < 1e-9
    y = ss.simulate(paper, ff.input, FS).y
    assert np.max(np.abs(y - mv.y)) < 1e-6 * mv.range()


def test_streaming_equals_one_shot(paper):
    mv = ss.finite_move(
        ss.Sawtooth(0.8), frequency_hz=150, amplitude=20, sample_rate_hz=FS, cycles=6
    )
    whole = ss.feedforward(paper, mv, ss.ExactInverse()).input
    d = mv.derivatives
    edges = [0, 1, 777, 5000, 5001, 9000, mv.n_samples]
    blocks = (d[:, a:b] for a, b in itertools.pairwise(edges))
    streamed = np.concatenate(list(ss.exact_inverse_blocks(paper, blocks, FS)))
    np.testing.assert_allclose(streamed, whole, rtol=1e-12, atol=1e-12 * np.ptp(whole))


def test_endless_periodic_stream_stays_bounded(paper):
    tr = _traj(f=200, cycles=1)
    one = tr.derivatives

    def endless():
        while True:
            yield one

    gen = ss.exact_inverse_blocks(paper, endless(), FS)
    blocks = [next(gen) for _ in range(200)]  # 1 s of drive, one period at a time
    assert np.max(np.abs(blocks[-1] - blocks[-2])) < 1e-6 * np.ptp(blocks[-1])


def test_discrete_inverse_would_diverge_but_ours_does_not(paper):
    d = paper.discretize(FS)
    assert np.max(np.abs(d.zeros)) > 1.0  # 1/G(z) has an unstable pole
    ff = ss.feedforward(paper, _traj(cycles=10), ss.ExactInverse())
    assert np.max(np.abs(ff.input)) < 100.0


def _nmp_model():
    return ss.ActuatorModel.from_zpk([2000.0], [-1500.0, -3000.0 + 4000j, -3000.0 - 4000j], -1.0e7)


def test_nmp_causal_inverse_refused_periodic_works():
    m = _nmp_model()
    assert not m.is_minimum_phase
    tr = _traj(f=100, cycles=3, amplitude=1.0)
    with pytest.raises(ss.ModelError, match="periodic"):
        ss.feedforward(m, tr, ss.ExactInverse())
    pe = ss.feedforward(m, tr, ss.PeriodicInverse())
    y = ss.simulate(m, pe.input, FS, x0=pe.initial_state).y
    assert np.max(np.abs(y - tr.y)) < 1e-6 * tr.range()


def test_periodic_inverse_on_a_finite_move_needs_rest(paper):
    kw = dict(frequency_hz=200, amplitude=10, sample_rate_hz=FS, cycles=4)
    with pytest.raises(ss.StickslipError, match="settle_s"):
        ss.feedforward(paper, ss.finite_move(ss.Sawtooth(0.8), **kw), ss.PeriodicInverse())
    mv = ss.finite_move(ss.Sawtooth(0.8), settle_s=0.15, **kw)
    pe = ss.feedforward(paper, mv, ss.PeriodicInverse())
    y = ss.simulate(paper, pe.input, FS).y
    assert np.max(np.abs(y - mv.y)) < 1e-6 * mv.range()


def test_input_limits_report_size_and_time(paper):
    tr = _traj(cycles=2)
    with pytest.raises(ss.InputLimitError, match="outside the amplifier range") as info:
        ss.feedforward(paper, tr, ss.ExactInverse(), limits=ss.InputLimits(-20, 20))
    ff = ss.feedforward(paper, tr, ss.ExactInverse())
    k = int(np.argmax(ff.input))
    assert info.value.size == pytest.approx(ff.input[k] - 20)
    assert info.value.time_s == pytest.approx(k / FS)
    with pytest.warns(ss.StickslipWarning, match="clipped"):
        c = ss.feedforward(paper, tr, ss.ExactInverse(), limits=ss.InputLimits(-20, 20, clip=True))
    assert c.clipped and np.max(c.input) == 20.0


def test_slew_limit(paper):
    tr = _traj(cycles=2)
    ff = ss.feedforward(paper, tr, ss.DCGain())
    peak = np.max(np.abs(np.diff(ff.input))) * FS
    with pytest.raises(ss.InputLimitError, match="slews"):
        ss.feedforward(paper, tr, ss.DCGain(), limits=ss.InputLimits(slew_per_s=peak / 2))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ss.StickslipWarning)
        c = ss.feedforward(
            paper, tr, ss.DCGain(), limits=ss.InputLimits(slew_per_s=peak / 2, clip=True)
        )
    assert np.max(np.abs(np.diff(c.input))) * FS <= peak / 2 * (1 + 1e-9)
    ss.feedforward(paper, tr, ss.DCGain(), limits=ss.InputLimits(slew_per_s=peak * 1.01))


def test_trajectory_without_enough_derivatives(paper):
    tr = _traj(cycles=1, derivatives=2)
    with pytest.raises(ss.StickslipError, match="derivatives=3"):
        ss.feedforward(paper, tr, ss.ExactInverse())


# ---------------------------------------------------------------------- properties
@st.composite
def min_phase_models(draw):
    r = draw(st.integers(1, 3))
    n_zero_pairs = draw(st.integers(0, 2))
    n_poles = r + 2 * n_zero_pairs
    poles = []
    while len(poles) < n_poles:
        f = draw(st.floats(200.0, 3000.0))
        zeta = draw(st.floats(0.03, 0.9))
        w = 2 * np.pi * f
        if n_poles - len(poles) >= 2 and draw(st.booleans()):
            p = -zeta * w + 1j * w * np.sqrt(1 - zeta**2)
            poles += [p, np.conj(p)]
        else:
            poles.append(-w)
    zeros = []
    for _ in range(n_zero_pairs):
        f = draw(st.floats(200.0, 3000.0))
        zeta = draw(st.floats(0.03, 0.9))
        w = 2 * np.pi * f
        z = -zeta * w + 1j * w * np.sqrt(1 - zeta**2)
        zeros += [z, np.conj(z)]
    m = ss.ActuatorModel.from_zpk(zeros, poles, 1.0, s_unit="rad/s")
    return ss.ActuatorModel.from_zpk(zeros, poles, 1.0 / m.dc_gain, s_unit="rad/s")


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(min_phase_models(), st.floats(40.0, 250.0), st.floats(0.6, 0.95))
def test_model_reproduces_target_from_its_inverse_input(model, f, duty):
    tr = ss.periodic_trajectory(
        ss.Sawtooth(duty),
        frequency_hz=round(f),
        amplitude=10.0,
        sample_rate_hz=FS,
        cycles=2,
        smoothing=ss.Smoothing(400.0, "butterworth", 5),
        derivatives=model.relative_degree + 1,
    )
    ex = ss.feedforward(model, tr, ss.ExactInverse())
    pe = ss.feedforward(model, tr, ss.PeriodicInverse())
    assert np.max(np.abs(ex.input - pe.input)) < 1e-6 * np.ptp(pe.input)
    y = ss.simulate(model, ex.input, FS, x0=ex.initial_state).y
    y_pe = ss.simulate(model, pe.input, FS, x0=pe.initial_state).y
    # the two inputs agree, and so do the responses to them: the model follows its inverse
    assert np.max(np.abs(y - y_pe)) < 1e-8 * tr.range()
    # the simulation's cubic reconstruction between samples limits the tracking either can
    # show (fourth order in the step): hypothesis found 2.0e-6 of the range for poles up to
    # 2.7 kHz at 100 kHz, 1.0e-6 for a double zero pair at 200 Hz (6.3e-8 at 200 kHz)
    assert np.max(np.abs(y - tr.y)) < 2e-5 * tr.range()


@settings(max_examples=25, deadline=None)
@given(min_phase_models())
def test_state_space_round_trip_property(model):
    st_ = model.state_space()
    again = ss.ActuatorModel.from_state_space(st_.a, st_.b, st_.c, st_.d, s_unit="rad/s")
    f = np.linspace(0, 3000, 61)
    np.testing.assert_allclose(again.frequency_response(f), model.frequency_response(f), rtol=1e-6)
