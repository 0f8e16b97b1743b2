"""Measured frequency responses: CSV layouts, bad rows, H1 estimation against known systems."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from stickslip._errors import StickslipError
from stickslip._identify.excite import band_limited_noise, chirp, multisine
from stickslip._identify.measure import (
    FrequencyResponseData,
    estimate_frequency_response,
    estimate_periodic_response,
    frequency_response_csv,
    parse_column_map,
    read_frequency_response,
    read_time_records,
    welch_segment_for_band,
    welch_segments,
    write_frequency_response,
)

FS = 20_000.0


def _resonance(f_hz: float, zeta: float) -> tuple[np.ndarray, np.ndarray]:
    w = 2 * np.pi * f_hz
    return np.array([w * w]), np.array([1.0, 2 * zeta * w, w * w])


def second_order() -> tuple[np.ndarray, np.ndarray]:
    """1.4 um/V at DC, resonance at 450 Hz with damping 0.04."""
    num, den = _resonance(450.0, 0.04)
    return 1.4 * num, den


def fourth_order() -> tuple[np.ndarray, np.ndarray]:
    """Resonances at 450 Hz (0.04) and 1300 Hz (0.03), an antiresonance at 800 Hz (0.02)."""
    n1, d1 = _resonance(450.0, 0.04)
    n2, d2 = _resonance(1300.0, 0.03)
    wz = 2 * np.pi * 800.0
    num = np.polymul([1.0, 2 * 0.02 * wz, wz * wz], 1.4 * n1 * n2 / wz**2)
    return num, np.polymul(d1, d2)


def discretize(sys: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization (the DAQ holds each sample)."""
    b, a, _ = scipy.signal.cont2discrete(sys, 1 / FS, method="zoh")
    return np.ravel(b), np.ravel(a)


def sample_data(n: int = 300, coherence: bool = True) -> FrequencyResponseData:
    f = np.geomspace(1.0, 5000.0, n)
    s = 2j * np.pi * f
    num, den = fourth_order()
    h = np.polyval(num, s) / np.polyval(den, s) * np.exp(-s * 2e-4)  # a delay: phase < -360
    coh = np.linspace(0.2, 1.0, n) if coherence else None
    return FrequencyResponseData(f, h, coh, source="test")


# ---------------------------------------------------------------------------- data type
def test_data_is_frozen_and_validated():
    d = sample_data(10)
    with pytest.raises(ValueError):
        d.response[0] = 0
    with pytest.raises(ValueError):
        d.frequency_hz[0] = 0
    with pytest.raises(AttributeError):
        d.source = "x"  # type: ignore[misc]
    f = np.array([1.0, 2.0, 3.0])
    h = np.ones(3, complex)
    for coh in ([0.5, 1.01, 0.5], [0.5, -0.01, 0.5], [0.5, np.nan, 0.5]):
        with pytest.raises(StickslipError, match=r"coherence must lie in \[0, 1\]"):
            FrequencyResponseData(f, h, np.array(coh))
    with pytest.raises(StickslipError, match="increase strictly"):
        FrequencyResponseData(np.array([1.0, 3.0, 2.0]), h)
    with pytest.raises(StickslipError, match="increase strictly"):
        FrequencyResponseData(np.array([1.0, 2.0, 2.0]), h)
    with pytest.raises(StickslipError, match="positive"):
        FrequencyResponseData(np.array([0.0, 2.0, 3.0]), h)
    with pytest.raises(StickslipError, match="finite"):
        FrequencyResponseData(f, np.array([1, np.inf, 1], complex))
    with pytest.raises(StickslipError, match="same length"):
        FrequencyResponseData(f, h[:2])
    assert FrequencyResponseData(f, h, np.array([0.0, 0.5, 1.0])).unit == "um/V"


