"""Identification (the paper's Fig. 3 workflow) and model uncertainty.

Synthetic measurements come from known models (the paper's Table I among them) with 1 %
complex Gaussian noise: ``H = G (1 + 0.01 (n1 + j n2) / sqrt(2))``, n1, n2 standard normal, so
the relative noise has RMS 0.01.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import stickslip as ss
from stickslip._errors import StickslipError
from stickslip._identify.fit import (
    FitResult,
    bode_figure,
    coherence_weight,
    fit_errors,
    fit_model,
    order_scan,
)
from stickslip._identify.uncertainty import model_uncertainty
from stickslip._identify.workflow import random_actuator
from stickslip._model.paper import PHASE_COMPENSATING_POLES, PHASE_COMPENSATING_ZEROS

NOISE = 0.01
F = np.geomspace(10.0, 1000.0, 2000)  # the paper's measured range, up to 1 kHz


def noisy(h: np.ndarray, rng: np.random.Generator, sigma: float = NOISE) -> np.ndarray:
    n = rng.standard_normal(h.size) + 1j * rng.standard_normal(h.size)
    return h * (1 + sigma * n / np.sqrt(2))


def with_mode_above_band(model: ss.ActuatorModel, f_hz: float, zeta: float) -> np.ndarray:
    """Response of ``model`` times an unmodeled unit-DC-gain mode at ``f_hz`` (above the band)."""
    s = 2j * np.pi * F
    w = 2 * np.pi * f_hz
    return model.frequency_response(F) * w**2 / (s**2 + 2 * zeta * w * s + w**2)


def fit_paper_6_4(f, h=None, **kw) -> FitResult:
    return fit_model(
        f,
        h,
        n_poles=6,
        n_zeros=4,
        fixed_zeros=PHASE_COMPENSATING_ZEROS,
        fixed_poles=PHASE_COMPENSATING_POLES,
        **kw,
    )


def assert_resonances(model: ss.ActuatorModel, truth: ss.ActuatorModel) -> None:
    got = sorted(model.resonances())
    want = sorted(truth.resonances())
    assert len(got) == len(want)
    for (fg, zg), (fw, zw) in zip(got, want, strict=True):
        assert abs(fg / fw - 1) < 0.005, (fg, fw)
        assert abs(zg / zw - 1) < 0.10, (zg, zw)


# ----------------------------------------------------------------------------- recovery
@pytest.mark.parametrize("method", ["sk", "vf"])
def test_paper_model_recovered_from_noisy_data_with_mode_above_band(paper, rng, method):
    """An unmodeled mode at 4 kHz (7 % at 1 kHz): the free 6-pole/4-zero fit absorbs it in its
    real poles and zeros, as the paper's compensating pairs do."""
    truth = with_mode_above_band(paper, 4000.0, 0.02)
    h = noisy(truth, rng)
    r = fit_model(F, h, n_poles=6, n_zeros=4, method=method)
    assert r.model.order == 6 and r.model.zeros.size == 4
    assert_resonances(r.model, paper)
    # Within the noise: the residual against the noisy data is the noise level (a fit that
    # misses the data would be larger, one that fits the noise would be smaller), and the
    # error against the noise-free truth is well below the noise.
    assert 0.9 * NOISE < r.residual < 1.1 * NOISE
    err = np.abs(r.model.frequency_response(F) / truth - 1)
    assert np.sqrt(np.mean(err**2)) < 0.25 * NOISE
    assert np.max(err) < NOISE


@pytest.mark.parametrize("method", ["sk", "vf"])
def test_fixed_pairs_with_mode_further_above_band(paper, rng, method):
    truth = with_mode_above_band(paper, 8000.0, 0.02)
    h = noisy(truth, rng)
    r = fit_paper_6_4(F, h, method=method)
    assert_resonances(r.model, paper)
    assert 0.9 * NOISE < r.residual < 1.1 * NOISE
    err = np.abs(r.model.frequency_response(F) / truth - 1)
    assert np.sqrt(np.mean(err**2)) < 0.5 * NOISE


def test_free_fit_without_fixed_roots_recovers_resonances(paper, rng):
    # SK here: from this start vector fitting stops in a local minimum (residual 1.5 %).
    h = noisy(paper.frequency_response(F), rng)
    r = fit_model(F, h, n_poles=6, n_zeros=4, method="sk")
    # Two resonances and the antiresonance; the pairs above the band are not identifiable.
    assert_resonances(r.model.without(poles=[p for p in r.model.poles if p.imag == 0]), paper)
    assert r.residual < 1.1 * NOISE


