"""DAC codes, looped segments, file formats and the drive stream (issue 12 items 2 and 3).

Independent references: scipy's zero-order-hold discretization of the model's state space,
simulated with ``scipy.signal.dlsim`` from rest; ``numpy.load``, ``scipy.io.wavfile.read`` and
``numpy.fromfile`` to read what was written.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.io.wavfile
import scipy.signal
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import stickslip as ss
from _helpers import run
from stickslip._errors import InputLimitError, StickslipError
from stickslip._feedforward.held import HeldInverse, held_periodic_inverse
from stickslip._output.dac import DAC, quantize
from stickslip._output.segments import loop_grid, looped_drive, ramp_step
from stickslip._output.stream import DriveStream, smoothstep, smoothstep_integral
from stickslip._waveform.spectral import sample_series


def _dlsim(model, u, fs):
    s = model.state_space()
    a, b, c, d, _ = scipy.signal.cont2discrete(
        (s.a, s.b, s.c, np.array([[s.d]])), 1 / fs, method="zoh"
    )
    _, y, _ = scipy.signal.dlsim((a, b, c, d, 1 / fs), np.asarray(u, dtype=float)[:, None])
    return y[:, 0]


# ---------------------------------------------------------------------------- DAC
def test_dac_layout():
    dac = DAC()
    assert dac.volts_per_count == pytest.approx(20 / 65536)
    assert dac.code_range == (-32768, 32767)
    lo, hi = dac.input_range()
    assert lo == pytest.approx(-150.0) and hi == pytest.approx(15 * (10 - 20 / 65536))
    assert dac.dtype() == np.int16
    assert DAC(bits=24).dtype() == np.int32 and DAC(bits=8).dtype() == np.int8
    q = quantize([0.0, 15 * 20 / 65536, -150.0], dac)
    np.testing.assert_array_equal(q.codes, [0, 1, -32768])
    with pytest.raises(InputLimitError, match="outside the DAC's codes"):
        quantize([150.0], dac)  # 10 V: one count above the top code
    with pytest.raises(StickslipError):
        DAC(1.0, -1.0)
    with pytest.raises(StickslipError):
        DAC(bits=40)


@settings(max_examples=200, deadline=None)
@given(
    bits=st.integers(2, 32),
    lo=st.floats(-20, 5),
    width=st.floats(0.1, 30),
    gain=st.floats(0.5, 100),
    x=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=20),
)
def test_property_codes_within_half_a_count(bits, lo, width, gain, x):
    dac = DAC(lo, lo + width, bits, gain)
    a, b = dac.input_range()
    u = a + np.asarray(x) * (b - a)
    q = quantize(u, dac)
    assert q.codes.dtype == dac.dtype()
    assert np.all(q.codes >= dac.code_range[0]) and np.all(q.codes <= dac.code_range[1])
    half = 0.5 * dac.input_per_count
    assert np.all(np.abs(q.played - u) <= half * (1 + 1e-9) + 1e-12 * np.abs(u))


# ---------------------------------------------------------------------------- the loop
def test_loop_grid_180hz():
    g = loop_grid(180.0, 1e5)
    assert (g.samples, g.periods) == (556, 1)
    assert g.frequency_hz == pytest.approx(179.856115, rel=1e-8)
    g = loop_grid(180.0, 1e5, tolerance=1e-6)
    assert (g.samples, g.periods) == (5000, 9) and g.frequency_hz == 180.0
    with pytest.raises(StickslipError, match="frequency-tolerance"):
        loop_grid(180.0 + 1e-7, 1e5, tolerance=0.0, max_samples=10_000)


@settings(max_examples=200, deadline=None)
@given(
    f=st.floats(1.0, 2000.0),
    fs=st.sampled_from([10_000.0, 44_100.0, 48_000.0, 100_000.0, 250_000.0]),
    tol=st.floats(1e-6, 1e-2),
)
def test_property_loop_grid(f, fs, tol):
    g = loop_grid(f, fs, tolerance=tol)
    assert abs(g.frequency_hz / f - 1) <= tol + 2e-12  # the grid allows rounding
    # a whole number of samples holds a whole number of periods of what is played
    assert g.samples * g.frequency_hz / fs == pytest.approx(g.periods, rel=1e-12)
    # no loop with fewer periods fits
    for p in range(1, g.periods):
        n = round(p * fs / f)
        assert n < 2 or abs(p * fs / n - f) > tol * f


def test_ramp_step_is_flat_at_both_ends():
    x = np.array([-1.0, 0.0, 1e-3, 0.5, 1 - 1e-3, 1.0, 2.0])
    s = ramp_step(x)
    assert s[0] == s[1] == 0.0 and s[-1] == s[-2] == 1.0 and s[3] == pytest.approx(0.5)
    assert s[2] < 1e-300 or s[2] < 1e-100  # exp(-1000): every derivative vanishes at 0
    assert 1 - s[4] < 1e-100


@pytest.fixture(scope="module")
def drive(paper):
    return looped_drive(
        paper,
        ss.Sawtooth(0.8),
        ss.ExactInverse(hold="zoh"),
        frequency_hz=180.0,
        amplitude=50.0,
        sample_rate_hz=50_000.0,
        ramp_periods=10,
    )


def test_segments_tile_the_file(drive):
    s = drive.segments
    assert s["ramp_in"][0] == 0
    assert s["ramp_in"][1] == s["loop"][0] and s["loop"][1] == s["ramp_out"][0]
    assert s["ramp_out"][1] == drive.input.size == drive.desired.size
    assert s["loop"][1] - s["loop"][0] == drive.grid.samples
    peak = np.max(np.abs(drive.input))
    assert np.max(np.abs(drive.input[:20])) < 1e-9 * peak  # from rest
    assert np.max(np.abs(drive.input[-20:])) < 1e-6 * peak  # back to rest
    assert drive.join_mismatch < 1e-6 * peak


def _smoothness(u, order=4):
    return np.max(np.abs(np.diff(u, order)))


def test_loop_closes_and_ramps_continue_it(drive):
    """No jump in the input or its (discrete) derivatives: the 4th differences across the
    loop's own wrap and across both joins are no larger than inside the loop."""
    u = drive.input
    a, b = drive.segments["loop"]
    loop = u[a:b]
    inside = _smoothness(np.concatenate([loop, loop[:8]]))  # the loop, wrapped once
    for join in (u[a - 8 : a + 8], u[b - 8 : b + 8], np.concatenate([loop[-8:], loop[:8]])):
        assert _smoothness(join) <= 1.0001 * inside


