"""The identification workflow on the command line: excite -> simulate -> estimate (-> fit)."""

import numpy as np
import pytest

import stickslip as ss
from _helpers import run
from stickslip._identify.measure import read_frequency_response


def test_excite_simulate_estimate_round_trip(tmp_path, capsys):
    exc, rec, frf = tmp_path / "u.csv", tmp_path / "rec.csv", tmp_path / "frf.csv"
    code, _out, err = run(
        [
            "excite",
            "--kind",
            "multisine",
            "--band-hz",
            "10:2000",
            "--duration-s",
            "0.25",
            "--periods",
            "6",
            "-o",
            str(exc),
        ],
        capsys,
    )
    assert code == 0, err
    u = np.loadtxt(exc, delimiter=",", skiprows=1)
    assert u[:, 1].max() == pytest.approx(150.0) and u[:, 1].min() == pytest.approx(-150.0)
    code, _out, err = run(["simulate", str(exc), "--noise", "0.001", "-o", str(rec)], capsys)
    assert code == 0, err
    code, _out, err = run(
        [
            "estimate",
            str(rec),
            "--nperseg",
            "5000",
            "--window",
            "boxcar",
            "--skip-s",
            "0.25",
            "--band-hz",
            "10:2000",
            "-o",
            str(frf),
        ],
        capsys,
    )
    assert code == 0, err
    data = read_frequency_response(frf)
    # the multisine excites lines every 4 Hz; `simulate` plays the samples through a zero-order
    # hold, so at those lines H1 is the exact ZOH discretization's response
    true = ss.paper_model().discretize(20_000.0).frequency_response(data.frequency_hz)
    assert np.max(np.abs(data.response / true - 1)) < 1e-3


@pytest.mark.parametrize(
    "args, message",
    [
        (["excite", "--kind", "chirp", "--band-hz", "100:10", "-o", "x.csv"], "LOW < HIGH"),
        (["excite", "--kind", "chirp", "--band-hz", "10:20000", "-o", "x.csv"], "Nyquist"),
        (
            [
                "excite",
                "--kind",
                "noise",
                "--band-hz",
                "10:100",
                "--input-range",
                "none",
                "-o",
                "x.csv",
            ],
            "amplifier range",
        ),
        (["estimate", "missing.csv", "-o", "x.csv"], "not found"),
        (["simulate", "missing.csv", "-o", "x.csv"], "not found"),
    ],
)
def test_bad_identification_inputs(tmp_path, capsys, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(args, capsys)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.csv").exists()


def test_fit_cli_paper_workflow(tmp_path, capsys):
    from stickslip._identify.measure import write_frequency_response
    from stickslip._identify.workflow import synthetic_measurement

    data = synthetic_measurement(
        ss.paper_model(), np.logspace(1, 3, 300), noise=0.005, extra_mode_hz=5000.0, seed=3
    )
    src = tmp_path / "frf.csv"
    write_frequency_response(data, src)
    out, rep = tmp_path / "m.toml", tmp_path / "rep"
    code, _stdout, err = run(
        [
            "fit",
            str(src),
            "--poles",
            "6",
            "--zeros",
            "4",
            "--fixed-zeros=-94.248,-94.248",
            "--fixed-poles=-11.938,-11.938",
            "-o",
            str(out),
            "--report",
            str(rep),
        ],
        capsys,
    )
    assert code == 0, err
    m = ss.load_model(out)
    for (f, z), (f0, z0) in zip(m.resonances(), ss.paper_model().resonances(), strict=True):
        assert f == pytest.approx(f0, rel=0.005) and z == pytest.approx(z0, rel=0.1)
    import json

    rep_json = json.loads((rep / "fit.json").read_text())
    assert rep_json["errors"]["phase_deg_max"] < 3.0
    assert rep_json["lower_order"]["errors"]["phase_deg_max"] > 20.0  # why the pairs are added
    assert 300 < rep_json["uncertainty"]["recommended_cutoff_hz"] <= 1000
    assert (rep / "bode.png").stat().st_size > 10_000
    # the fitted model drives the rest of the pipeline
    code, _, err = run(
        [
            "invert",
            "--model",
            str(out),
            "--waveform",
            "sawtooth",
            "--frequency-hz",
            "100",
            "--amplitude",
            "20",
            "--duty",
            "0.8",
            "-o",
            str(tmp_path / "drive.csv"),
        ],
        capsys,
    )
    assert code == 0, err


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--poles", "4", "--zeros", "6"], "zeros"),
        (["--poles", "6", "--zeros", "4", "--band-hz", "5000:9000"], "band"),
        (["--poles", "6", "--zeros", "4", "--fixed-zeros", "abc"], "--fixed-zeros"),
    ],
)
def test_fit_cli_bad_input(tmp_path, capsys, extra, message):
    from stickslip._identify.measure import write_frequency_response
    from stickslip._identify.workflow import synthetic_measurement

    src = tmp_path / "frf.csv"
    write_frequency_response(synthetic_measurement(ss.paper_model(), np.logspace(1, 3, 100)), src)
    code, _, err = run(["fit", str(src), *extra, "-o", str(tmp_path / "m.toml")], capsys)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "m.toml").exists()