def test_noise_free_paper_data_recovered_exactly(paper):
    r = fit_paper_6_4(F, paper.frequency_response(F))
    assert r.converged
    np.testing.assert_allclose(r.model.poles, paper.poles, rtol=1e-8)
    np.testing.assert_allclose(r.model.zeros, paper.zeros, rtol=1e-8)
    assert r.model.gain == pytest.approx(paper.gain, rel=1e-8)
    assert r.model.s_unit == "rad/ms" and r.model.unit == "um/V"


def test_s_unit_of_result(paper):
    r = fit_model(
        F,
        paper.frequency_response(F),
        n_poles=6,
        n_zeros=4,
        s_unit="rad/s",
        fixed_zeros=(-94248.0, -94248.0),
        fixed_poles=(-11938.0, -11938.0),
    )
    assert r.model.s_unit == "rad/s"
    np.testing.assert_allclose(r.model.with_s_unit("rad/ms").poles, paper.poles, rtol=1e-8)


# ----------------------------------------------------------------------------- Fig. 3
def test_paper_workflow_lower_order_then_phase_compensated(paper, rng):
    """Fig. 3: a 4-pole/2-zero magnitude fit matches |G| but its phase is off by more than 20
    degrees near 1 kHz; with z3,4 and p5,6 fixed at Table I's values the 6/4 fit removes the
    phase error."""
    truth = paper.frequency_response(F)
    h = noisy(truth, rng)
    low = fit_model(F, h, n_poles=4, n_zeros=2, target="magnitude")
    assert low.model.order == 4 and low.model.is_minimum_phase
    e_low = fit_errors(low.model, F, truth)
    assert e_low["magnitude_db_rms"] < 0.6
    assert e_low["magnitude_db_max"] < 2.5  # the paper's lower-order model: 2.1 dB at 1 kHz
    near_1k = fit_errors(low.model, F, truth, band_hz=(800.0, 1000.0))
    assert near_1k["phase_deg_max"] > 20.0
    assert len(low.model.resonances()) == 2

    full = fit_paper_6_4(F, h)
    e_full = fit_errors(full.model, F, truth)
    assert e_full["phase_deg_max"] < 1.0  # against the noise-free response
    assert e_full["magnitude_db_max"] < 0.1
    e_data = fit_errors(full.model, F, h)  # against the data: the 1 % noise is ~0.6 deg RMS
    assert e_data["phase_deg_rms"] < 0.7


def test_complex_lower_order_fit_cannot_fix_phase(paper):
    truth = paper.frequency_response(F)
    low = fit_model(F, truth, n_poles=4, n_zeros=2)
    assert low.phase_error_deg > 20.0


def test_bode_figure_writes_png(tmp_path, paper, rng):
    h = noisy(paper.frequency_response(F), rng)
    low = fit_model(F, h, n_poles=4, n_zeros=2, target="magnitude").model
    full = fit_paper_6_4(F, h).model
    out = tmp_path / "fig3.png"
    bode_figure(out, F, h, {"lower-order": low, "phase-compensated": full}, band_hz=(10, 1000))
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    with pytest.raises(StickslipError):
        bode_figure(out, F, h, {"x": full})  # exists, no force
    bode_figure(out, F, h, {"x": full}, force=True)


# ----------------------------------------------------------------------------- order scan
def test_order_scan_drops_sharply_at_true_order(paper, rng):
    h = noisy(paper.frequency_response(F), rng, sigma=0.002)
    scan = order_scan(
        F,
        h,
        poles=[4, 5, 6, 7],
        zeros=[2, 3, 4],
        fixed_zeros=PHASE_COMPENSATING_ZEROS,
        fixed_poles=PHASE_COMPENSATING_POLES,
    )
    res = {(p, z): r for p, z, r in scan.rows()}
    assert res[(6, 4)] < 1.2 * 0.002
    assert res[(4, 2)] > 20 * res[(6, 4)]  # two poles short of the true order
    assert res[(5, 3)] > 5 * res[(6, 4)]
    assert res[(7, 4)] > 0.9 * res[(6, 4)]  # more poles do not help
    assert scan.suggest() == (6, 4)
    assert "poles" in scan.table()