# ---------------------------------------------------------------------------- CSV layouts
@pytest.mark.parametrize(
    ("layout", "phase_unit", "header"),
    [
        ("magnitude_db", "deg", "frequency_hz,magnitude_db,phase_deg,coherence"),
        ("magnitude", "deg", "frequency_hz,magnitude,phase_deg,coherence"),
        ("magnitude", "rad", "frequency_hz,magnitude,phase_rad,coherence"),
        ("magnitude_db", "rad", "frequency_hz,magnitude_db,phase_rad,coherence"),
        ("real_imag", "deg", "frequency_hz,real,imag,coherence"),
    ],
)
def test_round_trip_each_layout(tmp_path, layout, phase_unit, header):
    d = sample_data()
    path = tmp_path / "frf.csv"
    write_frequency_response(d, path, layout=layout, phase_unit=phase_unit)
    assert header in path.read_text().splitlines()
    back = read_frequency_response(path, input_unit="V", output_unit="um")
    np.testing.assert_array_equal(back.frequency_hz, d.frequency_hz)
    rel = np.abs(back.response - d.response) / np.abs(d.response)
    assert rel.max() < 1e-13
    assert back.coherence is not None and d.coherence is not None
    np.testing.assert_array_equal(back.coherence, d.coherence)
    assert back.source == str(path)


def test_default_write_layout_and_no_coherence(tmp_path):
    d = sample_data(coherence=False)
    path = tmp_path / "frf.csv"
    write_frequency_response(d, path)
    lines = path.read_text().splitlines()
    assert lines[0].startswith("#") and lines[1] == "frequency_hz,magnitude_db,phase_deg"
    # the written phase is unwrapped: it runs down to about -360 deg without jumps
    ph = np.array([float(r.split(",")[2]) for r in lines[2:]])
    assert ph.min() < -360 and np.max(np.abs(np.diff(ph))) < 180
    back = read_frequency_response(path)
    assert back.coherence is None
    assert np.max(np.abs(back.response / d.response - 1)) < 1e-13
    with pytest.raises(StickslipError, match="already exists"):
        write_frequency_response(d, path)
    write_frequency_response(d, path, force=True, layout="real_imag")
    assert path.read_text().splitlines()[1] == "frequency_hz,real,imag"


def test_wrapped_and_unwrapped_phase_give_the_same_response(tmp_path):
    d = sample_data(coherence=False)
    mag_db = 20 * np.log10(np.abs(d.response))
    wrapped = np.degrees(np.angle(d.response))
    unwrapped = np.degrees(np.unwrap(np.angle(d.response)))
    assert np.abs(wrapped - unwrapped).max() > 300  # they really differ
    out = []
    for name, ph in (("w", wrapped), ("u", unwrapped + 720.0)):  # +720: another unwrapping
        p = tmp_path / f"{name}.csv"
        cols = (d.frequency_hz.tolist(), mag_db.tolist(), ph.tolist())
        rows = [f"{f!r},{m!r},{q!r}" for f, m, q in zip(*cols, strict=True)]
        p.write_text("frequency_hz,magnitude_db,phase_deg\n" + "\n".join(rows) + "\n")
        out.append(read_frequency_response(p).response)
    assert np.max(np.abs(out[0] - out[1]) / np.abs(out[0])) < 1e-12
    assert np.max(np.abs(out[0] - d.response) / np.abs(d.response)) < 1e-12


def test_radians_and_a_plain_phase_column(tmp_path):
    p = tmp_path / "r.csv"
    p.write_text("frequency_hz,magnitude,phase\n10,2.0,1.5707963267948966\n20,1.0,-3.14159\n")
    with pytest.raises(StickslipError, match="pass phase_unit='deg' or 'rad'"):
        read_frequency_response(p)
    d = read_frequency_response(p, phase_unit="rad")
    np.testing.assert_allclose(d.response, [2j, np.exp(-3.14159j)], atol=1e-15)
    deg = read_frequency_response(p, phase_unit="deg")
    np.testing.assert_allclose(deg.response[0], 2 * np.exp(1j * np.radians(1.5707963267948966)))
    q = tmp_path / "q.csv"
    q.write_text("frequency_hz,magnitude,phase_rad\n10,2.0,1.5707963267948966\n")
    assert read_frequency_response(q).response[0] == pytest.approx(2j, abs=1e-15)
    with pytest.raises(StickslipError, match="phase_unit='deg'"):
        read_frequency_response(q, phase_unit="deg")