def test_repeated_loop_tracks_with_an_independent_simulation(paper, drive):
    """ramp-in, the loop played three times, ramp-out, through scipy's zero-order hold from
    rest: the output follows the desired output throughout."""
    s = drive.segments
    seg = {k: drive.input[a:b] for k, (a, b) in s.items()}
    des = {k: drive.desired[a:b] for k, (a, b) in s.items()}
    u = np.concatenate([seg["ramp_in"], *[seg["loop"]] * 3, seg["ramp_out"]])
    y_d = np.concatenate([des["ramp_in"], *[des["loop"]] * 3, des["ramp_out"]])
    y = _dlsim(paper, u, 50_000.0)
    assert np.max(np.abs(y - y_d)) < 1e-6 * np.ptp(y_d)


@pytest.mark.parametrize(
    ("name", "hold"), [("dc-gain", "zoh"), ("periodic", "foh"), ("zpetc", "zoh")]
)
def test_looped_drive_for_other_methods(paper, name, hold):
    from stickslip._feedforward.registry import method_for

    d = looped_drive(
        paper,
        ss.Sawtooth(0.8),
        method_for(name, paper, {"hold": hold}),
        frequency_hz=200.0,
        amplitude=20.0,
        sample_rate_hz=20_000.0,
        ramp_periods=5,
    )
    a, b = d.segments["loop"]
    assert d.join_mismatch < 1e-6 * np.max(np.abs(d.input))
    assert d.hold == hold
    assert _smoothness(d.input[a - 8 : a + 8]) <= 1.0001 * _smoothness(
        np.concatenate([d.input[a:b], d.input[a : a + 8]])
    )


# ---------------------------------------------------------------------------- the command
ARGS = ["--waveform", "sawtooth", "--duty", "0.8", "--frequency-hz", "180", "--amplitude", "50",
        "--sample-rate-hz", "50000", "--ramp-periods", "10"]  # fmt: skip


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    folder = tmp_path_factory.mktemp("export")
    out = {}
    for fmt in ("csv", "npy", "wav", "bin"):
        path = folder / f"drive.{fmt}"
        code = ss._cli.main.main(["export", *ARGS, "-o", str(path)])  # type: ignore[attr-defined]
        assert code == 0
        out[fmt] = (path, json.loads((folder / f"drive.{fmt}.json").read_text()))
    return out