# ----------------------------------------------------------------------------- property
@st.composite
def stable_models(draw):
    """1-2 modes (50-1500 Hz, at least 20 % apart: repeated roots are ill-conditioned for any
    fit), 0-1 real pole, 0..order real zeros."""
    n_pairs = draw(st.integers(1, 2))
    n_real = draw(st.integers(0, 1))
    poles = []
    freqs = draw(
        st.lists(st.floats(50.0, 1500.0), min_size=n_pairs, max_size=n_pairs).filter(
            lambda v: len(v) < 2 or max(v) > 1.2 * min(v)
        )
    )
    for fn in freqs:
        zeta = draw(st.floats(0.01, 0.5))
        wn = 2 * np.pi * fn / 1e3
        p = complex(-zeta * wn, wn * np.sqrt(1 - zeta**2))
        poles += [p, p.conjugate()]
    for _ in range(n_real):
        poles.append(-2 * np.pi * draw(st.floats(30.0, 3000.0)) / 1e3)
    n_zeros = draw(st.integers(0, len(poles)))
    zeros = [-2 * np.pi * draw(st.floats(30.0, 3000.0)) / 1e3 for _ in range(n_zeros)]
    gain = draw(st.floats(0.1, 10.0)) * draw(st.sampled_from([1.0, -1.0]))
    return ss.ActuatorModel.from_zpk(zeros, poles, gain, s_unit="rad/ms")


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(model=stable_models(), method=st.sampled_from(["sk", "vf"]))
def test_property_noise_free_fit_reproduces_response(model, method):
    f = np.geomspace(10.0, 2000.0, 400)
    h = model.frequency_response(f)
    r = fit_model(f, h, n_poles=model.order, n_zeros=model.zeros.size, method=method)
    err = np.max(np.abs(r.model.frequency_response(f) / h - 1))
    assert err < 1e-6


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(n_poles=4, n_zeros=5), "improper"),
        (dict(n_poles=6, n_zeros=4, band_hz=(10.0, 2000.0)), "outside the measured data"),
        (dict(n_poles=6, n_zeros=4, band_hz=(2000.0, 3000.0)), "outside the measured data"),
        (dict(n_poles=6, n_zeros=4, band_hz=(500.0, 501.0)), "points"),
        (dict(n_poles=2, n_zeros=2, fixed_zeros=(-1.0, -2.0, -3.0)), "exceed the totals"),
        (dict(n_poles=4, n_zeros=2, fixed_poles=(1.0,)), "not stable"),
        (dict(n_poles=0, n_zeros=0), "at least 1"),
        (dict(n_poles=4, n_zeros=2, method="ls"), "unknown fit method"),
        (dict(n_poles=4, n_zeros=2, s_unit="Hz"), "unknown s unit"),
        (dict(n_poles=40, n_zeros=38), "ill-conditioned|degenerate|degree"),
    ],
)
def test_bad_requests(paper, kwargs, match):
    h = paper.frequency_response(F)
    with pytest.raises(StickslipError, match=match):
        fit_model(F, h, **kwargs)


def test_bad_data(paper):
    h = paper.frequency_response(F)
    bad = h.copy()
    bad[10] = np.nan
    with pytest.raises(StickslipError, match="not finite"):
        fit_model(F, bad, n_poles=4, n_zeros=2)
    with pytest.raises(StickslipError, match="positive"):
        fit_model(np.r_[0.0, F[1:]], h, n_poles=4, n_zeros=2)
    with pytest.raises(StickslipError, match="shape"):
        fit_model(F[:-1], h, n_poles=4, n_zeros=2)
    with pytest.raises(StickslipError, match="points"):
        fit_model(F[:5], h[:5], n_poles=6, n_zeros=4)
    with pytest.raises(StickslipError, match="weight"):
        fit_model(F, h, n_poles=4, n_zeros=2, weight=-np.ones_like(F))


def test_weights_ignore_corrupted_points(paper):
    h = paper.frequency_response(F).copy()
    h[::50] *= 3.0  # outliers
    w = np.ones_like(F)
    w[::50] = 0.0
    r = fit_paper_6_4(F, h, weight=w)
    np.testing.assert_allclose(r.model.poles, paper.poles, rtol=1e-7)
    cw = coherence_weight(np.where(w > 0, 0.99, 0.0))
    assert np.all(cw[::50] == 0) and np.all(cw[1:50] > 9)