def test_column_map_analyzer_export(tmp_path):
    d = sample_data(20)
    p = tmp_path / "analyzer.csv"
    lines = ["# exported by an analyzer", "# 20 points", "Freq (Hz);Mag (dB);Phase (deg);Coh"]
    mag_db = (20 * np.log10(np.abs(d.response))).tolist()
    ph = np.degrees(np.angle(d.response)).tolist()
    coh = d.coherence.tolist()  # type: ignore[union-attr]
    for f, m, q, c in zip(d.frequency_hz.tolist(), mag_db, ph, coh, strict=True):
        lines.append(f"{f!r};{m!r};{q!r};{c!r}")
    p.write_text("\n".join(lines) + "\n")
    columns = {
        "frequency_hz": "Freq (Hz)",
        "magnitude_db": "Mag (dB)",
        "phase_deg": "Phase (deg)",
        "coherence": "Coh",
    }
    back = read_frequency_response(p, columns=columns)
    assert np.max(np.abs(back.response / d.response - 1)) < 1e-12
    np.testing.assert_allclose(back.coherence, d.coherence)  # type: ignore[arg-type]
    # the same from the CLI's text form
    cli = parse_column_map("frequency_hz=Freq (Hz), magnitude_db=Mag (dB),phase_deg=Phase (deg)")
    assert cli == {k: v for k, v in columns.items() if k != "coherence"}
    assert read_frequency_response(p, columns=cli).coherence is None
    with pytest.raises(StickslipError, match=r"no column 'Freq' .*the header has 'Freq \(Hz\)'"):
        read_frequency_response(p, columns={**columns, "frequency_hz": "Freq"})


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "empty column map"),
        ("frequency_hz", "is not NAME=HEADER"),
        ("frequency_hz=Freq,=Mag", "is not NAME=HEADER"),
        ("frequency_hz=", "is not NAME=HEADER"),
        ("freq=Freq", "'freq', which is not a known column; use one of frequency_hz"),
        ("frequency_hz=A,frequency_hz=B", "gives 'frequency_hz' twice"),
    ],
)
def test_parse_column_map_errors(text, match):
    with pytest.raises(StickslipError, match=match):
        parse_column_map(text)


