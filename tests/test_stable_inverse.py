"""Noncausal, preview, optimal and band-limited inversion against closed forms.

Closed forms (Devasia, Chen, Paden, IEEE TAC 1996): for G(s) = K (a - s) / ((s + b)(s + c)),
a, b, c > 0, K = b c / a (DC gain 1), polynomial division gives

    1/G = -(s + a + b + c)/K + (a + b)(a + c) / (K (a - s)),

and the bounded (anti-causal) inverse of 1/(a - s) is y -> int_t^inf e^{-a (tau - t)} y(tau) dtau,
so u(t) = [-y'(t) - (a + b + c) y(t) + (a + b)(a + c) int_t^inf e^{-a (tau - t)} y(tau) dtau] / K.
Before the motion, u(t) is proportional to e^{a t} (pre-actuation); the preview inverse with
preview T_p differs from it by a multiple of e^{-a T_p} (Zou and Devasia 1999).
"""

from types import SimpleNamespace

import numpy as np
import pytest

import stickslip as ss
from stickslip._errors import StickslipError
from stickslip._feedforward.optimal import (
    BandLimitedInverse,
    OptimalInverse,
    band_weight,
    optimal_inverse,
)
from stickslip._feedforward.stable import (
    InternalSplit,
    NoncausalInverse,
    PreviewInverse,
    actuation_times,
    inverse_input,
    noncausal_inverse,
    preview_error_bound,
    preview_inverse,
    preview_needed_s,
    with_lead_in,
)
from stickslip._identify.uncertainty import ModelUncertainty
from stickslip._waveform.spectral import Spectrum

FS = 100_000.0
A, B, C = 2 * np.pi * 300, 2 * np.pi * 200, 2 * np.pi * 1500
K = B * C / A


@pytest.fixture(scope="module")
def nmp():
    return ss.ActuatorModel.from_zpk([A], [-B, -C], -K)


@pytest.fixture(scope="module")
def move():
    tr = ss.finite_move(
        ss.Sawtooth(0.8),
        frequency_hz=100.0,
        amplitude=1.0,
        sample_rate_hz=FS,
        cycles=2,
        smoothing=ss.Smoothing(500.0, "gaussian"),
        settle_s=0.03,
    )
    return with_lead_in(tr, 0.015)


def _series(spec, t):
    """y(t) of a Fourier series at arbitrary times."""
    t = np.asarray(t, dtype=float)
    c = spec.coefficients
    w = 2 * np.pi * spec.frequencies_hz
    return c[0].real + 2 * np.real(np.exp(1j * np.outer(t, w[1:])) @ c[1:])


def _motion_start(tr):
    return int(np.argmax(np.abs(tr.y) > 1e-9 * np.max(np.abs(tr.y))))


def test_split_is_the_zeros(nmp):
    sp = InternalSplit.of(nmp)
    assert (sp.n_stable, sp.n_unstable) == (0, 1)
    assert sp.a_u[0, 0] * sp.form.time_scale == pytest.approx(A, rel=1e-10)
    z = [complex(2000, 8000), complex(2000, -8000), -3000]
    m = ss.ActuatorModel.from_zpk(z, [-1000, -500 + 5e3j, -500 - 5e3j, -2e4, -3e4], 1.0)
    sp = InternalSplit.of(m)
    w0 = sp.form.time_scale
    np.testing.assert_allclose(np.linalg.eigvals(sp.a_s) * w0, [-3000], rtol=1e-9)
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(sp.a_u) * w0), np.sort_complex(z[:2]), rtol=1e-9
    )
    assert sp.condition < 1e5


