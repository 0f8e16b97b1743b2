"""Driving waveforms: exact Fourier series, smoothing, derivatives, finite moves, refusals."""

import numpy as np
import pytest

import stickslip as ss
from stickslip._waveform.waveform import cycle_transform, cycle_values

FS = 100_000.0


def test_sawtooth_coefficients_closed_form():
    # ideal sawtooth y = tau on [0, 1): c_0 = 1/2, c_k = j / (2 pi k)
    k = np.arange(1, 400)
    c = cycle_transform(ss.Sawtooth(1.0), k.astype(float))
    np.testing.assert_allclose(c, 1j / (2 * np.pi * k), rtol=1e-12, atol=1e-15)
    assert cycle_transform(ss.Sawtooth(1.0), np.array([0.0]))[0] == pytest.approx(0.5)


@pytest.mark.parametrize(
    "wf",
    [
        ss.Sawtooth(0.8),
        ss.Parabolic(0.7),
        ss.Cycloidal(0.8),
        ss.Hybrid(0.8, 0.3),
        ss.Cycloidal(0.5),
    ],
)
def test_coefficients_match_quadrature(wf):
    # independent reference: high-resolution trapezoid of the (continuous) cycle
    n = 2**18
    tau = np.arange(n) / n
    ref = np.fft.rfft(cycle_values(wf, tau))[:60] / n
    np.testing.assert_allclose(cycle_transform(wf, np.arange(60.0)), ref, atol=2e-9)


def test_shapes_start_at_zero_peak_at_one():
    tau = np.linspace(0, 0.999, 1000)
    for wf in [ss.Sawtooth(0.8), ss.Parabolic(0.8), ss.Cycloidal(0.8), ss.Hybrid(0.8)]:
        v = cycle_values(wf, tau)
        assert v[0] == pytest.approx(0.0, abs=1e-12)
        assert v.max() == pytest.approx(1.0, abs=2e-3)


def test_derivatives_are_exact_for_a_single_harmonic():
    # a cycle whose smoothed series we can write down: the Gaussian-smoothed sawtooth at
    # low order compared with the analytic series evaluated directly
    tr = ss.periodic_trajectory(
        ss.Sawtooth(0.8), frequency_hz=200, amplitude=10, sample_rate_hz=FS, cycles=1, derivatives=3
    )
    c = tr.spectrum.coefficients
    w = 2 * np.pi * tr.spectrum.frequencies_hz
    t = tr.t_s[::37]
    for m in range(4):
        direct = np.real(c[0] * (m == 0)) + 2 * np.real(
            np.exp(1j * np.outer(t, w[1:])) @ (c[1:] * (1j * w[1:]) ** m)
        )
        np.testing.assert_allclose(
            tr.derivative(m)[::37], direct, rtol=1e-9, atol=1e-9 * np.max(np.abs(direct))
        )


def test_derivative_consistent_with_integral():
    tr = ss.periodic_trajectory(
        ss.Cycloidal(0.8), frequency_hz=120, amplitude=30, sample_rate_hz=FS, cycles=2
    )
    # Simpson-like check: the integral of y' reproduces y (to integration-rule accuracy)
    from scipy.integrate import cumulative_simpson

    y = tr.y[0] + cumulative_simpson(tr.derivative(1), x=tr.t_s, initial=0)
    assert np.max(np.abs(y - tr.y)) < 1e-6 * tr.range()