# ----------------------------------------------------------------------------- uncertainty
def test_uncertainty_matches_true_model_error_and_band_edge(paper, rng):
    """Data from the paper's actuator with every root 5 % higher in frequency; the model is
    Table I. The true |dG/G| crosses 1 just above the shifted 508 Hz resonance."""
    true = paper.perturbed(frequency_scale=1.05)
    d_true = np.abs(true.frequency_response(F) / paper.frequency_response(F) - 1)
    i = int(np.nonzero(d_true >= 1)[0][0])
    h = noisy(true.frequency_response(F), rng, sigma=0.003)
    u = model_uncertainty(paper, F, h)
    assert u.crosses_one
    assert F[i - 1] <= u.inversion_band_hz[1] <= F[i]  # within the grid step of the crossing
    err = np.abs(u.relative_error - d_true)
    assert np.max(err) < 0.03  # at the sharpest peak (1.39) the estimate is 2 % low
    assert np.all(err < 0.05 * d_true + 0.015)  # 0.011 at the sharp dip at 477 Hz
    below = F < 400.0  # away from the resonances the noise (0.3 %) dominates
    assert np.all(err[below] < 0.02 * d_true[below] + 0.002)
    assert np.all(u.relative_uncertainty >= u.relative_error)
    assert u.recommended_cutoff_hz <= u.inversion_band_hz[1]
    assert u.recommended_cutoff_hz == pytest.approx(508, abs=3)  # last resonance of Table I
    assert "Hz" in u.reason and "\n" not in u.reason


def test_uncertainty_small_error_trusted_to_end_of_data(paper, rng):
    true = paper.perturbed(frequency_scale=1.02)  # peak |dG/G| 0.56: inversion still helps
    h = noisy(true.frequency_response(F), rng)
    u = model_uncertainty(paper, F, h)
    assert not u.crosses_one and u.inversion_band_hz == (10.0, 1000.0)
    assert u.dc_gain_band_hz is not None and u.dc_gain_band_hz[1] > 900.0


def test_uncertainty_from_several_measurements_includes_spread(paper, rng):
    h = np.array(
        [noisy(paper.perturbed(gain_scale=g).frequency_response(F), rng) for g in (0.9, 1.0, 1.1)]
    )
    u = model_uncertainty(paper, F, h)
    one = model_uncertainty(paper, F, h[1])
    # the 10 % gain spread between actuators: the bound is about 2 x 0.1 at all frequencies
    assert np.median(u.relative_uncertainty) == pytest.approx(0.2, rel=0.15)
    assert np.median(one.relative_uncertainty) < 0.02


def test_uncertainty_bad_input(paper):
    h = paper.frequency_response(F)
    with pytest.raises(StickslipError):
        model_uncertainty(paper, F, h[:-1])
    with pytest.raises(StickslipError):
        model_uncertainty(paper, F, h, band_hz=(5.0, 500.0))


# ----------------------------------------------------------------------------- refinement
def _pair(f_hz: float, zeta: float) -> list[complex]:
    w = 2 * np.pi * f_hz / 1e3
    p = complex(-zeta * w, w * np.sqrt(1 - zeta**2))
    return [p, p.conjugate()]


def issue_actuator(rhp_zero_hz: float | None = None) -> ss.ActuatorModel:
    """Issue 11's actuator: modes at 1.3 and 2.1 kHz, an antiresonance at 1.7 kHz, real poles at
    2.6 and 3.9 kHz, real zeros at 6 and 9 kHz (relative degree 2), DC gain 0.8 um/V. With
    ``rhp_zero_hz`` the 6 kHz zero is replaced by a right-half-plane zero there."""
    poles = [*_pair(1300, 0.03), *_pair(2100, 0.025), -2 * np.pi * 2.6, -2 * np.pi * 3.9]
    second = -2 * np.pi * 6.0 if rhp_zero_hz is None else 2 * np.pi * rhp_zero_hz / 1e3
    zeros = [*_pair(1700, 0.02), second, -2 * np.pi * 9.0]
    unit = ss.ActuatorModel.from_zpk(zeros, poles, 1.0, s_unit="rad/ms")
    return ss.ActuatorModel.from_zpk(zeros, poles, 0.8 / unit.dc_gain, s_unit="rad/ms")


ISSUE_F = np.geomspace(20.0, 5000.0, 600)