def test_missing_columns_name_what_was_found_and_what_is_accepted(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("frequency_hz,gain,angle\n1,2,3\n")
    with pytest.raises(StickslipError) as info:
        read_frequency_response(p)
    msg = str(info.value)
    assert "'frequency_hz', 'gain', 'angle'" in msg
    assert "frequency_hz,magnitude_db,phase_deg" in msg and "frequency_hz,real,imag" in msg
    assert "--columns" in msg and "\n" not in msg
    p.write_text("f,magnitude_db,phase_deg\n1,2,3\n")
    with pytest.raises(StickslipError, match="none is frequency_hz"):
        read_frequency_response(p)
    p.write_text("frequency_hz,real\n1,2\n")  # half a layout
    with pytest.raises(StickslipError, match="no complete layout"):
        read_frequency_response(p)


GOOD = "frequency_hz,magnitude_db,phase_deg,coherence\n# a comment\n10,0,-10,0.9\n20,1,-20,0.95\n"


@pytest.mark.parametrize(
    ("row", "match"),
    [
        ("30,abc,-30,0.9", "magnitude_db = 'abc' is not a number"),
        ("30,nan,-30,0.9", "magnitude_db = 'nan' is not a finite number"),
        ("30,1,inf,0.9", "phase_deg = 'inf' is not a finite number"),
        ("NaN,1,-30,0.9", "frequency_hz = 'NaN' is not a finite"),
        ("-30,1,-30,0.9", "frequency_hz = -30 must be positive"),
        ("0,1,-30,0.9", "frequency_hz = 0 must be positive"),
        ("20,1,-30,0.9", "frequency 20 Hz repeats"),
        ("15,1,-30,0.9", "frequency 15 Hz is below the previous 20 Hz; sort"),
        ("30,1,-30,1.2", r"coherence = 1.2 must lie in \[0, 1\]"),
        ("30,1,-30,-0.1", r"coherence = -0.1 must lie in \[0, 1\]"),
        ("30,1,-30,", "coherence = '' is not a number"),
        ("30,1", "the row has 2 fields, no phase_deg"),
        ("30,1e400,-30,0.9", "magnitude_db = '1e400' is not a finite number"),
        ("30,1e300,-30,0.9", "magnitude_db = 1e\\+300 is out of range"),
    ],
)
def test_bad_rows_are_refused_with_their_line_number(tmp_path, row, match):
    p = tmp_path / "bad.csv"
    p.write_text(GOOD + "\n# blank line above and a comment\n" + row + "\n40,1,-40,0.9\n")
    with pytest.raises(StickslipError, match=match) as info:
        read_frequency_response(p)
    assert f"{p}, line 7:" in str(info.value)  # header 1, comment 2, rows 3-4, blank, comment
    assert "\n" not in str(info.value)


def test_negative_linear_magnitude_is_refused(tmp_path):
    p = tmp_path / "neg.csv"
    p.write_text("frequency_hz,magnitude,phase_deg\n10,1,0\n20,-1,0\n")
    with pytest.raises(StickslipError, match="line 3: magnitude = -1 is negative"):
        read_frequency_response(p)


def test_empty_and_missing_files(tmp_path):
    with pytest.raises(StickslipError, match="not found"):
        read_frequency_response(tmp_path / "nope.csv")
    p = tmp_path / "e.csv"
    p.write_text("# only a comment\n")
    with pytest.raises(StickslipError, match="is empty"):
        read_frequency_response(p)
    p.write_text("frequency_hz,real,imag\n")
    with pytest.raises(StickslipError, match="no data rows"):
        read_frequency_response(p)


def test_csv_text_refuses_a_zero_response_in_db():
    d = FrequencyResponseData(np.array([1.0, 2.0]), np.array([1.0, 0.0], complex))
    with pytest.raises(StickslipError, match="layout='real_imag'"):
        frequency_response_csv(d)
    assert "2.0,0.0,0.0" in frequency_response_csv(d, layout="real_imag")


# ---------------------------------------------------------------------------- time records
def test_time_records_round_trip_and_sampling(tmp_path):
    p = tmp_path / "rec.csv"
    t = np.arange(1000) / FS
    u = np.sin(2 * np.pi * 100 * t)
    rows = [f"{a:.12g},{b:.12g},{2 * b:.12g}" for a, b in zip(t, u, strict=True)]
    p.write_text("# DAQ record\ntime_s,input,output\n" + "\n".join(rows) + "\n")
    rec = read_time_records(p)
    assert rec.sample_rate_hz == pytest.approx(FS, rel=1e-9)
    np.testing.assert_allclose(rec.input, u, atol=1e-11)
    np.testing.assert_allclose(rec.output, 2 * u, atol=1e-11)
    assert len(rec) == 1000
    # a missing sample (row 500 dropped): line of the sample after the gap
    p.write_text("time_s,input,output\n" + "\n".join(rows[:500] + rows[501:]) + "\n")
    with pytest.raises(StickslipError, match=r"line 502: time step .* must be uniform"):
        read_time_records(p)
    bad = [*rows[:10], "0.0005,x,1", *rows[11:]]
    p.write_text("time_s,input,output\n" + "\n".join(bad) + "\n")
    with pytest.raises(StickslipError, match="line 12: input = 'x' is not a number"):
        read_time_records(p)
    back = [*rows[:10], rows[8], *rows[11:]]
    p.write_text("time_s,input,output\n" + "\n".join(back) + "\n")
    with pytest.raises(StickslipError, match=r"line 12: time_s = .* does not increase"):
        read_time_records(p)
    p.write_text("time_s,u,y\n0,1,2\n")
    with pytest.raises(StickslipError, match="found columns 'time_s', 'u', 'y', none is input"):
        read_time_records(p)
    p.write_text("time_s,u,y\n0,1,2\n1,2,3\n")
    rec = read_time_records(p, columns={"input": "u", "output": "y"})
    assert rec.sample_rate_hz == 1.0


# ---------------------------------------------------------------------------- H1 estimates
def _h1_bound(coherence: np.ndarray, n_avg: int) -> np.ndarray:
    """Normalized random error of |H1| (Bendat & Piersol): sqrt((1 - g2) / (2 n g2))."""
    return np.sqrt((1 - coherence) / (2 * n_avg * coherence))


def _experiment(system, kind: str, rng: np.random.Generator, noise: float):
    """Drive the ZOH-exact system with an excitation; estimate H1; return (est, truth, n_avg)."""
    b, a = discretize(system)
    band = (20.0, 3000.0)
    if kind == "noise":  # Welch, Hann window, 50 % overlap
        exc = band_limited_noise(*band, 2**18 / FS, FS, seed=3)
        seg = 4096
    elif kind == "chirp":  # a periodic chirp, one rectangular segment per sweep
        one = chirp(*band, 4096 / FS, FS)
        exc = one
        seg = 4096
    else:  # a multisine, one rectangular segment per period
        exc = multisine(*band, 4096 / FS, FS, periods=21)
        seg = 4096
    u = exc.u - exc.settings["offset"]
    if kind == "chirp":
        u = np.tile(u, 21)
    y = scipy.signal.lfilter(b, a, u)
    y = y + noise * np.std(y) * rng.standard_normal(y.size)
    if kind == "noise":
        est = estimate_frequency_response(u, y, FS, nperseg=seg, band_hz=band)
        n_avg = welch_segments(u.size, seg, seg // 2)
    else:  # drop the first period: the transient
        est = estimate_frequency_response(
            u[seg:], y[seg:], FS, nperseg=seg, window="boxcar", overlap=0.0, band_hz=band
        )
        n_avg = 20
    _, truth = scipy.signal.freqz(b, a, worN=est.frequency_hz, fs=FS)
    assert f"{n_avg} segments of {seg} samples" in est.source
    return est, truth, n_avg


@pytest.mark.parametrize("system", [second_order, fourth_order], ids=["2nd", "4th"])
@pytest.mark.parametrize("kind", ["noise", "chirp", "multisine"])
def test_h1_matches_the_known_system_within_the_coherence_bound(system, kind, rng):
    est, truth, n_avg = _experiment(system(), kind, rng, noise=0.05)
    assert est.frequency_hz[0] >= 20 and est.frequency_hz[-1] <= 3000
    assert len(est) == 610  # 4096-point bins of 4.88 Hz in 20..3000 Hz
    g2 = est.coherence
    assert g2 is not None
    rel = np.abs(est.response - truth) / np.abs(truth)
    eps = _h1_bound(g2, n_avg)
    high = g2 > 0.8
    assert high.sum() > 250  # the test says something: most bins have a usable coherence
    # The complex error has a magnitude and a phase part, each of standard deviation ~eps: its
    # size is Rayleigh-distributed (P(> 3 eps) = 1.1 %, P(> 5 eps) = 4e-6). With a Hann window
    # the resolution bias at the 450 Hz resonance adds ~(df / 2 zeta f)^2 / 3 = 0.6 %.
    bias = 0.01 if kind == "noise" else 0.0
    ratio = (rel[high] - bias) / eps[high]
    assert np.all(ratio < 5), float(ratio.max())
    assert np.mean(ratio < 3) > 0.95
    # and the error is really of the predicted size (not much smaller: the bound is not loose)
    assert 0.5 < np.median(rel[high] / eps[high]) < 2.0
    # where the output noise dominates, the estimate degrades and the coherence says so
    assert np.median(rel[~high]) > np.median(rel[high])


def test_coherence_drops_where_noise_is_added(rng):
    b, a = discretize(second_order())
    exc = band_limited_noise(20.0, 3000.0, 2**17 / FS, FS, seed=5)
    u = exc.u - exc.settings["offset"]
    y_clean = scipy.signal.lfilter(b, a, u)
    y = y_clean + 1e-3 * np.std(y_clean) * rng.standard_normal(y_clean.size)
    disturbance = band_limited_noise(1000.0, 1200.0, 2**17 / FS, FS, seed=9).u
    disturbance = (
        0.05 * (disturbance - np.mean(disturbance)) * np.std(y_clean) / np.std(disturbance)
    )
    kw = {"nperseg": 4096, "band_hz": (50.0, 2500.0)}
    est0 = estimate_frequency_response(u, y, FS, **kw)
    est1 = estimate_frequency_response(u, y + disturbance, FS, **kw)
    f = est1.frequency_hz
    g0, g1 = est0.coherence, est1.coherence
    assert g0 is not None and g1 is not None
    noisy = (f > 1030) & (f < 1170)
    resonance = (f > 350) & (f < 550)
    quiet = ~noisy & ~resonance & (f > 100) & ((f < 800) | (f > 1500))
    assert np.min(g0[noisy]) > 0.99  # without the disturbance: measured 0.9999
    assert np.max(g1[noisy]) < 0.5  # with it: measured 0.15..0.44
    assert np.min(g1[quiet]) > 0.99  # elsewhere unchanged: measured min 0.9986
    # the resolution bias of 4.9 Hz bins on a 36 Hz wide resonance dips the coherence a bit
    assert 0.95 < np.min(g0[resonance]) < 0.99  # measured 0.976 with 0.1 % output noise
    _, truth = scipy.signal.freqz(b, a, worN=f, fs=FS)
    rel = np.abs(est1.response - truth) / np.abs(truth)
    assert np.median(rel[noisy]) > 50 * np.median(rel[quiet])  # measured 0.22 vs 0.0015


def test_default_segments_and_excited_bins_only():
    exc = multisine(100.0, 1000.0, 0.05, FS, spacing="log", n_lines=10, periods=4)
    u = exc.u - exc.settings["offset"]
    n = exc.settings["period_samples"]
    est = estimate_frequency_response(u, 2 * u, FS, nperseg=n, window="boxcar", overlap=0)
    # only the multisine's lines survive (S_uu of the others is ~1e-30 of the peak)
    np.testing.assert_allclose(est.frequency_hz, exc.settings["lines_hz"], rtol=1e-12)
    np.testing.assert_allclose(est.response, 2.0, rtol=1e-10)
    np.testing.assert_allclose(est.coherence, 1.0, rtol=1e-10)  # type: ignore[arg-type]
    noise = band_limited_noise(0, 5000.0, 1.0, FS, seed=1).u
    d = estimate_frequency_response(noise, noise, FS)
    assert "8 segments of 4096 samples" in d.source  # 2**floor(log2(20000 / 4)) = 4096


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"u": np.ones(100), "y": np.ones(99)}, "same length"),
        ({"y": np.r_[np.ones(99), np.nan]}, "finite"),
        ({"nperseg": 4}, "nperseg = 4 must lie in 8..100"),
        ({"nperseg": 200}, "nperseg = 200 must lie in 8..100"),
        ({"overlap": 1.0}, r"overlap must be a fraction in \[0, 1\)"),
        ({"sample_rate_hz": 0.0}, "sample_rate_hz must be positive"),
        ({"band_hz": (500.0, 100.0)}, "band_hz must be"),
        ({"band_hz": (9000.0, 9500.0)}, "no excited frequency bin in the band"),
        ({"u": np.ones(10), "y": np.ones(10)}, "too short"),
    ],
)
def test_estimate_bad_input(kwargs, match, rng):
    args = {
        "u": rng.standard_normal(100),
        "y": rng.standard_normal(100),
        "sample_rate_hz": FS,
        **kwargs,
    }
    with pytest.raises(StickslipError, match=match):
        estimate_frequency_response(
            args.pop("u"), args.pop("y"), args.pop("sample_rate_hz"), **args
        )