def test_noncausal_matches_convolution_quadrature(nmp, move):
    ff = noncausal_inverse(nmp, move)
    spec = move.spectrum
    t_end = move.t_s[-1]
    # Gauss-Legendre, 12 nodes per 0.1 ms panel, of int_t^T e^{-a (tau - t)} y(tau) dtau
    x, wts = np.polynomial.legendre.leggauss(12)
    idx = np.array([100, 800, 1500, 1900, 2200, 2600, 3100, 3500, 4200, 5000])
    errs = []
    for i in idx:
        t = move.t_s[i]
        edges = np.linspace(t, t_end, max(2, int((t_end - t) / 1e-4) + 1))
        mid, half = 0.5 * (edges[1:] + edges[:-1]), 0.5 * np.diff(edges)
        tau = (mid[:, None] + half[:, None] * x[None, :]).ravel()
        quad = np.sum(np.repeat(half, x.size) * np.tile(wts, mid.size) * np.exp(-A * (tau - t))
                      * _series(spec, tau))  # fmt: skip
        u = (-move.derivative(1)[i] - (A + B + C) * move.y[i] + (A + B) * (A + C) * quad) / K
        errs.append(abs(ff.input[i] - u))
    rel = max(errs) / np.max(np.abs(ff.input))
    print(f"noncausal vs quadrature: max rel error {rel:.2e}")
    assert rel < 1e-9


def test_noncausal_tracks_from_rest_with_pre_actuation(nmp, move):
    ff = noncausal_inverse(nmp, move)
    assert np.max(np.abs(ff.initial_state)) < 1e-12
    resp = ss.simulate(nmp, ff.input, FS)
    err = np.max(np.abs(resp.y - move.y)) / move.range()
    print(f"tracking error from rest: {err:.2e} of the range")
    assert err < 1e-6
    # bounded, and it starts before the motion, growing like e^{a t}
    assert np.max(np.abs(ff.input)) < 10 * move.range() / nmp.dc_gain
    k0 = _motion_start(move)
    assert abs(ff.input[k0 - round(1e-3 * FS)]) > 1e-3 * np.max(np.abs(ff.input))
    sl = slice(k0 - round(5e-3 * FS), k0 - round(0.5e-3 * FS))
    slope = np.polyfit(move.t_s[sl], np.log(np.abs(ff.input[sl])), 1)[0]
    print(f"pre-actuation growth rate {slope:.6g} 1/s, unstable zero {A:.6g} rad/s")
    assert slope == pytest.approx(A, rel=1e-4)
    # a causal inverse of the same model is refused, naming the alternatives
    with pytest.raises(ss.ModelError, match="periodic"):
        ss.feedforward(nmp, move, ss.ExactInverse())


def test_noncausal_refuses_short_records(nmp):
    times = actuation_times(nmp)
    assert times.pre_s == pytest.approx(np.log(1e6) / A, rel=1e-9)
    assert times.post_s == 0.0
    short = ss.finite_move(
        ss.Sawtooth(0.8),
        frequency_hz=100.0,
        amplitude=1.0,
        sample_rate_hz=FS,
        cycles=1,
        smoothing=ss.Smoothing(500.0, "gaussian"),
    )
    with pytest.raises(StickslipError, match=r"pre-actuation.*settle_s.*with_lead_in"):
        noncausal_inverse(nmp, short)
    slow = ss.ActuatorModel.from_zpk([A, -50.0], [-B, -C, -3 * C], 1.0)
    assert actuation_times(slow).post_s == pytest.approx(np.log(1e6) / 50, rel=1e-9)
    roomy = with_lead_in(
        ss.finite_move(
            ss.Sawtooth(0.8),
            frequency_hz=100.0,
            amplitude=1.0,
            sample_rate_hz=FS,
            cycles=1,
            smoothing=ss.Smoothing(500.0, "gaussian"),
            settle_s=0.02,
            derivatives=4,
        ),
        0.012,
    )
    with pytest.raises(StickslipError, match=r"post-actuation.*settle_s >= 0\.27"):
        noncausal_inverse(slow, roomy)


