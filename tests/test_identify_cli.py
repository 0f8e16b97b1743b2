"""The identification workflow on the command line: excite -> simulate -> estimate (-> fit)."""

import numpy as np
import pytest

import stickslip as ss
from stickslip._cli import main
from stickslip._measure import read_frequency_response


def run(args, capsys):
    code = main(args)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_excite_simulate_estimate_round_trip(tmp_path, capsys):
    exc, rec, frf = tmp_path / "u.csv", tmp_path / "rec.csv", tmp_path / "frf.csv"
    code, out, err = run(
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
    code, out, err = run(["simulate", str(exc), "--noise", "0.001", "-o", str(rec)], capsys)
    assert code == 0, err
    code, out, err = run(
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