# ---------------------------------------------------------------------------- analyzer exports
def _export_lines(d: FrequencyResponseData, sep: str, decimal: str) -> list[str]:
    mag_db = 20 * np.log10(np.abs(d.response))
    ph = np.degrees(np.angle(d.response))
    out = []
    for f, m, q in zip(d.frequency_hz.tolist(), mag_db.tolist(), ph.tolist(), strict=True):
        out.append(sep.join(f"{v:.12e}".replace(".", decimal) for v in (f, m, q)))
    return out


@pytest.mark.parametrize(
    ("sep", "decimal"),
    [(";", ","), (";", "."), ("\t", ","), (",", ".")],
    ids=["semi-comma", "semi", "tab-comma", "comma"],
)
def test_analyzer_export_with_preamble_separator_and_decimal_comma(tmp_path, sep, decimal):
    d = sample_data(30, coherence=False)
    preamble = ["Agilent 35670A", f"Date{sep}2026-01-01", "Trace A: FREQ RESP", ""]
    header = sep.join(["Frequency_Hz", "Magnitude_dB", "Phase_deg"])
    p = tmp_path / "export.csv"
    p.write_text("\n".join([*preamble, header, *_export_lines(d, sep, decimal)]) + "\n")
    back = read_frequency_response(p)  # the header names the columns: the preamble is skipped
    assert np.max(np.abs(back.response / d.response - 1)) < 1e-9
    np.testing.assert_allclose(back.frequency_hz, d.frequency_hz, rtol=1e-11)
    # unknown header names: mapped by columns=, the preamble still found by itself
    odd = sep.join(["Freq (Hz)", "Mag (dB)", "Phase (deg)"])
    p.write_text("\n".join([*preamble, odd, *_export_lines(d, sep, decimal)]) + "\n")
    cols = {"frequency_hz": "Freq (Hz)", "magnitude_db": "Mag (dB)", "phase_deg": "Phase (deg)"}
    back = read_frequency_response(p, columns=cols)
    assert np.max(np.abs(back.response / d.response - 1)) < 1e-9
    # or the header is just the line after the preamble
    name = {";": ";", "\t": "tab", ",": ","}[sep]
    back = read_frequency_response(p, columns=cols, skip_rows=4, delimiter=name)
    assert np.max(np.abs(back.response / d.response - 1)) < 1e-9