def test_round_trip_chirp_records_to_fitted_model(tmp_path, capsys):
    # simulated chirp records -> H1 -> fitted model, close to the model that made them
    exc, rec, frf, mod = (tmp_path / n for n in ("u.csv", "rec.csv", "frf.csv", "m.toml"))
    assert (
        run(
            [
                "excite",
                "--kind",
                "log-multisine",
                "--band-hz",
                "10:2000",
                "--lines",
                "300",
                "--duration-s",
                "0.5",
                "--periods",
                "5",
                "--sample-rate-hz",
                "100000",
                "-o",
                str(exc),
            ],
            capsys,
        )[0]
        == 0
    )
    assert (
        run(["simulate", str(exc), "--hold", "cubic", "--noise", "0.002", "-o", str(rec)], capsys)[
            0
        ]
        == 0
    )
    assert (
        run(
            [
                "estimate",
                str(rec),
                "--nperseg",
                "50000",
                "--window",
                "boxcar",
                "--skip-s",
                "0.5",
                "--band-hz",
                "10:1000",
                "-o",
                str(frf),
            ],
            capsys,
        )[0]
        == 0
    )
    code, _out, err = run(
        [
            "fit",
            str(frf),
            "--poles",
            "6",
            "--zeros",
            "4",
            "--fixed-zeros=-94.248,-94.248",
            "--fixed-poles=-11.938,-11.938",
            "-o",
            str(mod),
        ],
        capsys,
    )
    assert code == 0, err
    fitted, true = ss.load_model(mod), ss.paper_model()
    for (f, z), (f0, z0) in zip(fitted.resonances(), true.resonances(), strict=True):
        assert f == pytest.approx(f0, rel=0.005) and z == pytest.approx(z0, rel=0.1)
    grid = np.linspace(10, 1000, 200)
    assert (
        np.max(np.abs(fitted.frequency_response(grid) / true.frequency_response(grid) - 1)) < 0.05
    )


def test_fit_cli_several_measurements(tmp_path, capsys):
    from stickslip._identify.measure import write_frequency_response
    from stickslip._identify.workflow import synthetic_measurement

    paths = []
    for seed in (1, 2, 3):
        p = tmp_path / f"frf{seed}.csv"
        write_frequency_response(
            synthetic_measurement(ss.paper_model(), np.logspace(1, 3, 200), seed=seed), p
        )
        paths.append(str(p))
    code, _out, err = run(
        [
            "fit",
            *paths,
            "--poles",
            "6",
            "--zeros",
            "4",
            "--fixed-zeros=-94.248,-94.248",
            "--fixed-poles=-11.938,-11.938",
            "-o",
            str(tmp_path / "m.toml"),
        ],
        capsys,
    )
    assert code == 0, err