def test_zero_phase_smoothing_does_not_delay():
    # a symmetric triangle stays symmetric about its peak after zero-phase smoothing
    tr = ss.periodic_trajectory(
        ss.Sawtooth(0.5), frequency_hz=100, amplitude=1, sample_rate_hz=FS, cycles=1
    )
    n = tr.n_samples
    assert int(np.argmax(tr.y)) == n // 2
    np.testing.assert_allclose(tr.y[1 : n // 2], tr.y[n - 1 : n // 2 : -1], atol=1e-12)


def test_smoothing_magnitude():
    for kind in ["butterworth", "bessel", "gaussian"]:
        sm = ss.Smoothing(500.0, kind, 4)
        assert sm.magnitude(0.0) == pytest.approx(1.0)
        assert sm.magnitude(500.0) == pytest.approx(1 / np.sqrt(2), rel=1e-6)


def test_direction_backward_is_mirror():
    kw = dict(frequency_hz=80, amplitude=20, sample_rate_hz=FS, cycles=2)
    fw = ss.periodic_trajectory(ss.Sawtooth(0.8), **kw)
    bw = ss.periodic_trajectory(ss.Sawtooth(0.8), direction="backward", **kw)
    np.testing.assert_allclose(bw.derivatives, -fw.derivatives)


def test_finite_move_starts_and_ends_at_rest():
    mv = ss.finite_move(
        ss.Sawtooth(0.8), frequency_hz=200, amplitude=50, sample_rate_hz=FS, cycles=20
    )
    for m in range(3):
        d = mv.derivative(m)
        assert abs(d[0]) < 1e-9 * np.max(np.abs(d)) and abs(d[-1]) < 1e-9 * np.max(np.abs(d))
    # in the middle, far (> the smoothing tail) from both ends, it is the periodic trajectory
    per = ss.periodic_trajectory(
        ss.Sawtooth(0.8), frequency_hz=200, amplitude=50, sample_rate_hz=FS, cycles=1
    )
    start = round(mv.settings["pre_roll_s"] * FS) + 10 * 500
    np.testing.assert_allclose(mv.y[start : start + 500], per.y, atol=1e-6)


def test_user_samples(tmp_path):
    p = tmp_path / "cycle.csv"
    vals = np.r_[np.linspace(0, 1, 80, endpoint=False), np.linspace(1, 0, 20, endpoint=False)]
    p.write_text("position\n" + "\n".join(f"{v:.12g}" for v in 3 * vals + 7))
    wf = ss.Samples.from_csv(p)
    tr_user = ss.periodic_trajectory(
        wf, frequency_hz=100, amplitude=10, sample_rate_hz=FS, cycles=1
    )
    tr_saw = ss.periodic_trajectory(
        ss.Sawtooth(0.8), frequency_hz=100, amplitude=10, sample_rate_hz=FS, cycles=1
    )
    # piecewise-linear samples of a sawtooth are that sawtooth
    np.testing.assert_allclose(tr_user.y, tr_saw.y, atol=1e-9)
    bad = tmp_path / "bad.csv"
    bad.write_text("position\n1\n2\nx\n4\n")
    with pytest.raises(ss.WaveformError, match="line 4"):
        ss.Samples.from_csv(bad)


def test_sample_rate_too_low_says_what_is_needed():
    with pytest.raises(ss.WaveformError, match=r"at least \d+ Hz"):
        ss.periodic_trajectory(
            ss.Sawtooth(0.8), frequency_hz=200, amplitude=50, sample_rate_hz=1000
        )
    need = ss.required_sample_rate_hz(ss.Sawtooth(0.8), 200, ss.Smoothing())
    assert need > 2 * 500
    ss.periodic_trajectory(
        ss.Sawtooth(0.8),
        frequency_hz=200,
        amplitude=50,
        sample_rate_hz=np.ceil(need / 1000) * 1000,
        cycles=1,
    )


def _required_rate_brute_force(waveform, frequency_hz, smoothing, tolerance=1e-6):
    """The search over all 200000 harmonics at once (the rule of required_sample_rate_hz)."""
    tau = np.linspace(0.0, 1.0, 4097)
    variation = float(np.sum(np.abs(np.diff(cycle_values(waveform, tau))))) + 2.0
    k = np.arange(1, 200_001)
    bound = variation / (2 * np.pi * k) * smoothing.magnitude(k * frequency_hz)
    below = np.nonzero(bound < tolerance)[0]
    if below.size:
        k = k[: below[0] + 1]
    mag = np.abs(cycle_transform(waveform, k.astype(float))) * smoothing.magnitude(k * frequency_hz)
    above = np.nonzero(mag > tolerance)[0]
    if above.size and above[-1] == 199_999:
        return None
    f_top = (k[above[-1]] + 1) * frequency_hz if above.size else frequency_hz
    floor = 20 * frequency_hz
    if smoothing.kind != "none":
        floor = max(floor, 2.5 * smoothing.cutoff_hz)
    return float(max(2 * f_top, floor))


@pytest.mark.parametrize(
    "smoothing",
    [
        ss.Smoothing(),
        ss.Smoothing(200.0, "butterworth", 2),
        ss.Smoothing(2000.0, "bessel", 6),
        ss.Smoothing(300.0, "gaussian"),
        ss.Smoothing(kind="none"),
    ],
    ids=lambda s: f"{s.kind}{s.order}",
)
@pytest.mark.parametrize("waveform", [ss.Sawtooth(0.8), ss.Sawtooth(0.97), ss.Cycloidal()])
def test_required_sample_rate_matches_the_search_over_every_harmonic(waveform, smoothing):
    """The search in growing chunks stops at the same harmonic as one over all 200000."""
    for f in (0.5, 3.0, 30.0, 170.0, 1234.5):
        want = _required_rate_brute_force(waveform, f, smoothing)
        if want is None:
            with pytest.raises(ss.WaveformError, match="not smooth enough"):
                ss.required_sample_rate_hz(waveform, f, smoothing)
        else:
            assert ss.required_sample_rate_hz(waveform, f, smoothing) == want


def test_unbounded_derivative_refused():
    # an ideal retrace (jump) smoothed by an order-2 filter has an unbounded 3rd derivative
    with pytest.raises(ss.WaveformError, match="unbounded"):
        ss.periodic_trajectory(
            ss.Sawtooth(1.0),
            frequency_hz=100,
            amplitude=1,
            sample_rate_hz=FS,
            smoothing=ss.Smoothing(500, "butterworth", 2),
            derivatives=3,
        )
    with pytest.raises(ss.WaveformError, match="smooth"):
        ss.periodic_trajectory(
            ss.Sawtooth(1.0),
            frequency_hz=100,
            amplitude=1,
            sample_rate_hz=FS,
            smoothing=ss.Smoothing(kind="none"),
            derivatives=0,
        )


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(frequency_hz=-1.0), "frequency_hz"),
        (dict(frequency_hz=float("nan")), "frequency_hz"),
        (dict(amplitude=0.0), "amplitude"),
        (dict(cycles=0), "cycles"),
        (dict(direction="sideways"), "direction"),
    ],
)
def test_bad_parameters(kwargs, message):
    base = dict(frequency_hz=100.0, amplitude=1.0, sample_rate_hz=FS)
    base.update(kwargs)
    with pytest.raises(ss.WaveformError, match=message):
        ss.periodic_trajectory(ss.Sawtooth(0.8), **base)