@pytest.mark.parametrize("method", ["vf", "sk"])
def test_issue_actuator_fit_reaches_the_noise_floor(method):
    """Issue 11: 600 points 20 Hz-5 kHz with 1 % noise. The linear fits alone leave a spurious
    pole/zero pair below the band and miss by several per cent; refined, the fit is within the
    noise: its residual is the noise level, its error against the truth well below it."""
    truth = issue_actuator()
    g = truth.frequency_response(ISSUE_F)
    worst = 0.0
    for seed in range(3):
        h = noisy(g, np.random.default_rng(seed))
        r = fit_model(ISSUE_F, h, n_poles=6, n_zeros=4, method=method)
        err = np.abs(r.model.frequency_response(ISSUE_F) / g - 1)
        worst = max(worst, float(np.max(err)))
        assert np.max(err) < 0.01, seed
        assert r.model.dc_gain == pytest.approx(0.8, rel=0.005)
        assert 0.9 * NOISE < r.residual < 1.1 * NOISE
        assert r.model.is_minimum_phase and r.refined and r.starts >= 1
        assert np.min(np.abs(r.model.poles_rad_s())) / (2 * np.pi) > 1000.0  # nothing below band
        assert_resonances(r.model.without(poles=[p for p in r.model.poles if p.imag == 0]), truth)
        linear = fit_model(ISSUE_F, h, n_poles=6, n_zeros=4, method=method, refine=False)
        assert linear.residual > r.residual
    assert worst < 0.01


def test_population_of_random_actuators_within_3_percent_and_dc_within_1_percent():
    """A fixed-seed population of actuator-like models (2-3 lightly damped modes anywhere in
    100 Hz-10 kHz, 1-2 real poles, relative degree 1-3; ``random_actuator``), each measured at
    600 points with 1 % complex noise and fitted with its true numbers of poles and zeros."""
    rng = np.random.default_rng(20260101)
    errors, dc_errors = [], []
    for _ in range(24):
        model, f = random_actuator(rng)
        g = model.frequency_response(f)
        r = fit_model(f, noisy(g, rng), n_poles=model.order, n_zeros=model.zeros.size)
        errors.append(float(np.max(np.abs(r.model.frequency_response(f) / g - 1))))
        dc_errors.append(abs(r.model.dc_gain / model.dc_gain - 1))
    assert max(errors) < 0.03, errors
    assert max(dc_errors) < 0.01, dc_errors
    assert np.median(errors) < 0.01


def test_minimum_phase_fit_and_what_the_data_call_for():
    """A right-half-plane zero at 3 kHz in the band: the free fit finds it and says the data
    call for a non-minimum-phase model; the constrained fit is minimum phase and says so too."""
    truth = issue_actuator(rhp_zero_hz=3000.0)
    g = truth.frequency_response(ISSUE_F)
    h = noisy(g, np.random.default_rng(4))
    free = fit_model(ISSUE_F, h, n_poles=6, n_zeros=4)
    assert not free.model.is_minimum_phase
    rhp = [z for z in free.model.zeros_rad_s() if z.real > 0]
    assert len(rhp) == 1 and abs(rhp[0]) / (2 * np.pi) == pytest.approx(3000.0, rel=0.03)
    assert np.max(np.abs(free.model.frequency_response(ISSUE_F) / g - 1)) < 0.02
    assert any("call for a non-minimum-phase model" in n for n in free.notes)
    mp = fit_model(ISSUE_F, h, n_poles=6, n_zeros=4, minimum_phase=True)
    assert mp.model.is_minimum_phase
    assert mp.residual > 10 * free.residual  # no minimum-phase model matches the phase
    assert any("call for a non-minimum-phase model" in n for n in mp.notes)
    # on minimum-phase data the constraint costs nothing and says nothing
    h0 = noisy(issue_actuator().frequency_response(ISSUE_F), np.random.default_rng(4))
    a = fit_model(ISSUE_F, h0, n_poles=6, n_zeros=4, minimum_phase=True)
    b = fit_model(ISSUE_F, h0, n_poles=6, n_zeros=4)
    assert a.model.is_minimum_phase and a.residual <= b.residual * 1.001
    assert not any("non-minimum-phase" in n for n in a.notes)


