"""Every feedforward method through `feedforward`, the CLI and `stickslip compare`."""

import json

import numpy as np
import pytest

import stickslip as ss
from stickslip._cli.main import main
from stickslip._feedforward.core import METHODS

FS = 100_000.0


def _nmp_invert(tmp_path, method, *extra):
    """Write the NMP test model and run `stickslip invert` with it; returns (code, out path)."""
    m = ss.ActuatorModel.from_zpk([2000.0], [-1500.0, -3000.0 + 4000j, -3000.0 - 4000j], -1e7)
    p = tmp_path / "nmp.toml"
    ss.save_model(m, p, force=True)
    out = tmp_path / "d.csv"
    args = [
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
        method,
        *extra,
        "-o",
        str(out),
        "--force",
    ]
    return main(args), out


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
    code, _ = _nmp_invert(tmp_path, "inverse")
    assert code == 2 and "periodic" in capsys.readouterr().err
    code, _ = _nmp_invert(tmp_path, "periodic", "--start", "periodic")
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


@pytest.mark.parametrize(
    "extra",
    [
        ["--method", "noncausal"],
        ["--method", "preview"],
        ["--method", "optimal", "--input-weight", "0.01"],
        ["--method", "band-limited", "--band-hz", "0:800"],
        ["--method", "zpetc"],
        ["--method", "input-shaping"],
    ],
)
def test_invert_cli_every_method(tmp_path, capsys, extra):
    out = tmp_path / "d.csv"
    code = main(
        [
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
            "3",
            *extra,
            "-o",
            str(out),
        ]
    )
    assert code == 0, capsys.readouterr().err
    d = np.loadtxt(out, delimiter=",", skiprows=1)
    assert abs(d[0, 2]) < 1e-3 and abs(d[-1, 2]) < 1e-3  # the drive starts and ends at rest
    err = np.max(np.abs(d[:, 3] - d[:, 1]))
    if extra[1] in ("noncausal", "preview"):
        assert err < 1e-4  # exact from rest
    side = json.loads(out.with_suffix(".json").read_text())
    assert side["hold"] == ("zoh" if extra[1] == "zpetc" else "cubic")


def test_noncausal_cli_pre_actuation_on_nonminimum_phase(tmp_path, capsys):
    code, out = _nmp_invert(tmp_path, "noncausal")
    assert code == 0, capsys.readouterr().err
    _t, desired, u, sim = np.loadtxt(out, delimiter=",", skiprows=1).T
    first_motion = np.argmax(np.abs(desired) > 1e-2 * np.ptp(desired))
    assert np.max(np.abs(u[:first_motion])) > 1e-3  # the input moves before the output
    assert np.max(np.abs(sim - desired)) < 1e-6


def test_iterate_cli_on_the_true_actuator(tmp_path, capsys):
    state = tmp_path / "it"
    assert main(["iterate", "--state", str(state), "--init"]) == 0
    errors = []
    for k in range(4):
        y = tmp_path / f"y{k}.csv"
        assert (
            main(
                [
                    "simulate",
                    str(state / f"input_{k}.csv"),
                    "--true-actuator",
                    "paper",
                    "--seed",
                    str(k),
                    "--periods",
                    "4",
                    "-o",
                    str(y),
                ]
            )
            == 0
        )
        assert main(["iterate", "--state", str(state), "--measured", str(y)]) == 0
        line = capsys.readouterr().out.strip().splitlines()[-1]
        errors.append(float(line.split("max error ")[1].split(" um")[0]))
    assert 1.0 < errors[0] < 2.5  # plain inversion on the true actuator: ~1.6 um (paper)
    assert errors[-1] < 0.1
    # a measured file of the wrong length is refused with one line
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,output\n0,1\n1e-5,2\n")
    code = main(["iterate", "--state", str(state), "--measured", str(bad)])
    assert code == 2 and len(capsys.readouterr().err.strip().splitlines()) == 1


def test_montecarlo_cli(tmp_path, capsys):
    out = tmp_path / "mc"
    code = main(
        [
            "montecarlo",
            "--out",
            str(out),
            "--samples",
            "6",
            "--serial",
            "--no-progress",
            "--frequencies-hz",
            "200",
        ]
    )
    assert code == 0, capsys.readouterr().err
    s = {r["method"]: r for r in json.loads((out / "montecarlo.json").read_text())["summary"]}
    # inversion keeps most of its advantage under model error
    assert s["inverse"]["speed_mean"] > 2 * abs(s["dc-gain"]["speed_mean"])
    assert s["inverse"]["max_error_median"] < s["dc-gain"]["max_error_median"]
    code = main(
        [
            "montecarlo",
            "--out",
            str(out),
            "--samples",
            "6",
            "--serial",
            "--resume",
            "--no-progress",
            "--frequencies-hz",
            "200",
        ]
    )
    assert code == 0


def test_hysteresis_inverse_in_series_with_the_linear_inverse(tmp_path, capsys):
    common = [
        "invert",
        "--waveform",
        "sawtooth",
        "--frequency-hz",
        "200",
        "--amplitude",
        "50",
        "--duty",
        "0.8",
        "--start",
        "periodic",
        "--cycles",
        "2",
    ]
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert main([*common, "-o", str(a)]) == 0
    assert main([*common, "--hysteresis-inverse", "paper", "-o", str(b)]) == 0
    da, db = (np.loadtxt(p, delimiter=",", skiprows=1) for p in (a, b))
    assert not np.allclose(da[:, 2], db[:, 2])  # the compensated input differs
    # on the true actuator (hysteresis, creep, shifted resonance), the compensated drive
    # leaves about a micrometre (the linear part of the model error), the paper measured 1.6 um
    assert np.max(np.abs(db[:, 3] - db[:, 1])) < 1.2
    assert main([*common[:-4], "--hysteresis-inverse", "paper", "-o", str(tmp_path / "c.csv")]) == 2