# ----------------------------------------------------------------------------- as typed
@pytest.mark.parametrize(
    "argv",
    [
        [
            "invert",
            "--waveform",
            "sawtooth",
            "--frequency-hz",
            "100",
            "--amplitude",
            "1",
            "-o",
            "x",
        ],
        ["design"],
        ["compare", "--out", "x"],
        ["excite", "--kind", "noise", "--band-hz", "10:100", "-o", "x.csv"],
    ],
    ids=["invert", "design", "compare", "excite"],
)
def test_negative_ranges_parse_on_every_command_with_input_range(argv):
    """``--input-range -150:150`` (a range, not a plain number) used to be taken for an
    option by argparse ("expected one argument")."""
    from stickslip._cli.main import build_parser

    args = build_parser().parse_args([*argv, "--input-range", "-150:150"])
    assert args.input_range == (-150.0, 150.0)
    args = build_parser().parse_args([*argv, "--input-range", "-1e2:-10"])
    assert args.input_range == (-100.0, -10.0)


def test_negative_lists_parse_for_fit_and_errors_stay_one_line(tmp_path, capsys):
    from stickslip._cli.main import build_parser

    args = build_parser().parse_args(
        [
            "fit",
            "frf.csv",
            "--poles",
            "6",
            "--zeros",
            "4",
            "--fixed-zeros",
            "-94.248,-94.248",
            "--fixed-poles",
            "-11.938,-11.938",
            "-o",
            "m.toml",
        ]
    )
    assert args.fixed_zeros == "-94.248,-94.248" and args.fixed_poles == "-11.938,-11.938"
    # a negative value where none makes sense is the command's own one-line error
    code, _, err = run(
        ["excite", "--kind", "chirp", "--band-hz", "10:100", "--margin", "-1", "-o", "x.csv"],
        capsys,
    )
    assert code == 2 and "margin must be >= 0" in err and len(err.strip().splitlines()) == 1
    # an unknown option is still an unknown option
    code, _, err = run(
        ["excite", "--kind", "chirp", "--band-hz", "10:100", "-x", "-o", "x.csv"], capsys
    )
    assert code == 2 and "unrecognized arguments: -x" in err


def _excite_and_record(tmp_path, capsys, kind="multisine", extra=()):
    exc, rec = tmp_path / "EXC.csv", tmp_path / "RECORDS.csv"
    args = ["excite", "--kind", kind, "--band-hz", "10:2000", "-o", str(exc), *extra]
    code, out, err = run(args, capsys)
    assert code == 0, err
    assert (tmp_path / "EXC.json").is_file() and "EXC.json" in out
    code, _, err = run(["simulate", str(exc), "--hold", "cubic", "-o", str(rec)], capsys)
    assert code == 0, err
    return exc, rec


def test_estimate_finds_the_multisine_sidecar_and_averages_periods(tmp_path, capsys):
    _, rec = _excite_and_record(tmp_path, capsys, extra=["--duration-s", "0.25", "--periods", "4"])
    frf = tmp_path / "FRF.csv"
    code, out, err = run(["estimate", str(rec), "-o", str(frf)], capsys)
    assert code == 0, err
    assert "found beside the records" in out and "3 of 4 periods" in out
    data = read_frequency_response(frf)
    assert data.relative_noise is not None and data.frequency_hz[0] == 12.0
    true = ss.paper_model().frequency_response(data.frequency_hz)
    near = (data.frequency_hz > 400) & (data.frequency_hz < 560)
    assert np.max(np.abs(data.response[near] / true[near] - 1)) < 1e-3
    # the same with the sidecar named, and Welch when asked for
    code, out, err = run(
        ["estimate", str(rec), "--excitation", str(tmp_path / "EXC.json"), "-o", str(frf)],
        capsys,
    )
    assert code == 2 and "already exists" in err
    code, out, err = run(
        [
            "estimate",
            str(rec),
            "--window",
            "boxcar",
            "--nperseg",
            "5000",
            "--force",
            "-o",
            str(frf),
        ],
        capsys,
    )
    assert code == 0 and "H1 estimate" in out, err