def test_spare_zero_goes_far_away_and_the_model_stays_minimum_phase():
    """The truth has relative degree 3; asked for 6 poles and 4 zeros the spare zero is not
    determined by the data. It ends far above the band (reported), in the left half plane (a
    right-half-plane one is reflected), or is removed when the fit drives it off to infinity."""
    poles = [*_pair(1300, 0.03), *_pair(2100, 0.025), -2 * np.pi * 2.6, -2 * np.pi * 3.9]
    truth = ss.ActuatorModel.from_zpk(
        [*_pair(1700, 0.02), -2 * np.pi * 6.0], poles, 1.0, s_unit="rad/ms"
    )
    g = truth.frequency_response(ISSUE_F)
    for seed in range(4):
        r = fit_model(ISSUE_F, noisy(g, np.random.default_rng(seed)), n_poles=6, n_zeros=4)
        assert r.model.is_minimum_phase, (seed, r.notes)
        assert np.max(np.abs(r.model.frequency_response(ISSUE_F) / g - 1)) < 0.01
        far = [z for z in r.model.zeros_rad_s() if abs(z) / (2 * np.pi) > 1e5]
        assert far or r.removed_zeros, seed
        assert any("far above the band" in n or "off to infinity" in n for n in r.notes)


def test_spare_pole_zero_pair_below_the_band_is_removed_and_dc_gain_kept(paper):
    """One pole and one zero more than the paper's 4/2 lower-order part needs: wherever the
    spare pair goes it must not corrupt the DC gain; below the band it is removed."""
    f = np.geomspace(20.0, 1000.0, 800)
    truth = paper.without(zeros=paper.zeros[paper.zeros.imag == 0])
    truth = truth.without(poles=truth.poles[truth.poles.imag == 0])
    g = truth.frequency_response(f)
    for seed in range(3):
        r = fit_model(f, noisy(g, np.random.default_rng(seed)), n_poles=5, n_zeros=3)
        assert r.model.dc_gain == pytest.approx(truth.dc_gain, rel=0.01), (seed, r.notes)
        assert np.max(np.abs(r.model.frequency_response(f) / g - 1)) < 0.02
        low = [p for p in r.model.poles_rad_s() if abs(p) / (2 * np.pi) < 20.0]
        assert not low or r.notes


def test_refinement_keeps_noise_free_fits_exact(paper):
    h = paper.frequency_response(F)
    r = fit_paper_6_4(F, h)
    lin = fit_paper_6_4(F, h, refine=False)
    assert r.refined and not lin.refined
    np.testing.assert_allclose(r.model.poles, lin.model.poles, rtol=1e-8)
    assert r.residual < 1e-9


def test_band_edge_within_one_point_is_snapped_with_a_note(paper):
    f = np.arange(12.2, 1000.0, 12.2)  # the bins of an estimate, 12.2 Hz apart
    h = paper.frequency_response(f)
    r = fit_paper_6_4(f, h, band_hz=(10.0, 1000.0))
    assert r.band_hz == (pytest.approx(12.2), pytest.approx(f[-1]))
    assert any("10 Hz is below the lowest measured frequency 12.2 Hz" in n for n in r.notes)
    assert any("above the highest measured frequency" in n for n in r.notes)
    with pytest.raises(StickslipError, match="outside the measured data"):
        fit_paper_6_4(f, h, band_hz=(12.2, 1100.0))  # more than a bin above
    with pytest.raises(StickslipError, match="outside the measured data"):
        fit_paper_6_4(F, paper.frequency_response(F), band_hz=(9.9, 1000.0))


def test_control_frequency_response_data_in_and_out(paper, rng):
    control = pytest.importorskip("control")
    h = noisy(paper.frequency_response(F), rng)
    frd = control.FrequencyResponseData(h, 2 * np.pi * F)
    a = fit_paper_6_4(frd)
    b = fit_paper_6_4(F, h)
    np.testing.assert_allclose(a.model.poles, b.model.poles, rtol=1e-9)
    data = ss.FrequencyResponseData(F, h, input_unit="mV", output_unit="nm")
    c = fit_paper_6_4(data)
    assert c.model.unit == "nm/mV"
    np.testing.assert_allclose(c.model.poles, b.model.poles, rtol=1e-9)
    back = data.to_control()
    assert isinstance(back, control.FrequencyResponseData)
    np.testing.assert_allclose(back.omega, 2 * np.pi * F)
    again = ss.FrequencyResponseData.from_control(back)
    np.testing.assert_allclose(again.response, h)
    with pytest.raises(StickslipError, match="alone"):
        fit_model(data, h, n_poles=4, n_zeros=2)
    with pytest.raises(StickslipError, match="give frequency_hz and response"):
        fit_model(F, n_poles=4, n_zeros=2)