def test_preamble_without_known_names_and_bad_delimiter(tmp_path):
    d = sample_data(10, coherence=False)
    p = tmp_path / "export.csv"
    lines = ["Title", "Points: 10", "a;b;c", *_export_lines(d, ";", ",")]
    p.write_text("\n".join(lines) + "\n")
    rec = read_frequency_response(
        p, columns={"frequency_hz": "a", "magnitude_db": "b", "phase_deg": "c"}
    )
    assert np.max(np.abs(rec.response / d.response - 1)) < 1e-9
    with pytest.raises(StickslipError, match=r"unknown delimiter '\|'"):
        read_frequency_response(p, delimiter="|")
    with pytest.raises(StickslipError, match="skip_rows must be a whole number"):
        read_frequency_response(p, skip_rows=-1)
    # a bad row after a preamble still names its own line
    bad = [*lines[:5], "12,5;abc;3", *lines[6:]]
    p.write_text("\n".join(bad) + "\n")
    with pytest.raises(StickslipError, match="line 6: magnitude_db = 'abc' is not a number"):
        read_frequency_response(
            p, columns={"frequency_hz": "a", "magnitude_db": "b", "phase_deg": "c"}
        )


def test_time_records_with_semicolons_and_decimal_commas(tmp_path):
    p = tmp_path / "rec.csv"
    t = np.arange(200) / FS
    u = np.sin(2 * np.pi * 100 * t)
    rows = [f"{a:.12g};{b:.12g};{2 * b:.12g}".replace(".", ",") for a, b in zip(t, u, strict=True)]
    p.write_text("DAQ export\ntime_s;input;output\n" + "\n".join(rows) + "\n")
    rec = read_time_records(p)
    assert rec.sample_rate_hz == pytest.approx(FS, rel=1e-9)
    np.testing.assert_allclose(rec.output, 2 * u, atol=1e-11)


