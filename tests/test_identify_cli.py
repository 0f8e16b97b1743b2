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
