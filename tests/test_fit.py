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


def fit_paper_6_4(f, h, **kw) -> FitResult:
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