def test_relative_noise_column_round_trip(tmp_path):
    d = sample_data(20)
    noisy = FrequencyResponseData(
        d.frequency_hz, d.response, d.coherence, source="x", relative_noise=np.linspace(0, 1, 20)
    )
    p = tmp_path / "n.csv"
    write_frequency_response(noisy, p)
    assert "relative_noise" in p.read_text().splitlines()[1]
    back = read_frequency_response(p)
    np.testing.assert_allclose(back.relative_noise, noisy.relative_noise)  # type: ignore[arg-type]
    with pytest.raises(StickslipError, match="relative_noise"):
        FrequencyResponseData(d.frequency_hz, d.response, relative_noise=-np.ones(20))


# ---------------------------------------------------------------------------- periodic estimate
def test_periodic_estimate_averages_whole_periods_and_measures_its_noise(rng):
    """A multisine through the ZOH-exact 4th-order system with output noise: the average over
    whole periods matches the exact response, and the period-to-period spread predicts the
    error actually made (its median within 25 %)."""
    b, a = discretize(fourth_order())
    exc = multisine(20.0, 3000.0, 0.05, FS, periods=12)
    u = exc.u - exc.settings["offset"]
    y = scipy.signal.lfilter(b, a, u)
    y = y + 0.02 * np.std(y) * rng.standard_normal(y.size)
    est = estimate_periodic_response(
        u, y, FS, period_samples=exc.settings["period_samples"], lines_hz=exc.settings["lines_hz"]
    )
    np.testing.assert_allclose(est.frequency_hz, exc.settings["lines_hz"], rtol=1e-12)
    _, truth = scipy.signal.freqz(b, a, worN=est.frequency_hz, fs=FS)
    rel = np.abs(est.response / truth - 1)
    assert est.relative_noise is not None and est.coherence is not None
    assert "periods of 1000 samples averaged" in est.source
    # |complex error| / sigma is Rayleigh with median sqrt(ln 4) / sqrt(2) = 0.83
    ratio = np.median(rel / est.relative_noise)
    assert 0.83 * 0.75 < ratio < 0.83 * 1.25, ratio
    assert np.max(rel) < 6 * np.max(est.relative_noise)
    band = estimate_periodic_response(
        u, y, FS, period_samples=1000, lines_hz=exc.settings["lines_hz"], band_hz=(100, 500)
    )
    assert band.frequency_hz[0] == 100.0 and band.frequency_hz[-1] == 500.0