def test_formats_hold_the_same_codes(exported):
    csv_path, meta = exported["csv"]
    data = np.genfromtxt(csv_path, delimiter=",", names=True)
    assert data.dtype.names == ("time_s", "code", "input", "desired")
    codes = data["code"].astype(np.int64)
    npy = np.load(exported["npy"][0])
    assert npy.dtype == np.int16 and npy.ndim == 1
    np.testing.assert_array_equal(npy, codes)
    rate, wav = scipy.io.wavfile.read(exported["wav"][0])
    assert rate == 50_000 and wav.dtype == np.int16
    np.testing.assert_array_equal(wav, codes)
    raw = np.fromfile(exported["bin"][0], dtype="<i2")
    np.testing.assert_array_equal(raw, codes)
    assert exported["bin"][1]["dtype"] == "<i2"
    # the CSV's input is what the code plays
    np.testing.assert_allclose(
        data["input"], meta["amplifier_gain"] * codes * meta["volts_per_count"], rtol=1e-9
    )
    np.testing.assert_allclose(np.diff(data["time_s"]), 1 / 50_000, rtol=1e-6)


def test_sidecar_says_how_to_play(exported, paper):
    _, meta = exported["npy"]
    assert meta["sample_rate_hz"] == 50_000.0
    assert meta["volts_per_count"] == pytest.approx(20 / 65536)
    assert meta["amplifier_gain"] == 15.0
    assert meta["hold"] == "zoh"
    assert meta["frequency_hz_asked"] == 180.0
    g = loop_grid(180.0, 50_000.0)
    assert meta["frequency_hz_played"] == pytest.approx(g.frequency_hz)
    seg = meta["segments"]
    assert seg["ramp_in"][1] == seg["loop"][0] and seg["loop"][1] == seg["ramp_out"][0]
    assert seg["loop"][1] - seg["loop"][0] == g.samples == meta["loop_samples"]
    assert seg["ramp_out"][1] == meta["samples"]
    assert "toml" in meta["model"] and meta["settings"]["duty"] == 0.8
    r = meta["results"]
    assert r["loop_tracking_error"] < 1e-9
    assert 0 < r["loop_tracking_error_quantized"] < 0.05


def test_quantization_cost_is_an_independent_simulations(exported, paper):
    """The reported cost of the 16-bit codes: the loop's codes repeated through scipy's
    zero-order hold until steady, against the desired loop."""
    path, meta = exported["csv"]
    data = np.genfromtxt(path, delimiter=",", names=True)
    a, b = meta["segments"]["loop"]
    u = data["input"][a:b]
    reps = 1 + math.ceil(paper.settling_time_s(1e-12) * 50_000 / u.size)
    y = _dlsim(paper, np.tile(u, reps), 50_000.0)[-u.size :]
    err = np.max(np.abs(y - data["desired"][a:b]))
    assert err == pytest.approx(meta["results"]["loop_tracking_error_quantized"], rel=1e-3)


def test_wav_sample_types(tmp_path):
    p24 = tmp_path / "a.wav"
    assert ss._cli.main.main(["export", *ARGS, "--dac-bits", "24", "-o", str(p24)]) == 0  # type: ignore[attr-defined]
    _rate, w = scipy.io.wavfile.read(p24)
    assert w.dtype == np.int32 and np.all(w % 256 == 0)  # 24-bit codes left-justified
    pf = tmp_path / "b.wav"
    args = ["export", *ARGS, "--wav-sample", "float32", "-o", str(pf)]
    assert ss._cli.main.main(args) == 0  # type: ignore[attr-defined]
    _, f = scipy.io.wavfile.read(pf)
    pn = tmp_path / "b.npy"
    assert ss._cli.main.main(["export", *ARGS, "-o", str(pn)]) == 0  # type: ignore[attr-defined]
    np.testing.assert_array_equal(f, np.load(pn) / 32768.0)
    # the same drive with 8 bits more: within half a 16-bit count
    assert np.max(np.abs(w // 256 - np.load(pn).astype(np.int64) * 256)) <= 128


def test_backward_direction(tmp_path):
    f = tmp_path / "f.csv"
    b = tmp_path / "b.csv"
    assert ss._cli.main.main(["export", *ARGS, "-o", str(f)]) == 0  # type: ignore[attr-defined]
    args = ["export", *ARGS, "--direction", "backward", "-o", str(b)]
    assert ss._cli.main.main(args) == 0  # type: ignore[attr-defined]
    df = np.genfromtxt(f, delimiter=",", names=True)
    db = np.genfromtxt(b, delimiter=",", names=True)
    np.testing.assert_allclose(db["desired"], -df["desired"], atol=1e-9)
    assert np.max(np.abs(db["code"] + df["code"])) <= 1


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--amplifier-gain", "2"], "outside the DAC's codes"),
        (["--amplitude", "500"], "amplifier range"),
        (["--format", "wav"], "ends in .csv but --format is wav"),
        (["--dac-bits", "24", "--wav-sample", "int16"], "do not fit int16"),
        (["--frequency-tolerance", "-1"], "frequency-tolerance"),
    ],
)
def test_export_refusals_are_one_line(tmp_path, capsys, extra, match):
    out = tmp_path / ("d.wav" if "int16" in extra else "d.csv")
    args = [*ARGS[:6], *ARGS[8:]] if "--amplitude" in extra else ARGS  # without ours
    code, _, err = run(["export", *args, *extra, "-o", str(out)], capsys)
    assert code == 2, err
    assert err.count("\n") == 1 and match in err
    assert not out.exists() and not out.with_name(out.name + ".json").exists()