def test_estimate_sizes_welch_segments_for_a_chirp(tmp_path, capsys):
    _, rec = _excite_and_record(tmp_path, capsys, kind="log-chirp", extra=["--duration-s", "4"])
    frf = tmp_path / "FRF.csv"
    code, out, err = run(["estimate", str(rec), "-o", str(frf)], capsys)
    assert code == 0, err
    # 10 Hz band edge at 20 kHz: segments of 8192 samples (2.44 Hz), Hann, 50 % overlap
    assert "segments of 8192 samples, hann window" in out
    data = read_frequency_response(frf)
    assert data.frequency_hz[0] >= 10.0 and data.frequency_hz[-1] <= 2000.0


def test_estimate_refuses_ambiguous_or_mismatched_sidecars(tmp_path, capsys):
    exc, rec = _excite_and_record(tmp_path, capsys, extra=["--duration-s", "0.1", "--periods", "3"])
    out = tmp_path / "FRF.csv"
    code, _, err = run(
        ["excite", "--kind", "noise", "--band-hz", "10:100", "-o", str(tmp_path / "N.csv")], capsys
    )
    assert code == 0
    code, _, err = run(["estimate", str(rec), "-o", str(out)], capsys)
    assert code == 2 and "several excitation sidecars" in err and "--excitation" in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()
    other = tmp_path / "fast.csv"
    fast = ["excite", "--kind", "noise", "--band-hz", "10:100", "--sample-rate-hz", "10000"]
    assert run([*fast, "-o", str(other)], capsys)[0] == 0
    code, _, err = run(
        ["estimate", str(rec), "--excitation", str(tmp_path / "fast.json"), "-o", str(out)],
        capsys,
    )
    assert code == 2 and "sampled at 20000 Hz but the excitation" in err and not out.exists()
    code, _, err = run(
        ["estimate", str(rec), "--excitation", str(exc), "-o", str(out)], capsys
    )  # the CSV, not the sidecar
    assert code == 2 and "not JSON" in err and not out.exists()


def test_fit_minimum_phase_flag_and_notes(tmp_path, capsys):
    from stickslip._identify.measure import write_frequency_response
    from stickslip._identify.workflow import synthetic_measurement

    f = np.arange(12.0, 1001.0, 4.0)  # the lines of a multisine
    src = tmp_path / "frf.csv"
    write_frequency_response(
        synthetic_measurement(ss.paper_model(), f, noise=0.005, extra_mode_hz=None), src
    )
    out = tmp_path / "m.toml"
    argv = ["fit", str(src), "--poles", "6", "--zeros", "4", "--band-hz", "10:1000"]
    argv += ["--fixed-zeros", "-94.248,-94.248", "--fixed-poles", "-11.938,-11.938"]
    argv += ["--minimum-phase", "-o", str(out)]
    code, stdout, err = run(argv, capsys)
    assert code == 0, err
    assert "note: band edge 10 Hz is below the lowest measured frequency 12 Hz" in stdout
    assert ss.load_model(out).is_minimum_phase


def test_fit_reads_an_analyzer_export_with_preamble_and_decimal_commas(tmp_path, capsys):
    from stickslip._identify.workflow import synthetic_measurement

    f = np.geomspace(10.0, 1000.0, 200)
    d = synthetic_measurement(ss.paper_model(), f, noise=0.002, extra_mode_hz=None)
    lines = ["Analyzer XYZ export", "Trace;A", "Freq (Hz);Mag (dB);Phase (deg)"]
    for fi, h in zip(f, d.response, strict=True):
        row = (fi, 20 * np.log10(abs(h)), np.degrees(np.angle(h)))
        lines.append(";".join(f"{v:.10g}".replace(".", ",") for v in row))
    src = tmp_path / "export.csv"
    src.write_text("\n".join(lines) + "\n")
    cols = "frequency_hz=Freq (Hz),magnitude_db=Mag (dB),phase_deg=Phase (deg)"
    common = ["--poles", "6", "--zeros", "4", "--fixed-zeros", "-94.248,-94.248"]
    common += ["--fixed-poles", "-11.938,-11.938", "--columns", cols]
    for extra in ([], ["--skip-rows", "2", "--delimiter", ";"]):
        out = tmp_path / "m.toml"
        code, _, err = run(["fit", str(src), *common, *extra, "--force", "-o", str(out)], capsys)
        assert code == 0, err
        m = ss.load_model(out)
        assert m.dc_gain == pytest.approx(ss.paper_model().dc_gain, rel=0.01)
    code, _, err = run(
        ["fit", str(src), *common, "--skip-rows", "-1", "-o", str(tmp_path / "n.toml")], capsys
    )
    assert code == 2 and "skip_rows" in err and not (tmp_path / "n.toml").exists()


