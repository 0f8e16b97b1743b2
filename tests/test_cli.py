"""The command line end to end: outputs, and every bad input (exit 2, one line, nothing written)."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import stickslip as ss
from _helpers import run

INVERT = [
    "invert",
    "--waveform",
    "sawtooth",
    "--frequency-hz",
    "200",
    "--amplitude",
    "50",
    "--duty",
    "0.8",
    "--cycles",
    "4",
]


def test_invert_end_to_end(tmp_path, capsys):
    out = tmp_path / "drive.csv"
    code, _stdout, err = run([*INVERT, "-o", str(out)], capsys)
    assert code == 0, err
    with out.open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["time_s", "desired", "input", "simulated"]
    data = np.array(rows[1:], dtype=float)
    t, desired, u, sim = data.T
    assert np.allclose(np.diff(t), 1e-5)
    assert np.max(np.abs(sim - desired)) < 1e-6 * np.ptp(desired)  # exact tracking from rest
    assert desired[0] == pytest.approx(0.0, abs=1e-9) and u[0] == pytest.approx(0.0, abs=1e-6)
    side = json.loads(out.with_suffix(".json").read_text())
    assert side["columns"] == {"time_s": "s", "desired": "um", "input": "V", "simulated": "um"}
    assert side["settings"]["frequency_hz"] == 200 and side["method"] == "inverse"
    assert "gain = 0.2173" in side["model"]["toml"]
    # re-running without --force refuses and leaves the files alone
    before = out.read_bytes()
    code, _, err = run([*INVERT, "-o", str(out)], capsys)
    assert code == 2 and "--force" in err and out.read_bytes() == before
    code, _, _ = run([*INVERT, "--method", "dc-gain", "-o", str(out), "--force"], capsys)
    assert code == 0
    dc = np.loadtxt(out, delimiter=",", skiprows=1)
    assert np.max(np.abs(dc[:, 3] - dc[:, 1])) > 5.0  # the DC-gain drive rings at 200 Hz


@pytest.mark.parametrize("method", ["periodic", "dc-gain"])
@pytest.mark.parametrize("start", ["rest", "periodic"])
def test_invert_methods_and_starts(tmp_path, capsys, method, start):
    out = tmp_path / "d.csv"
    code, _, err = run([*INVERT, "--method", method, "--start", start, "-o", str(out)], capsys)
    assert code == 0, err
    assert json.loads(out.with_suffix(".json").read_text())["settings"]["periodic"] == (
        start == "periodic"
    )


def test_invert_with_model_file_and_csv_waveform(tmp_path, capsys):
    model = tmp_path / "m.toml"
    ss.save_model(ss.paper_lower_order_model(), model)
    wave = tmp_path / "w.csv"
    vals = np.r_[np.linspace(0, 1, 40, endpoint=False), np.linspace(1, 0, 10, endpoint=False)]
    wave.write_text("position\n" + "\n".join(map(str, vals)))
    out = tmp_path / "o.csv"
    code, _, err = run(
        [
            "invert",
            "--model",
            str(model),
            "--waveform",
            "csv",
            "--waveform-file",
            str(wave),
            "--frequency-hz",
            "100",
            "--amplitude",
            "20",
            "-o",
            str(out),
        ],
        capsys,
    )
    assert code == 0, err
    assert out.exists()


BAD = [
    (["--frequency-hz", "-5"], "frequency"),
    (["--frequency-hz", "nan"], "frequency"),
    (["--amplitude", "0"], "amplitude"),
    (["--amplitude", "inf"], "amplitude"),
    (["--duty", "1.2"], "duty"),
    (["--duty", "0"], "duty"),
    (["--waveform", "square"], "invalid choice"),
    (["--model", "missing.toml"], "not found"),
    (["--sample-rate-hz", "800"], "at least"),
    (["--cycles", "0"], "cycles"),
    (["--input-range", "10:5"], "LOW < HIGH"),
    (["--input-range=-1:1"], "amplifier range"),
    (["--waveform", "csv"], "--waveform-file"),
]


@pytest.mark.parametrize("extra, message", BAD)
def test_bad_invert_inputs(tmp_path, capsys, extra, message):
    out = tmp_path / "o.csv"
    bad_model = tmp_path / "bad.toml"
    bad_model.write_text("[model]\ns_unit='rad/s'\ngain=1.0\npoles=[1.0]\n")
    code, _stdout, err = run([*INVERT, *extra, "-o", str(out)], capsys)
    assert code == 2
    assert message in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert list(tmp_path.iterdir()) == [bad_model]  # nothing written


def test_malformed_and_unstable_model_files(tmp_path, capsys):
    for text, message in [
        ("not toml [", "not valid TOML"),
        ("[model]\ns_unit='rad/s'\ngain=1.0\npoles=[1.0]\n", "unstable"),
        ("[model]\ns_unit='rad/s'\ngain=1.0\nzeros=[-1.0,-2.0]\npoles=[-1.0]\n", "improper"),
    ]:
        p = tmp_path / "m.toml"
        p.write_text(text)
        code, _, err = run([*INVERT, "--model", str(p), "-o", str(tmp_path / "o.csv")], capsys)
        assert code == 2 and message in err and len(err.strip().splitlines()) == 1
        assert not (tmp_path / "o.csv").exists()


def test_model_command(tmp_path, capsys):
    code, out, _ = run(["model"], capsys)
    assert code == 0 and "DC gain: 1.39995" in out and "453.9 Hz" in out
    assert "outside the unit circle" in out
    target = tmp_path / "paper.toml"
    code, _, _ = run(["model", "--lower-order", "--export", str(target)], capsys)
    assert code == 0 and ss.load_model(target).order == 4
    code, _, err = run(["model", "--lower-order", "--export", str(target)], capsys)
    assert code == 2 and "--force" in err


def test_console_script_exit_code_no_traceback(tmp_path):
    exe = Path(sys.executable).with_name("stickslip")
    res = subprocess.run(
        [str(exe), *INVERT[:-2], "--amplitude", "-3", "-o", str(tmp_path / "x.csv")],
        capture_output=True,
        text=True,
        env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "nb")},
    )
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_reproduce_end_to_end(tmp_path, capsys):
    out = tmp_path / "rep"
    code, _stdout, err = run(["reproduce", "--out", str(out)], capsys)
    assert code == 0, err
    assert "tracking at 200 Hz" in err  # progress on the terminal
    m = json.loads((out / "metrics.json").read_text())
    assert m["output_unit"] == "um" and m["input_unit"] == "V"
    assert m["dc_gain"] == pytest.approx(1.39995, abs=1e-4)
    t = m["tracking"]
    for f in ("50", "200"):
        for meth in ("dc_gain", "inverse"):
            assert set(t[f][meth]) == {"max_error", "rms_error"}
    # the paper's findings: at 200 Hz the DC-gain drive misses by far more, of the order of
    # the measured 17.4 um; the inverse tracks exactly in simulation; 50 Hz is fine for both
    assert 10.0 < t["200"]["dc_gain"]["max_error"] < 30.0
    assert t["200"]["inverse"]["max_error"] < 1e-6 * m["amplitude"] * 10
    assert t["50"]["dc_gain"]["max_error"] < 0.35 * t["200"]["dc_gain"]["max_error"]
    assert max(m["inverse_vs_periodic_relative_difference"].values()) < 1e-6
    html = (out / "report.html").read_text()
    assert "17.4" in html and "data:image/png;base64," in html and 'src="http' not in html
    for section in ("Fig. 3", "Fig. 5", "Fig. 7", "Fig. 8", "synthetic measurement", "findings"):
        assert section in html
    assert m["speed"]["frequency_hz"][0] == 30 and len(m["speed"]["inverse"]) == 18
    assert m["identification"]["errors"]["phase_deg_max"] < 5.0
    for name in ("fig3_bode.png", "fig5_50hz.png", "fig5_200hz.png", "fig7_errors.png"):
        assert (out / name).stat().st_size > 10_000
    # an existing folder is kept unless --force
    code, _, err = run(["reproduce", "--out", str(out)], capsys)
    assert code == 2 and "--force" in err
    code, _, _ = run(["reproduce", "--out", str(out), "--force"], capsys)
    assert code == 0 and (out / "report.html").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]  # no staging folders left


def test_python_dash_m_runs_the_command_line(tmp_path):
    # `python -m stickslip` is the `stickslip` script; a sweep on worker processes works from it
    # (spawned workers do not run a package's __main__ again)
    out = tmp_path / "sw"
    args = ["sweep", "--out", str(out), "--frequencies-hz", "100,200", "--workers", "2"]
    proc = subprocess.run(
        [sys.executable, "-m", "stickslip", *args, "--no-progress"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert (out / "speed.csv").read_text().count("\n") == 5  # header + 2 x 2 points
    bad = subprocess.run(
        [sys.executable, "-m", "stickslip", "sweep", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1  # exists, no --force