def test_export_keeps_existing_files(tmp_path, capsys):
    out = tmp_path / "d.npy"
    out.write_bytes(b"mine")
    code, _, err = run(["export", *ARGS, "-o", str(out)], capsys)
    assert code == 2 and "--force" in err and out.read_bytes() == b"mine"
    code, _, err = run(["export", *ARGS, "-o", str(tmp_path / "d.txt")], capsys)
    assert code == 2 and "cannot tell the format" in err


# ---------------------------------------------------------------------------- the stream
def test_smoothstep():
    x = np.linspace(0, 1, 11)
    s = smoothstep(x)
    assert s[0] == 0 and s[-1] == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(s + s[::-1], 1.0, atol=1e-12)  # symmetric
    # S is its integral: S(1) = 1/2, and S continues as x - 1/2
    assert smoothstep_integral(np.array([1.0]))[0] == pytest.approx(0.5, abs=1e-12)
    xs = np.linspace(0, 1, 20001)
    num = np.concatenate([[0.0], np.cumsum((smoothstep(xs[1:]) + smoothstep(xs[:-1])) / 2) / 20000])
    np.testing.assert_allclose(smoothstep_integral(xs), num, atol=1e-9)


def _play(stream, blocks, changes=()):
    us, ys = [], []
    for i in range(blocks):
        for at, kw in changes:
            if at == i:
                stream.change(**kw)
        us.append(stream.read())
        ys.append(stream.last_desired)
    return np.concatenate(us), np.concatenate(ys)


CHANGES = (
    (5, {"frequency_hz": 180.0}),
    (12, {"direction": "backward"}),
    (20, {"amplitude": 30.0, "frequency_hz": 250.0, "transition_s": 0.02}),
    (28, {"amplitude": 0.0}),
)


def test_stream_tracks_through_changes(paper):
    """From rest, a frequency change, a reversal, a joint change and a stop: scipy's
    zero-order-hold simulation of the blocks follows the planned desired output."""
    fs = 50_000.0
    stream = DriveStream(
        paper, ss.Sawtooth(0.8), frequency_hz=200.0, amplitude=50.0, sample_rate_hz=fs
    )
    u, y_d = _play(stream, 40, CHANGES)
    y = _dlsim(paper, u, fs)
    assert np.max(np.abs(y - y_d)) < 1e-9 * 100
    assert np.max(np.abs(u[:10])) < 1e-12  # from rest
    # the planned desired output: each change is an amplitude and phase moving smoothly
    assert np.max(np.abs(y_d[-1000:])) < 1e-12  # stopped
    assert _smoothness(y_d, 3) < 2 * _smoothness(y_d[:5000], 3)  # no kink at any change


