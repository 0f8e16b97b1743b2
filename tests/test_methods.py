"""Every feedforward method through `feedforward`, the CLI and `stickslip compare`."""

import json

import numpy as np
import pytest

import stickslip as ss
from stickslip._cli import main
from stickslip._feedforward import METHODS

FS = 100_000.0


@pytest.mark.parametrize("name", list(METHODS))
def test_every_method_on_a_periodic_drive(paper, name):
    tr = ss.periodic_trajectory(
        ss.Sawtooth(0.8), frequency_hz=200, amplitude=50, sample_rate_hz=FS, cycles=2
    )
    ff = ss.feedforward(paper, tr, METHODS[name])
    y = ss.simulate(paper, ff.input, FS, x0=ff.initial_state, hold=ff.hold).y
    err = np.max(np.abs(y - tr.y))
    # the inversion methods track; ZPETC up to its magnitude error; DC-gain and the (causal)
    # shaped DC-gain drive do not
    limit = {"dc-gain": 30.0, "input-shaping": 40.0, "zpetc": 5e-3}.get(name, 1e-4)
    assert err < limit
    if name in ("dc-gain", "input-shaping"):
        assert err > 10.0


def test_noncausal_method_on_a_nonminimum_phase_model_from_the_cli(tmp_path, capsys):
    m = ss.ActuatorModel.from_zpk([2000.0], [-1500.0, -3000.0 + 4000j, -3000.0 - 4000j], -1e7)
    p = tmp_path / "nmp.toml"
    ss.save_model(m, p)
    out = tmp_path / "d.csv"
    code = main(
        [
            "invert",
            "--model",
            str(p),
            "--waveform",
            "sawtooth",
            "--frequency-hz",
            "100",
            "--amplitude",
            "1",
            "--duty",
            "0.8",
            "--method",
            "inverse",
            "-o",
            str(out),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and "periodic" in err
    code = main(
        [
            "invert",
            "--model",
            str(p),
            "--waveform",
            "sawtooth",
            "--frequency-hz",
            "100",
            "--amplitude",
            "1",
            "--duty",
            "0.8",
            "--method",
            "periodic",
            "--start",
            "periodic",
            "-o",
            str(out),
        ]
    )
    assert code == 0


def test_compare_cli(tmp_path, capsys):
    out = tmp_path / "cmp"
    code = main(
        [
            "compare",
            "--out",
            str(out),
            "--frequencies-hz",
            "50,200",
            "--methods",
            "dc-gain,zpetc,inverse,optimal,input-shaping",
        ]
    )
    stdout = capsys.readouterr().out
    assert code == 0 and "zpetc" in stdout
    rows = json.loads((out / "compare.json").read_text())
    by = {(r["method"], r["frequency_hz"]): r for r in rows}
    assert by[("inverse", 200.0)]["max_error"] < 1e-4 < by[("dc-gain", 200.0)]["max_error"]
    assert by[("inverse", 200.0)]["speed"] > 2 * by[("dc-gain", 200.0)]["speed"]
    # optimal inversion backs off: between exact and DC-gain
    assert by[("inverse", 200.0)]["max_error"] < by[("optimal", 200.0)]["max_error"] < 5.0
    assert (out / "compare.png").stat().st_size > 10_000
    code = main(["compare", "--out", str(out), "--methods", "magic", "--force"])
    assert code == 2 and "unknown method" in capsys.readouterr().err
    assert (out / "compare.json").exists()  # the old results are kept