def test_minimum_phase_noncausal_is_causal_exact(paper):
    tr = ss.periodic_trajectory(
        ss.Sawtooth(0.8), frequency_hz=200.0, amplitude=50.0, sample_rate_hz=FS, cycles=4
    )
    exact = ss.feedforward(paper, tr, ss.ExactInverse(internal_state="periodic"))
    ff = inverse_input(paper, tr, NoncausalInverse())
    rel = np.max(np.abs(ff.input - exact.input)) / np.ptp(exact.input)
    print(f"minimum phase: noncausal vs causal exact {rel:.2e}")
    assert rel < 1e-10
    np.testing.assert_allclose(ff.initial_state, exact.initial_state, atol=1e-9)
    # and on a finite move from rest (internal state zero at the start)
    mv = ss.finite_move(
        ss.Sawtooth(0.8), frequency_hz=200.0, amplitude=50.0, sample_rate_hz=FS, cycles=3,
        settle_s=0.15,
    )  # fmt: skip
    exact = ss.feedforward(paper, mv, ss.ExactInverse())
    ff = noncausal_inverse(paper, mv)
    assert np.max(np.abs(ff.input - exact.input)) < 1e-10 * np.ptp(exact.input)


def test_periodic_noncausal_equals_frequency_domain_inverse(nmp):
    tr = ss.periodic_trajectory(
        ss.Sawtooth(0.8),
        frequency_hz=100.0,
        amplitude=1.0,
        sample_rate_hz=FS,
        cycles=3,
        smoothing=ss.Smoothing(500.0, "gaussian"),
    )
    ff = noncausal_inverse(nmp, tr)
    per = ss.feedforward(nmp, tr, ss.PeriodicInverse())
    assert np.max(np.abs(ff.input - per.input)) < 1e-10 * np.ptp(per.input)
    resp = ss.simulate(nmp, ff.input, FS, x0=ff.initial_state)
    assert np.max(np.abs(resp.y - tr.y)) < 1e-6 * tr.range()
    # the preview inverse on the periodic steady state (preview past the record's end)
    d1, d2 = (
        np.max(np.abs(preview_inverse(nmp, tr, PreviewInverse(tp)).input - ff.input))
        for tp in (1e-3, 3e-3)
    )
    assert d2 / d1 == pytest.approx(np.exp(-A * 2e-3), rel=1e-3)


def test_preview_error_decays_at_the_unstable_zero_rate(nmp, move):
    previews = np.array([0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0]) * 1e-3
    errors, bounds = [], []
    k0 = _motion_start(move)
    for tp in previews:
        ff = preview_inverse(nmp, move, PreviewInverse(tp))
        assert ff.preview_samples == round(tp * FS)
        # online: nothing happens earlier than the preview before the motion
        early = ff.input[: k0 - ff.preview_samples - 1]
        assert np.max(np.abs(early)) < 1e-9 * np.max(np.abs(ff.input))
        resp = ss.simulate(nmp, ff.input, FS)
        errors.append(np.max(np.abs(resp.y - move.y)))
        bounds.append(preview_error_bound(nmp, move, tp).tracking_error_bound)
    errors, bounds = np.array(errors), np.array(bounds)
    slope = np.polyfit(previews, np.log(errors), 1)[0]
    print(f"preview errors {errors}, log slope {slope:.5g} 1/s vs -{A:.5g}")
    assert slope == pytest.approx(-A, rel=0.01)
    assert np.all(errors <= bounds * (1 + 1e-6))
    assert np.all(bounds < 30 * errors)
    assert preview_needed_s(nmp, 1e-6) == pytest.approx(np.log(1e6) / A, rel=1e-9)
    # a long preview is the noncausal inverse
    full = noncausal_inverse(nmp, move)
    long = preview_inverse(nmp, move, PreviewInverse(0.014))
    assert np.max(np.abs(long.input - full.input)) < 1e-9 * np.max(np.abs(full.input))


def _paper_periodic(paper, f=200.0, cycles=2):
    return ss.periodic_trajectory(
        ss.Sawtooth(0.8), frequency_hz=f, amplitude=50.0, sample_rate_hz=FS, cycles=cycles
    )