def test_stream_is_the_offline_inverse_and_block_size_free(paper):
    fs = 20_000.0
    make = lambda bs: DriveStream(  # noqa: E731
        paper, ss.Sawtooth(0.8), frequency_hz=200.0, amplitude=50.0, sample_rate_hz=fs,
        block_samples=bs,
    )  # fmt: skip
    u1, y1 = _play(make(400), 20, ((3, {"frequency_hz": 150.0}),))
    u2, _y2 = _play(make(1000), 8, ((1, {"frequency_hz": 150.0}),))
    # the change starts at the horizon, which depends on the blocks: compare up to it
    s = DriveStream(
        paper, ss.Sawtooth(0.8), frequency_hz=200.0, amplitude=50.0, sample_rate_hz=fs,
        start="periodic",
    )  # fmt: skip
    s.read(400)
    assert s.horizon == 400 + s.preview_samples - 1  # planned ahead by the preview only
    n = 1000  # before either change took effect
    np.testing.assert_allclose(u1[:n], u2[:n], rtol=0, atol=1e-12 * np.max(np.abs(u1)))
    # the offline noncausal inverse of the same desired samples (held model, from rest)
    off = HeldInverse.of(paper, fs, "zoh").move(np.concatenate([y1, np.zeros(0)]))
    np.testing.assert_allclose(u1[:-200], off.u[:-200], rtol=0, atol=1e-9 * np.max(np.abs(u1)))


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sizes=st.lists(st.integers(1, 700), min_size=3, max_size=12))
def test_property_blocks_of_any_size_give_the_same_samples(paper, sizes):
    def stream():
        return DriveStream(
            paper, ss.Sawtooth(0.8), frequency_hz=300.0, amplitude=10.0, sample_rate_hz=20_000.0
        )

    s1, s2 = stream(), stream()
    a = np.concatenate([s1.read(n) for n in sizes])
    b = s2.read(int(sum(sizes)))
    # the desired samples of each block come from their own FFT: rounding (1e-16) that the
    # inverse amplifies by about (w T)^-2; measured 2e-12 of the peak
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * max(np.max(np.abs(b)), 1e-300))


def test_stream_periodic_start_is_the_periodic_inverse(paper):
    fs = 20_000.0
    stream = DriveStream(
        paper, ss.Sawtooth(0.8), frequency_hz=200.0, amplitude=50.0, sample_rate_hz=fs,
        start="periodic",
    )  # fmt: skip
    u = stream.read(300)
    tr = ss.periodic_trajectory(
        ss.Sawtooth(0.8), frequency_hz=200.0, amplitude=50.0, sample_rate_hz=fs, cycles=3
    )
    ref = sample_series(held_periodic_inverse(paper, tr.spectrum, fs, "zoh"), fs, 300)[0]
    np.testing.assert_allclose(u, ref, rtol=0, atol=1e-9 * np.max(np.abs(ref)))


def test_stream_limits_and_refusals(paper):
    stream = DriveStream(
        paper, ss.Sawtooth(0.8), frequency_hz=200.0, amplitude=50.0, sample_rate_hz=20_000.0,
        dac=DAC(),
    )  # fmt: skip
    codes = stream.read_codes()
    assert codes.dtype == np.int16
    before = stream.state()
    with pytest.raises(InputLimitError, match="lower the amplitude"):
        stream.change(amplitude=400.0)
    assert stream.state() == before  # a refused change leaves the plan as it was
    with pytest.raises(StickslipError, match="'zoh' or 'foh'"):
        DriveStream(paper, ss.Sawtooth(0.8), frequency_hz=200.0, amplitude=5.0,
                    sample_rate_hz=2e4, hold="cubic")  # fmt: skip
    with pytest.raises(StickslipError, match="Nyquist"):
        stream.change(frequency_hz=20_000.0)


def test_loop_player_plays_ramp_in_loops_and_ramp_out(drive):
    """In blocks of any size: ramp-in, whole loops until stop, the ramp-out from a loop's end,
    then rest; the same samples as the file's segments concatenated."""
    from stickslip._output.stream import LoopPlayer

    s = drive.segments
    player = LoopPlayer(drive.input, s)
    got = [player.read(777) for _ in range(int(s["loop"][1] / 777) + 6)]
    player.stop()
    while not player.done:
        got.append(player.read(777))
    got.append(player.read(50))  # rest: the last sample held
    out = np.concatenate(got)
    loops = player.loops_played + 1
    seg = {k: drive.input[a:b] for k, (a, b) in s.items()}
    want = np.concatenate([seg["ramp_in"], *[seg["loop"]] * loops, seg["ramp_out"]])
    np.testing.assert_array_equal(out[: want.size], want)
    assert np.all(out[want.size :] == drive.input[-1])
    with pytest.raises(StickslipError, match="tile"):
        LoopPlayer(drive.input[:-1], s)