@pytest.mark.parametrize("duty", [0.0, 1.5, float("nan")])
def test_bad_duty(duty):
    with pytest.raises(ss.WaveformError, match="duty"):
        ss.Sawtooth(duty)


@pytest.mark.parametrize(
    "f, cycles",
    [
        (30.0, 3),  # 3333.3 samples per period: a common grid of 3 periods (one inverse FFT)
        (123.4567, 40),  # no short common grid: chirp-z blocks
        (77.77, 20),  # a grid of 7777 periods, far longer than the record: chirp-z blocks
    ],
)
def test_non_integer_samples_per_period(f, cycles):
    # the series and its first derivative stay exact at every sample
    tr = ss.periodic_trajectory(
        ss.Sawtooth(0.8), frequency_hz=f, amplitude=1, sample_rate_hz=FS, cycles=cycles
    )
    c, w = tr.spectrum.coefficients, 2 * np.pi * tr.spectrum.frequencies_hz
    idx = np.r_[0 : tr.t_s.size : 997, tr.t_s.size - 1]
    e = np.exp(1j * np.outer(tr.t_s[idx], w[1:]))
    direct = c[0].real + 2 * np.real(e @ c[1:])
    slope = 2 * np.real(e @ (1j * w[1:] * c[1:]))
    np.testing.assert_allclose(tr.y[idx], direct, atol=1e-11)
    np.testing.assert_allclose(tr.derivatives[1][idx], slope, atol=1e-11 * np.max(np.abs(slope)))


# ---------------------------------------------------------------- sampled cycles, fast path
@pytest.mark.parametrize("n", [4, 7, 64])
def test_samples_transform_equals_the_segment_sum(n):
    from stickslip._waveform.waveform import Samples, segment_transform

    rng = np.random.default_rng(n)
    s = Samples(rng.normal(size=n))

    def by_segments(nu):
        out = np.zeros(nu.shape, dtype=complex)
        for seg in s.segments():
            out += segment_transform(seg, 2 * np.pi * nu)
        return out

    grids = [
        np.arange(0.0, 300.0),  # whole harmonics: FFT
        0.37 + 0.173 * np.arange(400),  # evenly spaced: chirp-z
        np.array([0.0, 1e-7, 3.3, 1000.5, 2.2e4]),  # anything else: direct sum
    ]
    for nu in grids:
        ref = by_segments(nu)
        np.testing.assert_allclose(s.transform(nu), ref, atol=1e-13 * np.max(np.abs(ref)))
    tau = rng.uniform(-1.0, 2.0, 200)
    from stickslip._waveform.waveform import cycle_values

    ref = np.zeros(tau.size)
    x = np.mod(tau, 1.0)
    for seg in s.segments():
        inside = (x >= seg.t0) & (x < seg.t1)
        ref[inside] = seg.value(x[inside])
    np.testing.assert_allclose(cycle_values(s, tau), ref, atol=1e-14)


def test_headerless_waveform_csv_keeps_its_first_sample(tmp_path):
    from stickslip._waveform.waveform import Samples

    (tmp_path / "h.csv").write_text("position\n0\n1\n2\n1\n")
    (tmp_path / "n.csv").write_text("0\n1\n2\n1\n")
    a, b = Samples.from_csv(tmp_path / "h.csv"), Samples.from_csv(tmp_path / "n.csv")
    np.testing.assert_array_equal(a.values, b.values)
    assert a.values.size == 4


def test_binary_waveform_csv_is_one_line(tmp_path):
    from stickslip._errors import WaveformError
    from stickslip._waveform.waveform import Samples

    (tmp_path / "b.csv").write_bytes(b"\xff\xfe\x00garbage\x89PNG")
    with pytest.raises(WaveformError, match="is not UTF-8 text"):
        Samples.from_csv(tmp_path / "b.csv")