def test_optimal_inverse_tends_to_exact(paper):
    tr = _paper_periodic(paper)
    exact = ss.feedforward(paper, tr, ss.PeriodicInverse())
    k2 = paper.dc_gain**2
    g = paper.frequency_response(tr.spectrum.frequencies_hz)
    weights = [1e-1, 1e-2, 1e-4, 1e-6, 1e-8, 1e-10, 1e-12, 1e-14]
    errs, input_diffs = [], []
    for q in weights:
        ff = optimal_inverse(paper, tr, OptimalInverse(input_weight=q * k2))
        # exact periodic response of the model: Y_d - G U, sampled
        e = Spectrum(tr.spectrum.period_s, tr.spectrum.coefficients - g * ff.spectrum.coefficients)
        errs.append(np.max(np.abs(sample_u(e, tr))) / tr.range())
        input_diffs.append(np.max(np.abs(ff.input - exact.input)) / np.ptp(exact.input))
    print("optimal: tracking error vs input weight", np.array(errs))
    print("optimal: input difference vs input weight", np.array(input_diffs))
    assert np.all(np.diff(errs) < 0) and np.all(np.diff(input_diffs) < 0)
    assert errs[0] > 1e-2
    assert errs[-1] < 1e-6 and input_diffs[-1] < 1e-6
    # driven through the simulator from its initial state
    ff = optimal_inverse(paper, tr, OptimalInverse(input_weight=1e-10 * k2))
    resp = ss.simulate(paper, ff.input, FS, x0=ff.initial_state)
    assert np.max(np.abs(resp.y - tr.y)) < 1e-6 * tr.range()


def test_optimal_inverse_minimizes_the_documented_cost(paper, rng):
    tr = _paper_periodic(paper, cycles=1)
    q = lambda f: 1e-3 * (1 + (f / 300.0) ** 2)  # noqa: E731
    r = lambda f: 1.0 / (1 + (f / 2000.0) ** 2)  # noqa: E731
    ff = optimal_inverse(paper, tr, OptimalInverse(input_weight=q, error_weight=r))
    f = tr.spectrum.frequencies_hz
    g = paper.frequency_response(f)
    y = tr.spectrum.coefficients
    u = ff.spectrum.coefficients
    np.testing.assert_allclose(u, np.conj(g) * r(f) / (r(f) * np.abs(g) ** 2 + q(f)) * y)

    def cost(uu):
        return np.sum(r(f) * np.abs(y - g * uu) ** 2 + q(f) * np.abs(uu) ** 2)

    j0 = cost(u)
    for _ in range(5):
        du = (rng.normal(size=u.size) + 1j * rng.normal(size=u.size)) * 1e-3 * np.abs(u)
        assert cost(u + du) > j0
    assert np.max(np.abs(ff.input - sample_u(ff.spectrum, tr))) < 1e-12


def sample_u(spec, tr):
    return spec.sample(tr.sample_rate_hz, tr.n_samples)[0]


def test_optimal_on_nmp_tends_to_noncausal(nmp):
    tr = ss.periodic_trajectory(
        ss.Sawtooth(0.8),
        frequency_hz=100.0,
        amplitude=1.0,
        sample_rate_hz=FS,
        cycles=2,
        smoothing=ss.Smoothing(500.0, "gaussian"),
    )
    nc = noncausal_inverse(nmp, tr)
    diffs = [
        np.max(np.abs(optimal_inverse(nmp, tr, OptimalInverse(q)).input - nc.input))
        for q in (1e-2, 1e-5, 1e-8, 1e-11)
    ]
    assert np.all(np.diff(diffs) < 0)
    assert diffs[-1] < 1e-6 * np.ptp(nc.input)