def test_readme_hardware_commands_work_as_printed(tmp_path, capsys, monkeypatch):
    """The ``sh`` block of the README's section "Driving hardware", run as printed."""
    import re
    import shlex
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    section = text.split("\n## Driving hardware", 1)[1].split("\n## ", 1)[0]
    block = re.search(r"```sh\n(.*?)```", section, re.S)
    assert block is not None
    monkeypatch.chdir(tmp_path)
    commands = [shlex.split(line) for line in block.group(1).replace("\\\n", " ").splitlines()]
    assert [c[:2] for c in commands if c] == [["stickslip", "export"], ["stickslip", "iterate"]]
    for words in filter(None, commands):
        code, _, err = run(words[1:], capsys)
        assert code == 0, err
    rate, data = scipy.io.wavfile.read(tmp_path / "drive.wav")
    meta = json.loads((tmp_path / "drive.wav.json").read_text())
    assert rate == 100_000 and data.size == meta["samples"]
    assert meta["frequency_hz_played"] == pytest.approx(179.856115, rel=1e-8)
    assert np.load(tmp_path / "run" / "input_0_codes.npy").size == 500


# ---------------------------------------------------------------------------- latency, low-pass
def test_latency_is_compensated(paper):
    """A DAC whose output lags by L samples, fed the compensated file: the actuator gets sample
    k at k + L, and its output then is the file's desired[k]; the loop's content is unchanged."""
    kw = dict(frequency_hz=200.0, amplitude=20.0, sample_rate_hz=20_000.0, ramp_periods=5)
    plain = looped_drive(paper, ss.Sawtooth(0.8), ss.ExactInverse(hold="zoh"), **kw)
    late = looped_drive(
        paper, ss.Sawtooth(0.8), ss.ExactInverse(hold="zoh"), latency_samples=7, **kw
    )
    a, b = late.segments["loop"]
    np.testing.assert_array_equal(late.input[a:b], plain.input[slice(*plain.segments["loop"])])
    lagging = np.concatenate([np.zeros(7), late.input])  # what the actuator gets
    y = _dlsim(paper, lagging, 20_000.0)
    np.testing.assert_allclose(y[7:], late.desired, atol=1e-9 * np.ptp(late.desired))
    with pytest.raises(StickslipError, match="latency"):
        looped_drive(paper, ss.Sawtooth(0.8), ss.ExactInverse(hold="zoh"), latency_samples=-1, **kw)

    # the stream: started that many samples into its drive
    def stream(lat):
        return DriveStream(
            paper, ss.Sawtooth(0.8), frequency_hz=200.0, amplitude=20.0,
            sample_rate_hz=20_000.0, start="periodic", latency_samples=lat,
        )  # fmt: skip

    np.testing.assert_allclose(
        stream(7).read(3000), stream(0).read(3007)[7:], rtol=0, atol=1e-12 * 20
    )


def test_reconstruction_filter_is_inverted_with_the_actuator(paper):
    from stickslip._output.dac import with_reconstruction_filter

    chain = with_reconstruction_filter(paper, 20e3, 2)
    assert chain.dc_gain == pytest.approx(paper.dc_gain, rel=1e-12)
    f = np.array([100.0, 1e3, 20e3])
    lp = chain.frequency_response(f) / paper.frequency_response(f)
    assert abs(lp[2]) == pytest.approx(2**-0.5, rel=1e-9)  # -3 dB at the cutoff
    fs = 100e3
    tr = ss.periodic_trajectory(
        ss.Sawtooth(0.8), frequency_hz=200.0, amplitude=50.0, sample_rate_hz=fs, cycles=1
    )
    u = np.asarray(ss.feedforward(chain, tr, ss.ExactInverse(hold="zoh")).input)
    reps = 1 + math.ceil(chain.settling_time_s(1e-12) * fs / u.size)
    y = _dlsim(chain, np.tile(u, reps), fs)[-u.size :]
    assert np.max(np.abs(y - tr.y)) < 1e-6 * tr.range()
    u0 = np.asarray(ss.feedforward(paper, tr, ss.ExactInverse(hold="zoh")).input)
    y0 = _dlsim(chain, np.tile(u0, reps), fs)[-u.size :]
    assert np.max(np.abs(y0 - tr.y)) > 0.1  # the filter ignored: ~0.5 um


def test_export_with_lowpass_and_latency(tmp_path, capsys):
    out = tmp_path / "d.npy"
    args = ["export", *ARGS, "--dac-lowpass-hz", "15000", "--latency-samples", "3", "-o", str(out)]
    code, _, err = run(args, capsys)
    assert code == 0, err
    meta = json.loads((tmp_path / "d.npy.json").read_text())
    assert meta["latency_samples"] == 3
    assert meta["reconstruction_lowpass"]["cutoff_hz"] == 15000.0
    assert meta["results"]["loop_tracking_error"] < 1e-9
