"""ZPETC (Tomizuka 1987), input shaping (ZV, ZVD, EI) and the method comparison helper."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import stickslip as ss
from stickslip._feedforward.shaping import (
    InputShaping,
    Shaper,
    convolve,
    dominant_modes,
    ei,
    ei_zero_frequencies_hz,
    input_shaping_input,
    residual_vibration,
    shape,
    shapers_for,
    zv,
    zvd,
)
from stickslip._feedforward.zpetc import (
    ZPETC,
    ComparisonRow,
    compare_methods,
    split_zeros,
    steady_state_output,
    zpetc_filter,
    zpetc_input,
)

FS = 100_000.0


def _traj(f=200.0, cycles=None, duty=0.8, amplitude=50.0, fs=FS):
    cycles = cycles if cycles is not None else max(2, round(f / 20))
    return ss.periodic_trajectory(
        ss.Sawtooth(duty), frequency_hz=f, amplitude=amplitude, sample_rate_hz=fs, cycles=cycles
    )


def _move(f=200.0, cycles=5, settle_s=0.03):
    return ss.finite_move(
        ss.Sawtooth(0.8),
        frequency_hz=f,
        amplitude=50.0,
        sample_rate_hz=FS,
        cycles=cycles,
        settle_s=settle_s,
    )


# ---------------------------------------------------------------------------- ZPETC
def test_paper_model_zero_split_and_preview(paper):
    dm = paper.discretize(FS)
    acc, unacc = split_zeros(dm.zeros)
    assert unacc.size == 1 and abs(unacc[0] - (-1.6453)) < 1e-3
    assert acc.size == 4 and np.all(np.abs(acc) < 1)
    filt = zpetc_filter(paper, FS)
    assert filt.relative_degree == 1
    assert filt.preview == 2  # unacceptable zeros + relative degree
    assert filt.sos.shape[1] == 6  # second-order sections, no high-order polynomial


def test_zpetc_times_model_is_zero_phase_with_unit_dc_gain(paper):
    filt = zpetc_filter(paper, FS)
    dm = paper.discretize(FS)
    f = np.array([0.0, 10.0, 50.0, 200.0, 1000.0, 5000.0, 20_000.0])
    loop = dm.frequency_response(f) * filt.frequency_response(f)
    np.testing.assert_allclose(loop.imag, 0.0, atol=1e-12)
    np.testing.assert_allclose(loop.real, filt.tracking_response(f), rtol=1e-10)
    assert abs(loop[0] - 1.0) < 1e-12
    # low-frequency magnitude error 1 - T = |zu| w^2 / (1 + |zu|)^2 + O(w^4)
    zu = abs(filt.unacceptable_zeros[0])
    w = 2 * np.pi * f[1:4] / FS
    np.testing.assert_allclose(1 - loop.real[1:4], zu * w**2 / (1 + zu) ** 2, rtol=1e-3)
    assert np.all(loop.real <= 1 + 1e-12)


def _harmonic_ratio(y, yd, cycles, count):
    """Y/Y_d at the first `count` harmonics of a record of `cycles` whole periods."""
    big, bigd = np.fft.rfft(y), np.fft.rfft(yd)
    k = np.arange(count + 1) * cycles
    keep = np.abs(bigd[k]) > 1e-6 * np.abs(bigd[k]).max()
    return k[keep] // cycles, big[k[keep]] / bigd[k[keep]]


@pytest.mark.parametrize("f", [50.0, 200.0])
def test_zpetc_through_zoh_model_tracks_with_zero_phase(paper, f):
    tr = _traj(f)
    u = zpetc_input(paper, tr)
    y = steady_state_output(paper, u, FS, hold="zoh")
    e = y - tr.y
    harm, ratio = _harmonic_ratio(y, tr.y, tr.cycles, 40)
    filt = zpetc_filter(paper, FS)
    # zero phase: y/y_d is real at every harmonic, and equals T(w)
    assert np.max(np.abs(np.angle(ratio))) < 1e-8
    np.testing.assert_allclose(ratio.real, filt.tracking_response(harm * f), rtol=1e-8)
    assert abs(ratio[0] - 1) < 1e-10  # exact at DC
    assert abs(np.mean(e)) < 1e-10 * tr.amplitude
    # small magnitude error: below 1e-4 of the amplitude at these frequencies
    assert np.max(np.abs(e)) < 1e-4 * tr.amplitude
    # the continuous-time exact inverse played through a ZOH lags by half a sample:
    # ZPETC is two orders of magnitude better there; with a smooth (cubic) hold exact wins
    ex = ss.feedforward(paper, tr, ss.ExactInverse())
    e_zoh = steady_state_output(paper, ex.input, FS, hold="zoh") - tr.y
    e_cubic = steady_state_output(paper, ex.input, FS, hold="cubic") - tr.y
    assert np.max(np.abs(e)) < 0.02 * np.max(np.abs(e_zoh))
    assert np.max(np.abs(e_cubic)) < 1e-6 * tr.amplitude
    # the two inputs agree to within the ZOH half-sample shift
    assert np.max(np.abs(u - ex.input)) < 0.01 * np.max(np.abs(ex.input))


def test_circular_filtering_equals_fourier_series_evaluation(paper):
    tr = _traj(200.0, cycles=4)
    u_time = zpetc_input(paper, tr)
    filt = zpetc_filter(paper, FS)
    spec = tr.spectrum
    from stickslip._waveform.spectral import sample_series

    u_freq = sample_series(
        spec.scaled(filt.frequency_response(spec.frequencies_hz)), FS, tr.n_samples
    )
    np.testing.assert_allclose(u_time, u_freq[0], atol=1e-9 * np.max(np.abs(u_time)))


def test_record_not_whole_periods_uses_the_series(paper):
    # 300 Hz at 100 kHz: 333.33 samples per period, 3 cycles = 1000 samples (whole) vs 2 cycles
    tr = ss.periodic_trajectory(
        ss.Sawtooth(0.8), frequency_hz=300.0, amplitude=50.0, sample_rate_hz=FS, cycles=2
    )
    u = zpetc_input(paper, tr)
    tr3 = ss.periodic_trajectory(
        ss.Sawtooth(0.8), frequency_hz=300.0, amplitude=50.0, sample_rate_hz=FS, cycles=3
    )
    u3 = zpetc_input(paper, tr3)
    np.testing.assert_allclose(u, u3[: u.size], atol=1e-9 * np.max(np.abs(u3)))


def test_zpetc_finite_move_from_rest(paper):
    mv = _move(200.0)
    u = zpetc_input(paper, mv)
    assert abs(u[0]) < 1e-8
    y = ss.simulate(paper, u, FS, hold="zoh").y
    assert np.max(np.abs(y - mv.y)) < 1e-4 * mv.amplitude
    # the same error as on the periodic steady state (same filter, same trajectory shape)
    tr = _traj(200.0)
    e_per = steady_state_output(paper, zpetc_input(paper, tr), FS, hold="zoh") - tr.y
    assert np.max(np.abs(y - mv.y)) < 1.5 * np.max(np.abs(e_per))


def test_first_order_model_zpetc_is_the_exact_discrete_inverse():
    k, tau = 2.0, 1e-3
    m = ss.ActuatorModel.from_zpk([], [-1 / tau], k / tau)
    filt = zpetc_filter(m, FS)
    assert filt.unacceptable_zeros.size == 0 and filt.preview == 1
    tr = _traj(100.0, cycles=2)
    u = zpetc_input(m, tr)
    a = math.exp(-1 / (tau * FS))
    b = k * (1 - a)
    yd = tr.y
    np.testing.assert_allclose(u, (np.roll(yd, -1) - a * yd) / b, rtol=1e-9, atol=1e-9)
    y = steady_state_output(m, u, FS, hold="zoh")
    np.testing.assert_allclose(y, yd, atol=1e-9 * tr.amplitude)


def test_zero_at_minus_one_and_several_unacceptable_zeros():
    # all-pole 4th order at 20 kHz: ZOH zeros at -8.74, -0.88 and -0.089
    wn = 2 * np.pi * 500.0
    m = ss.ActuatorModel.from_zpk([], [-wn] * 4, wn**4)
    dm = m.discretize(20_000.0)
    acc, unacc = split_zeros(dm.zeros)
    assert unacc.size == 2 and acc.size == 1  # -8.74 (outside) and -0.88 (near -1)
    assert zpetc_filter(m, 20_000.0).preview == 1 + 2
    tr = _traj(50.0, cycles=2, fs=20_000.0)
    u = zpetc_input(m, tr)
    y = steady_state_output(m, u, 20_000.0, hold="zoh")
    _, ratio = _harmonic_ratio(y, tr.y, tr.cycles, 30)
    assert np.max(np.abs(np.angle(ratio))) < 1e-7
    assert abs(ratio[0] - 1) < 1e-10
    # without the "near -1" criterion only zeros on/outside the unit circle are unacceptable
    assert split_zeros(dm.zeros, ZPETC(minus_one_distance=0.0))[1].size == 1


def test_zpetc_strategy_validates():
    with pytest.raises(ss.StickslipError):
        ZPETC(max_radius=1.5)
    with pytest.raises(ss.StickslipError):
        ZPETC(minus_one_distance=-1)


# ---------------------------------------------------------------------------- shapers
F_MODE, ZETA = 507.8, 0.0344


def _dv(shaper, f, zeta, h=1e-4):
    v = shaper.residual_vibration(np.array([f * (1 - h), f * (1 + h)]), zeta)
    return (v[1] - v[0]) / (2 * h)  # dV / d(w/wn)


@pytest.mark.parametrize("zeta", [0.0, 0.0344, 0.1])
def test_zv_and_zvd_cancel_the_design_mode(zeta):
    for s in (zv(F_MODE, zeta), zvd(F_MODE, zeta)):
        assert abs(sum(s.amplitudes) - 1) < 1e-15 and min(s.amplitudes) > 0
        assert s.residual_vibration(F_MODE, zeta) < 1e-13
    # one-sided slope of V at the design frequency (V has a kink there for ZV)
    h = 1e-4
    slope_zv = zv(F_MODE, zeta).residual_vibration(F_MODE * (1 + h), zeta) / h
    slope_zvd = zvd(F_MODE, zeta).residual_vibration(F_MODE * (1 + h), zeta) / h
    assert slope_zv > 1.0  # ZV: V ~ pi/2 |dw/wn|
    assert slope_zvd < 1e-3  # ZVD: dV/dw = 0, V ~ (pi/2 dw/wn)^2


def test_closed_form_residual_vibration_single_impulse_and_zv_undamped():
    assert residual_vibration([1.0], [0.0], 123.0, 0.05) == pytest.approx(1.0)
    s = zv(100.0, 0.0)
    # undamped ZV: V = |cos(pi w / (2 wn))|
    r = np.array([0.5, 0.9, 1.1, 1.7])
    np.testing.assert_allclose(s.residual_vibration(100 * r, 0.0), np.abs(np.cos(np.pi * r / 2)))


@pytest.mark.parametrize("zeta", [0.0, 0.0344, 0.1])
@pytest.mark.parametrize("tol", [0.05, 0.02])
def test_ei_meets_its_definition(zeta, tol):
    s = ei(F_MODE, zeta, tol)
    lo, hi = ei_zero_frequencies_hz(F_MODE, zeta, tol)
    assert abs(sum(s.amplitudes) - 1) < 1e-14 and min(s.amplitudes) > 0
    assert abs(s.residual_vibration(F_MODE, zeta) - tol) < 1e-10  # V at the design frequency
    assert abs(_dv(s, F_MODE, zeta)) < 1e-6  # stationary there
    np.testing.assert_allclose(s.residual_vibration(np.array([lo, hi]), zeta), 0.0, atol=1e-10)
    band = np.linspace(lo, hi, 401)
    assert np.all(s.residual_vibration(band, zeta) <= tol + 1e-12)  # within the tolerance
    assert lo < F_MODE < hi
    if zeta == 0.0:
        half = math.acos((1 - tol) / (1 + tol)) / math.pi
        np.testing.assert_allclose([lo, hi], [F_MODE * (1 - half), F_MODE * (1 + half)])
        np.testing.assert_allclose(
            s.amplitudes, [(1 + tol) / 4, (1 - tol) / 2, (1 + tol) / 4], atol=1e-12
        )
        np.testing.assert_allclose(s.times_s, [0, 0.5 / F_MODE, 1 / F_MODE], atol=1e-15)
    # EI is insensitive (V <= tol) over a wider band than ZVD
    assert _insensitive_width(s, zeta, tol) > 1.1 * _insensitive_width(zvd(F_MODE, zeta), zeta, tol)


def _insensitive_width(shaper, zeta, tol):
    f = F_MODE * np.linspace(0.5, 1.5, 20001)
    ok = shaper.residual_vibration(f, zeta) <= tol * (1 + 1e-9)
    i = int(np.argmin(np.abs(f - F_MODE)))
    lo = i - np.argmin(ok[i::-1]) + 1
    hi = i + np.argmin(ok[i:]) - 1
    return f[hi] - f[lo]


@settings(max_examples=25, deadline=None)
@given(f=st.floats(10.0, 5000.0), zeta=st.floats(0.0, 0.2))
def test_shaper_definitions_property(f, zeta):
    assert zv(f, zeta).residual_vibration(f, zeta) < 1e-12
    assert zvd(f, zeta).residual_vibration(f, zeta) < 1e-12
    assert abs(ei(f, zeta, 0.05).residual_vibration(f, zeta) - 0.05) < 1e-9


def test_convolved_shaper_cancels_both_modes(paper):
    modes = dominant_modes(paper)
    assert [round(m.frequency_hz) for m in modes] == [454, 508]
    np.testing.assert_allclose([m.weight for m in modes], [0.2384, 0.7143], atol=1e-3)
    for kind in ("zv", "zvd", "ei"):
        s = shapers_for(paper, kind)
        assert abs(sum(s.amplitudes) - 1) < 1e-14
        for m in modes:
            v = s.residual_vibration(m.frequency_hz, m.damping)
            assert v < (0.05**2 if kind == "ei" else 1e-12)  # EI*EI: V product <= tol * tol
    assert len(shapers_for(paper, "zvd").amplitudes) == 9
    assert shapers_for(ss.ActuatorModel.from_zpk([], [-100.0], 100.0)).amplitudes == (1.0,)


def test_sampled_shaper_error_bound():
    s = convolve(zvd(453.92, 0.0424), zvd(507.81, 0.0344))
    sampled = s.sampled(FS)
    assert abs(sum(sampled.amplitudes) - 1) < 1e-14
    np.testing.assert_allclose(sampled.centroid_s, s.centroid_s, atol=1e-12)  # linear: exact
    for f, zeta in s.modes:
        bound = (2 * np.pi * f / FS) ** 2 / 8
        assert sampled.residual_vibration(f, zeta) <= bound


def test_shape_on_grid_periodic_and_finite():
    fs = 1000.0
    s = Shaper((0.25, 0.5, 0.25), (0.0, 0.002, 0.004))
    u = np.zeros(20)
    u[5] = 1.0
    out = shape(u, fs, s)
    np.testing.assert_allclose(out[[5, 7, 9]], [0.25, 0.5, 0.25])
    assert abs(out.sum() - 1) < 1e-15
    step = np.ones(10)
    np.testing.assert_allclose(shape(step, fs, s), 1.0)  # at rest before: DC kept
    circ = shape(u, fs, s, periodic=True, advance_s=0.002)
    np.testing.assert_allclose(circ[[3, 5, 7]], [0.25, 0.5, 0.25])
    half = shape(u, fs, Shaper((1.0,), (0.0005,)))  # half-sample delay: split evenly
    np.testing.assert_allclose(half[[5, 6]], [0.5, 0.5])


def _residual_after_move(model, u, move, delay_s):
    y = ss.simulate(model, u, FS, hold="zoh").y
    end = move.settings["pre_roll_s"] + move.cycles / move.frequency_hz + delay_s
    window = (move.t_s > end + 0.002) & (move.t_s < end + 0.012)
    return float(np.max(np.abs(y[window] - move.y[-1])))


def test_shaped_dc_gain_drive_rings_much_less(paper):
    mv = _move(200.0)
    u0 = mv.y / paper.dc_gain
    plain = _residual_after_move(paper, u0, mv, 0.0)
    assert plain > 5.0  # um: the unshaped DC-gain drive rings after the moves
    limits = {"zv": 0.01, "zvd": 1e-3, "ei": 0.01}
    for kind, ratio in limits.items():
        s = shapers_for(paper, kind)
        shaped = _residual_after_move(paper, shape(u0, FS, s), mv, s.duration_s)
        assert shaped < ratio * plain, (kind, shaped, plain)


def test_input_shaping_strategy(paper):
    tr = _traj(200.0)
    u = input_shaping_input(paper, tr, InputShaping("zvd"))
    s = shapers_for(paper, "zvd")
    np.testing.assert_allclose(u, shape(tr.y / paper.dc_gain, FS, s, periodic=True))
    assert abs(np.mean(u) - np.mean(tr.y) / paper.dc_gain) < 1e-9  # DC gain kept
    uc = input_shaping_input(paper, tr, InputShaping("zvd", centered=True))
    # centering removes the mean delay: the centred drive is closer to the DC-gain drive
    u0 = tr.y / paper.dc_gain
    assert np.sqrt(np.mean((uc - u0) ** 2)) < np.sqrt(np.mean((u - u0) ** 2))


def test_shaper_input_validation():
    with pytest.raises(ss.StickslipError):
        zv(-1.0, 0.01)
    with pytest.raises(ss.StickslipError):
        zvd(100.0, 1.0)
    with pytest.raises(ss.StickslipError):
        ei(100.0, 0.01, 1.5)
    with pytest.raises(ss.StickslipError):
        InputShaping("zz")  # type: ignore[arg-type]
    with pytest.raises(ss.StickslipError):
        InputShaping("ei", tolerance=0.0)


# ---------------------------------------------------------------------------- comparison
def test_compare_methods_rows(paper):
    trs = [_traj(50.0, cycles=4), _traj(200.0, cycles=8)]
    methods = {
        "dc-gain": lambda m, t: t.y / m.dc_gain,
        "input-shaping": lambda m, t: input_shaping_input(m, t, InputShaping("zvd", centered=True)),
        "zpetc": zpetc_input,
        "exact": lambda m, t: ss.feedforward(m, t, ss.ExactInverse()).input,
    }
    rows = compare_methods(paper, trs, methods)
    assert len(rows) == 8 and all(isinstance(r, ComparisonRow) for r in rows)
    by = {(r.method, r.frequency_hz): r for r in rows}
    for f in (50.0, 200.0):
        assert (
            by[("zpetc", f)].max_error < by[("exact", f)].max_error < by[("dc-gain", f)].max_error
        )
        assert by[("zpetc", f)].rms_error <= by[("zpetc", f)].max_error
    assert by[("dc-gain", 200.0)].peak_input == pytest.approx(
        np.max(np.abs(trs[1].y)) / paper.dc_gain
    )
    # with a smooth hold the exact inverse tracks exactly
    cubic = compare_methods(paper, trs[1:], {"exact": methods["exact"]}, hold="cubic")
    assert cubic[0].max_error < 1e-6 * trs[1].amplitude
    # model error: the plant differs from the model
    wrong = compare_methods(
        paper, trs[1:], {"zpetc": zpetc_input}, plant=paper.perturbed(frequency_scale=1.05)
    )
    assert wrong[0].max_error > 100 * by[("zpetc", 200.0)].max_error


def test_compare_refuses_partial_periods(paper):
    tr = ss.periodic_trajectory(
        ss.Sawtooth(0.8), frequency_hz=300.0, amplitude=50.0, sample_rate_hz=FS, cycles=2
    )
    with pytest.raises(ss.StickslipError, match="whole number of periods"):
        compare_methods(paper, [tr], {"zpetc": zpetc_input})