def test_band_limited_is_exact_inside_and_dc_gain_outside(paper):
    tr = ss.periodic_trajectory(
        ss.Sawtooth(0.8), frequency_hz=50.0, amplitude=50.0, sample_rate_hz=FS, cycles=1,
        smoothing=ss.Smoothing(2000.0),
    )  # fmt: skip
    f_hi, df = 1000.0, 200.0
    ff = inverse_input(paper, tr, BandLimitedInverse((0.0, f_hi), transition_hz=df))
    f = tr.spectrum.frequencies_hz
    y, u = tr.spectrum.coefficients, ff.spectrum.coefficients
    g = paper.frequency_response(f)
    inside, outside = f < f_hi - df, f > f_hi
    np.testing.assert_allclose(u[inside], y[inside] / g[inside], rtol=1e-13)
    np.testing.assert_allclose(u[outside], y[outside] / paper.dc_gain, rtol=1e-13)
    # in the time domain: a trajectory inside the band gets the exact input ...
    slow = ss.periodic_trajectory(
        ss.Sawtooth(0.8), frequency_hz=50.0, amplitude=50.0, sample_rate_hz=FS, cycles=1,
        smoothing=ss.Smoothing(100.0, "gaussian"),
    )  # fmt: skip
    band = inverse_input(paper, slow, BandLimitedInverse((0.0, 3000.0)))
    exact = ss.feedforward(paper, slow, ss.PeriodicInverse())
    assert np.max(np.abs(band.input - exact.input)) < 1e-12 * np.ptp(exact.input)
    # ... and a band below its fundamental gives the DC-gain drive
    low = inverse_input(paper, slow, BandLimitedInverse((0.0, 20.0)))
    dc = ss.feedforward(paper, slow, ss.DCGain())
    assert np.max(np.abs(low.input - dc.input)) < 1e-12 * np.ptp(dc.input)
    zero = inverse_input(paper, slow, BandLimitedInverse((0.0, 20.0), outside="zero"))
    assert np.allclose(zero.input, slow.spectrum.coefficients[0].real / paper.dc_gain)


def test_band_weight_is_smooth_and_monotone():
    f = np.linspace(0, 2000, 200_001)
    w = band_weight(f, (100.0, 1000.0), 200.0)
    assert w[0] == 0 and w[-1] == 0 and np.all(w[(f >= 300) & (f <= 800)] == 1)
    assert np.max(np.abs(np.diff(w))) < 1e-3  # continuous (raised cosine)
    assert np.all(np.diff(w[f >= 800]) <= 0) and np.all(np.diff(w[f <= 300]) >= 0)


def test_band_from_uncertainty(paper):
    f = np.logspace(1, 4, 301)
    du = f / 1000.0
    m = BandLimitedInverse.from_uncertainty(f, du)
    assert m.band_hz[0] == 0.0 and m.band_hz[1] == pytest.approx(1000.0, rel=1e-3)
    obj = ModelUncertainty(
        frequency_hz=f,
        relative_error=du,
        relative_uncertainty=du,
        inversion_band_hz=(10.0, 1000.0),
        crosses_one=True,
        beats_dc_gain=np.ones(f.size, dtype=bool),
        dc_gain_band_hz=None,
        input_edge_hz=500.0,
        recommended_cutoff_hz=500.0,
        reason="test",
    )
    assert BandLimitedInverse.from_uncertainty(obj).band_hz == m.band_hz
    duck = SimpleNamespace(frequency_hz=f, relative_uncertainty=np.full(f.size, 0.1))
    assert BandLimitedInverse.from_uncertainty(duck).band_hz == (0.0, 1e4)
    assert BandLimitedInverse.from_uncertainty(f, 1 + du).band_hz == (0.0, 0.0)


def test_frequency_domain_methods_refuse_short_moves(nmp):
    short = ss.finite_move(
        ss.Sawtooth(0.8),
        frequency_hz=100.0,
        amplitude=1.0,
        sample_rate_hz=FS,
        cycles=1,
        smoothing=ss.Smoothing(500.0, "gaussian"),
    )
    with pytest.raises(StickslipError, match="settle_s"):
        optimal_inverse(nmp, short, OptimalInverse(1e-9))


def test_strategies_validate():
    with pytest.raises(StickslipError):
        PreviewInverse(-1.0)
    with pytest.raises(StickslipError):
        BandLimitedInverse((10.0, 5.0))
    with pytest.raises(StickslipError):
        BandLimitedInverse((0.0, 5.0), outside="nothing")  # type: ignore[arg-type]
