"""Excitation signals: spectra, crest factors, sweeps, amplifier ranges, CSV, bad input."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
import scipy.signal

from stickslip._errors import StickslipError
from stickslip._feedforward.core import StickslipWarning
from stickslip._identify.excite import (
    Excitation,
    band_limited_noise,
    chirp,
    crest_factor_of,
    find_excitation_sidecar,
    multisine,
    read_excitation_sidecar,
    write_excitation,
    write_excitation_csv,
)

FS = 20_000.0


def _period_spectrum(exc: Excitation) -> np.ndarray:
    n = exc.settings["period_samples"]
    x = exc.u[:n] - np.mean(exc.u[:n])
    return np.abs(np.fft.rfft(x)) / n


# ---------------------------------------------------------------------------- multisine
@pytest.mark.parametrize("spacing", ["linear", "log"])
def test_multisine_lines_exactly_in_band(spacing):
    f_lo, f_hi, period = 37.0, 2013.0, 0.25  # resolution 4 Hz: lines 40..2012 Hz
    kw = {"n_lines": 40} if spacing == "log" else {}
    exc = multisine(f_lo, f_hi, period, FS, spacing=spacing, **kw)
    mag = _period_spectrum(exc)
    df = 1 / period
    lines = np.flatnonzero(mag > 1e-9 * mag.max())  # numerical floor of an irfft: ~1e-16
    np.testing.assert_allclose(lines * df, exc.settings["lines_hz"], rtol=0, atol=1e-9)
    assert np.all(lines * df >= f_lo) and np.all(lines * df <= f_hi)
    if spacing == "linear":
        assert lines.tolist() == list(range(10, 504))  # every line of the band, nothing else
    else:
        assert 30 <= lines.size <= 40  # duplicates at the low end merged
        ratios = np.diff(np.log(lines))
        assert ratios[-5:].max() < 2.5 * ratios[-5:].min()  # roughly log-spaced at the top
    # equal amplitudes on all lines
    np.testing.assert_allclose(mag[lines], mag[lines].mean(), rtol=1e-9)
    assert exc.band_hz == (lines[0] * df, lines[-1] * df)


def test_multisine_periods_repeat_exactly():
    exc = multisine(50, 1000, 0.1, FS, periods=3)
    n = exc.settings["period_samples"]
    assert n == 2000 and exc.u.size == 3 * n
    np.testing.assert_array_equal(exc.u[:n], exc.u[n : 2 * n])
    np.testing.assert_array_equal(exc.u[:n], exc.u[2 * n :])


def test_multisine_crest_factor_beats_equal_phases():
    exc = multisine(10, 2000, 0.5, FS)
    k = np.round(np.array(exc.settings["lines_hz"]) * 0.5).astype(int)
    n = exc.settings["period_samples"]
    t = np.arange(n)
    equal = np.cos(2 * np.pi * np.outer(k, t) / n).sum(axis=0)
    cf_equal = crest_factor_of(equal)
    assert cf_equal == pytest.approx(math.sqrt(2 * k.size), rel=1e-6)  # 44.6 for 995 lines
    # the reported crest factor is that of the samples written
    assert exc.crest_factor == pytest.approx(crest_factor_of(exc.u), rel=1e-12)
    assert exc.crest_factor < exc.settings["crest_factor_schroeder"] < cf_equal / 20
    assert exc.crest_factor < 1.5  # measured 1.44 after 200 iterations


def test_multisine_requested_crest_factor_is_met_near_the_request():
    exc = multisine(10, 2000, 0.5, FS, crest_factor=1.6)
    assert exc.settings["crest_factor_met"] is True
    assert 1.5 < exc.crest_factor <= 1.6  # 1.5995 after 32 iterations (Schroeder: 1.82)
    assert exc.settings["iterations"] < 200


def test_multisine_impossible_crest_factor_is_reported():
    with pytest.warns(StickslipWarning, match="misses the requested 1.050"):
        exc = multisine(10, 2000, 0.5, FS, crest_factor=1.05, iterations=30)
    assert exc.settings["crest_factor_met"] is False
    assert exc.settings["crest_factor_target"] == 1.05
    assert exc.crest_factor > 1.05
    assert exc.settings["iterations"] == 30


# ---------------------------------------------------------------------------- chirps
def _instantaneous_frequency(exc: Excitation) -> np.ndarray:
    x = exc.u - exc.settings["offset"]
    phase = np.unwrap(np.angle(scipy.signal.hilbert(x)))
    return np.gradient(phase) * exc.sample_rate_hz / (2 * np.pi)


@pytest.mark.parametrize("method", ["linear", "logarithmic"])
def test_chirp_sweeps_the_band(method):
    f_lo, f_hi, T = 50.0, 2000.0, 2.0
    exc = chirp(f_lo, f_hi, T, FS, method=method)
    assert exc.kind == ("chirp-linear" if method == "linear" else "chirp-log")
    fi = _instantaneous_frequency(exc)
    t = exc.t_s
    if method == "linear":
        expected = f_lo + (f_hi - f_lo) * t / T
    else:
        expected = f_lo * (f_hi / f_lo) ** (t / T)
    # away from the record ends (Hilbert edge effects), within 1 %
    for tt in (0.05, 0.1, 1.0, 1.9, 1.95):
        i = int(tt * FS)
        window = slice(i - 200, i + 200)  # about one period at 50 Hz
        assert np.mean(fi[window]) == pytest.approx(np.mean(expected[window]), rel=0.01)
    # the whole record is the closed-form sweep, starting at phase 0 (a sine)
    if method == "linear":
        phase = 2 * np.pi * (f_lo * t + 0.5 * (f_hi - f_lo) / T * t**2)
    else:
        phase = 2 * np.pi * f_lo * T / np.log(f_hi / f_lo) * ((f_hi / f_lo) ** (t / T) - 1)
    x = exc.u - exc.settings["offset"]
    np.testing.assert_allclose(x / exc.settings["scale"], np.sin(phase), atol=1e-9)
    # the zero crossings near the end are spaced by half a period of f_hi
    last = x[-400:]
    crossings = np.flatnonzero(np.diff(np.signbit(last)))
    spacing = np.mean(np.diff(crossings)) / FS
    assert spacing == pytest.approx(1 / (2 * f_hi), rel=0.02)


def test_chirp_fade_starts_and_ends_at_the_offset():
    exc = chirp(20, 1000, 1.0, FS, fade_s=0.1, input_range=(0.0, 150.0), margin=2.0)
    off = exc.settings["offset"]
    assert exc.u[0] == pytest.approx(off, abs=1e-12)
    assert abs(exc.u[-1] - off) < 1e-3 * exc.settings["scale"]
    assert np.max(exc.u) == 148.0 and np.min(exc.u) == 2.0
    # the envelope grows over the fade: the first 10 ms stay well below the peak
    assert np.max(np.abs(exc.u[:200] - off)) < 0.1 * (148.0 - off)


# ---------------------------------------------------------------------------- noise
def test_noise_is_band_limited_and_seeded():
    f_lo, f_hi = 200.0, 1500.0
    exc = band_limited_noise(f_lo, f_hi, 10.0, FS, seed=7)
    f, p = scipy.signal.welch(exc.u, fs=FS, nperseg=4096)
    inband = np.mean(p[(f > 1.2 * f_lo) & (f < 0.8 * f_hi)])
    below = np.max(p[(f > 5) & (f < f_lo / 4)])
    above = np.max(p[f > 2 * f_hi])
    assert 10 * np.log10(inband / below) > 40  # measured 96 dB
    assert 10 * np.log10(inband / above) > 40  # measured 60 dB (Butterworth 4, run twice)
    # flat in the band: no part of the passband more than 3 dB off the mean
    band = p[(f > 1.2 * f_lo) & (f < 0.8 * f_hi)]
    smooth = np.convolve(band, np.ones(16) / 16, mode="valid")
    assert np.all(np.abs(10 * np.log10(smooth / inband)) < 3)
    again = band_limited_noise(f_lo, f_hi, 10.0, FS, seed=7)
    other = band_limited_noise(f_lo, f_hi, 10.0, FS, seed=8)
    np.testing.assert_array_equal(exc.u, again.u)
    assert not np.array_equal(exc.u, other.u)
    assert exc.settings["seed"] == 7


def test_lowpass_noise_from_zero():
    exc = band_limited_noise(0.0, 500.0, 5.0, FS, seed=1)
    f, p = scipy.signal.welch(exc.u, fs=FS, nperseg=4096)
    assert np.mean(p[(f > 0) & (f < 400)]) > 1e4 * np.max(p[f > 1000])


# ---------------------------------------------------------------------------- range
def _all_kinds(**kw):
    return [
        chirp(20, 2000, 0.5, FS, **kw),
        chirp(20, 2000, 0.5, FS, method="logarithmic", fade_s=0.05, **kw),
        multisine(20, 2000, 0.05, FS, periods=2, **kw),
        multisine(20, 2000, 0.05, FS, spacing="log", n_lines=20, **kw),
        band_limited_noise(20, 2000, 0.5, FS, seed=3, fade_s=0.05, **kw),
    ]


@pytest.mark.parametrize(
    ("input_range", "margin"), [((-150.0, 150.0), 0.0), ((0.0, 150.0), 5.0), ((-10.0, 30.0), 0.5)]
)
def test_every_signal_fills_the_amplifier_range_exactly(input_range, margin):
    lo, hi = input_range
    for exc in _all_kinds(input_range=input_range, margin=margin):
        assert np.max(exc.u) == hi - margin, exc.kind
        assert np.min(exc.u) == lo + margin, exc.kind
        assert exc.settings["input_range"] == [lo, hi]
        json.dumps(exc.settings)  # JSON-able


def test_amplitude_around_the_offset():
    for exc in _all_kinds(input_range=(0.0, 150.0), amplitude=50.0, offset=60.0):
        dev = exc.u - 60.0
        assert np.max(np.abs(dev)) == pytest.approx(50.0, rel=1e-12), exc.kind
        assert np.min(exc.u) >= 0.0 and np.max(exc.u) <= 150.0
    with pytest.raises(StickslipError, match="at most 40"):
        chirp(20, 2000, 0.5, FS, input_range=(0.0, 150.0), amplitude=50.0, offset=40.0)


def test_excitation_arrays_are_read_only():
    exc = chirp(20, 2000, 0.1, FS)
    with pytest.raises(ValueError):
        exc.u[0] = 1.0
    with pytest.raises(AttributeError):
        exc.kind = "noise"  # type: ignore[misc]


# ---------------------------------------------------------------------------- CSV
def test_csv_round_trip(tmp_path):
    exc = multisine(20, 2000, 0.05, FS, periods=2, input_range=(0.0, 150.0))
    path = tmp_path / "exc.csv"
    write_excitation_csv(exc, path)
    with path.open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["time_s", "input"]
    data = np.array(rows[1:], dtype=float)
    np.testing.assert_allclose(data[:, 0], exc.t_s, rtol=1e-11, atol=1e-15)
    np.testing.assert_allclose(data[:, 1], exc.u, rtol=1e-11, atol=1e-12)
    assert data[:, 1].max() == 150.0 and data[:, 1].min() == 0.0
    with pytest.raises(StickslipError, match="already exists"):
        write_excitation_csv(exc, path)
    other = chirp(20, 2000, 0.01, FS)
    write_excitation_csv(other, path, force=True)
    assert len(path.read_text().splitlines()) == 1 + other.u.size
    assert not [p for p in tmp_path.iterdir() if p.name != "exc.csv"]  # no temporary left


# ---------------------------------------------------------------------------- sidecar
def test_sidecar_beside_the_csv_says_what_estimate_needs(tmp_path):
    exc = multisine(20, 2000, 0.05, FS, periods=3, input_range=(0.0, 150.0))
    csv_path, json_path = write_excitation(exc, tmp_path / "EXC.csv")
    assert json_path == tmp_path / "EXC.json" and csv_path.is_file()
    d = json.loads(json_path.read_text())
    assert d["command"] == "excite" and d["csv"] == "EXC.csv" and d["kind"] == "multisine"
    assert d["band_hz"] == [20.0, 2000.0] and d["sample_rate_hz"] == FS
    assert d["period_samples"] == 1000 and d["period_s"] == pytest.approx(0.05)
    assert d["periods"] == 3 and d["n_samples"] == 3000 and d["seed"] is None
    # the offset is the signal's zero (where fades start); the amplitude the peak about it
    assert d["offset"] == exc.settings["offset"]
    assert d["amplitude"] == pytest.approx(float(np.max(np.abs(exc.u - d["offset"]))))
    assert 74.0 < d["amplitude"] < 76.0
    info = read_excitation_sidecar(json_path)
    assert info.periodic and info.period_samples == 1000 and info.period_s == pytest.approx(0.05)
    assert info.lines_hz is not None and info.lines_hz[0] == 20.0 and len(info.lines_hz) == 100
    noise = band_limited_noise(20, 2000, 0.2, FS, seed=7)
    sub = tmp_path / "noise"
    sub.mkdir()
    write_excitation(noise, sub / "N.csv")
    n_info = read_excitation_sidecar(sub / "N.json")
    assert not n_info.periodic and n_info.seed == 7 and n_info.kind == "noise"
    assert n_info.periods == 1 and n_info.band_hz == (20.0, 2000.0)


def test_sidecar_is_found_beside_the_records(tmp_path):
    exc = chirp(20, 2000, 0.05, FS)
    rec = tmp_path / "RECORDS.csv"
    rec.write_text("time_s,input,output\n0,0,0\n")
    assert find_excitation_sidecar(rec) is None
    (tmp_path / "notes.json").write_text('{"command": "invert"}')  # another JSON: ignored
    (tmp_path / "broken.json").write_text("{")
    write_excitation(exc, tmp_path / "EXC.csv")
    assert find_excitation_sidecar(rec) == tmp_path / "EXC.json"
    write_excitation(exc, tmp_path / "EXC2.csv")
    with pytest.raises(StickslipError, match=r"several excitation sidecars .*--excitation"):
        find_excitation_sidecar(rec)
    write_excitation(exc, tmp_path / "RECORDS.csv", force=True)  # RECORDS.json wins
    assert find_excitation_sidecar(rec) == tmp_path / "RECORDS.json"


def test_sidecar_writes_both_files_or_neither(tmp_path):
    exc = chirp(20, 2000, 0.05, FS)
    (tmp_path / "EXC.json").write_text("{}")
    with pytest.raises(StickslipError, match="already exists"):
        write_excitation(exc, tmp_path / "EXC.csv")
    assert not (tmp_path / "EXC.csv").exists()
    with pytest.raises(StickslipError, match=r"should end in \.csv"):
        write_excitation(exc, tmp_path / "EXC.txt")
    for text, match in (
        ("{", "is not JSON"),
        ('{"command": "invert"}', "not an excitation sidecar"),
        ('{"command": "excite", "kind": "multisine"}', "lacks or garbles"),
    ):
        (tmp_path / "bad.json").write_text(text)
        with pytest.raises(StickslipError, match=match):
            read_excitation_sidecar(tmp_path / "bad.json")
    with pytest.raises(StickslipError, match="not found"):
        read_excitation_sidecar(tmp_path / "missing.json")


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: chirp(20, 12_000, 1, FS), "raise the sample rate above 24000"),
        (lambda: multisine(20, 10_000, 0.1, FS), "Nyquist"),
        (lambda: band_limited_noise(20, 2000, 1, 3000.0), "raise the sample rate above 4000"),
        (lambda: chirp(2000, 2000, 1, FS), "must be below f_hi"),
        (lambda: multisine(3000, 2000, 0.1, FS), "must be below f_hi"),
        (lambda: band_limited_noise(500, 100, 1, FS), "must be below f_hi"),
        (lambda: chirp(20, 2000, 0, FS), "duration_s must be a positive"),
        (lambda: band_limited_noise(20, 2000, -1, FS), "duration_s must be a positive"),
        (lambda: chirp(20, 2000, 1e-4, FS), "make it at least"),
        (lambda: multisine(20, 2000, 0.0, FS), "period_s must be a positive"),
        (lambda: chirp(20, 2000, 1, FS, amplitude=0.0), "amplitude must be a positive"),
        (lambda: multisine(20, 2000, 0.1, FS, amplitude=-3.0), "amplitude must be a positive"),
        (lambda: chirp(20, 2000, 1, FS, input_range=(150, -150)), "amplifier range .* empty"),
        (lambda: chirp(20, 2000, 1, FS, input_range=(0, 0)), "amplifier range .* empty"),
        (lambda: chirp(20, 2000, 1, FS, input_range=(0, 10), margin=5), "margin below 5"),
        (lambda: chirp(20, 2000, 1, FS, margin=-1), "margin must be >= 0"),
        (lambda: chirp(20, 2000, 1, 0.0), "sample_rate_hz must be a positive"),
        (lambda: chirp(0, 2000, 1, FS, method="logarithmic"), "f_lo must be > 0"),
        (lambda: multisine(20, 2000, 0.100025, FS), "not a whole number; choose period_s"),
        (lambda: multisine(101, 109, 0.1, FS), "holds no line .* lengthen period_s"),
        (lambda: multisine(20, 2000, 0.1, FS, crest_factor=0.9), "crest factor below 1"),
        (lambda: multisine(20, 2000, 0.1, FS, periods=0), "periods must be"),
        (lambda: chirp(20, 2000, 1, FS, fade_s=0.6), "shorten the fade"),
        (lambda: chirp(20, 2000, 1, FS, method="cubic"), "linear' or 'logarithmic"),  # type: ignore[arg-type]
        (lambda: band_limited_noise(20, 2000, 1, FS, order=0), "filter order"),
    ],
)
def test_bad_input_says_what_to_change(call, match):
    with pytest.raises(StickslipError, match=match) as info:
        call()
    assert "\n" not in str(info.value)