def test_issue_11_actuator_fits_and_inverts_from_the_command_line(tmp_path, capsys):
    """Issue 11 as reported: `fit F.csv --poles 6 --zeros 4` on an actuator unlike the paper's
    (600 points 20 Hz-5 kHz, 1 % noise) gave 15.5 % error, DC gain 1.05 instead of 0.8 and a
    right-half-plane zero, so `invert` refused the model."""
    from stickslip._identify.measure import FrequencyResponseData, write_frequency_response

    def pair(f_hz, zeta):
        w = 2 * np.pi * f_hz / 1e3
        p = complex(-zeta * w, w * np.sqrt(1 - zeta**2))
        return [p, p.conjugate()]

    poles = [*pair(1300, 0.03), *pair(2100, 0.025), -2 * np.pi * 2.6, -2 * np.pi * 3.9]
    zeros = [*pair(1700, 0.02), -2 * np.pi * 6.0, -2 * np.pi * 9.0]
    unit = ss.ActuatorModel.from_zpk(zeros, poles, 1.0, s_unit="rad/ms")
    truth = ss.ActuatorModel.from_zpk(zeros, poles, 0.8 / unit.dc_gain, s_unit="rad/ms")
    f = np.geomspace(20.0, 5000.0, 600)
    rng = np.random.default_rng(11)
    g = truth.frequency_response(f)
    h = g * (1 + 0.01 * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)) / 2**0.5)
    src, out = tmp_path / "F.csv", tmp_path / "m.toml"
    write_frequency_response(FrequencyResponseData(f, h), src)
    code, _, err = run(["fit", str(src), "--poles", "6", "--zeros", "4", "-o", str(out)], capsys)
    assert code == 0, err
    m = ss.load_model(out)
    assert np.max(np.abs(m.frequency_response(f) / g - 1)) < 0.03
    assert m.dc_gain == pytest.approx(0.8, rel=0.01) and m.is_minimum_phase
    argv = ["invert", "--model", str(out), "--waveform", "sawtooth", "--frequency-hz", "100"]
    argv += ["--amplitude", "20", "--duty", "0.8", "-o", str(tmp_path / "drive.csv")]
    code, _, err = run(argv, capsys)
    assert code == 0, err


def test_fit_records_the_units_it_is_told(tmp_path, capsys):
    """A sensor in nm gives a model in nm/V (read as um/V unless told, the model would be
    1000x off when inverted)."""
    from stickslip._cli.main import main

    model = ss.paper_model()
    f = np.geomspace(10, 1000, 200)
    frf = ss.FrequencyResponseData(f, 1000 * model.frequency_response(f), output_unit="nm")
    path = tmp_path / "frf.csv"
    ss.write_frequency_response(frf, path)
    out = tmp_path / "m.toml"
    assert main(["fit", str(path), "--poles", "6", "--zeros", "4", "--output-unit", "nm",
                 "-o", str(out)]) == 0  # fmt: skip
    assert "DC gain 1400 nm/V" in capsys.readouterr().out
    fitted = ss.load_model(out)
    assert fitted.output_unit == "nm" and fitted.dc_gain == pytest.approx(1399.95, rel=1e-3)