def test_periodic_estimate_drops_the_transient_until_it_has_decayed():
    """Noise-free, a lightly damped system (time constant 80 ms) and 20 ms periods: the first
    periods still ring. The estimator drops them until the next one agrees with the later
    ones; dropping only one leaves a clear error."""
    w, zeta = 2 * np.pi * 200.0, 0.01  # decays by exp(-w zeta t): 1/e in 80 ms
    b, a = discretize((np.array([w * w]), np.array([1.0, 2 * zeta * w, w * w])))
    exc = multisine(50.0, 2000.0, 0.02, FS, periods=40)
    u = exc.u - exc.settings["offset"]
    y = scipy.signal.lfilter(b, a, u)
    lines = exc.settings["lines_hz"]
    auto = estimate_periodic_response(u, y, FS, period_samples=400, lines_hz=lines)
    one = estimate_periodic_response(
        u, y, FS, period_samples=400, lines_hz=lines, transient_periods=1
    )
    _, truth = scipy.signal.freqz(b, a, worN=auto.frequency_hz, fs=FS)
    err_auto = np.max(np.abs(auto.response / truth - 1))
    err_one = np.max(np.abs(one.response / truth - 1))
    dropped = int(auto.source.split("(")[1].split()[0])
    assert dropped > 5, auto.source
    assert err_auto < 0.02 < err_one, (err_auto, err_one)
    with pytest.raises(StickslipError, match="must leave at least one"):
        estimate_periodic_response(u, y, FS, period_samples=400, transient_periods=40)
    with pytest.raises(StickslipError, match="less than one period"):
        estimate_periodic_response(u[:300], y[:300], FS, period_samples=400)


def test_welch_segment_sized_from_the_band_edge():
    assert welch_segment_for_band(10.0, 20_000.0, 200_000) == 8192  # 2.44 Hz <= 10 / 4
    assert welch_segment_for_band(100.0, 20_000.0, 200_000) == 1024  # 19.5 Hz <= 25
    assert welch_segment_for_band(10.0, 20_000.0, 10_000) == 4096  # capped: 3 segments
    assert welch_segment_for_band(0.0, 20_000.0, 20_000) == 4096  # the default for a low pass


def test_headers_that_state_their_unit_need_no_column_map(tmp_path):
    d = sample_data(20, coherence=False)
    p = tmp_path / "export.csv"
    header = "Freq (Hz);Mag (dB);Phase (deg)"
    p.write_text("\n".join(["Analyzer", header, *_export_lines(d, ";", ",")]) + "\n")
    back = read_frequency_response(p)
    assert np.max(np.abs(back.response / d.response - 1)) < 1e-9
    # an ambiguous name (no unit) is not guessed
    p.write_text("\n".join(["Freq;Mag;Phase", *_export_lines(d, ";", ",")]) + "\n")
    with pytest.raises(StickslipError, match="none is frequency_hz"):
        read_frequency_response(p)
