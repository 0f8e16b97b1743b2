"""Refusals a user can follow (issue 18, items 6-8): values with a leading minus as the README
prints them, exclusive options refused together, and every piece of advice naming a command-line
option that exists with a value that works (each followed here, and checked to work)."""

import re
from pathlib import Path

import numpy as np
import pytest

import stickslip as ss
from _helpers import run
from stickslip._cli.main import build_parser, command_parsers

ROOT = Path(__file__).resolve().parents[1]
INVERT = ["invert", "--waveform", "sawtooth", "--frequency-hz", "200", "--amplitude", "50"]
RHP = """[model]
name = "rhp"
s_unit = "rad/ms"
gain = 0.2173
poles = [[-0.1209, 2.8495], [-0.1209, -2.8495], [-0.1097, 3.1888], [-0.1097, -3.1888], -11.938,
    -11.938]
zeros = [[-0.1184, 2.9233], [-0.1184, -2.9233], 94.248, -94.248]
"""


def _flags() -> set[str]:
    subs = command_parsers(build_parser()).values()
    return {s for sub in subs for a in sub._actions for s in a.option_strings}


#: (option, value as the README prints it, what it parses to)
MINUS = [
    ("--input-range", "-150:150", (-150.0, 150.0)),
    ("--input-range", "-10.5:20", (-10.5, 20.0)),
    ("--dac-range", "-10:10", (-10.0, 10.0)),
    ("--fixed-zeros", "-94.248,-94.248", "-94.248,-94.248"),
    ("--fixed-poles", "-11.938,-11.938", "-11.938,-11.938"),
    ("--travel", "-0.01:0.01", (-0.01, 0.01)),
    ("--to", "-0.5", -0.5),
    ("--from", "-.25", -0.25),
]


def test_values_with_a_leading_minus_parse_on_every_command():
    checked = 0
    for name, sub in command_parsers(build_parser()).items():
        # the command's required options and groups left out, to parse one option alone
        saved = [(a, a.required) for a in sub._actions]
        groups = [(g, g.required) for g in sub._mutually_exclusive_groups]
        try:
            for a, _ in saved:
                a.required = False
            for g, _ in groups:
                g.required = False
            for flag, text, value in MINUS:
                action = next((a for a in sub._actions if flag in a.option_strings), None)
                if action is None:
                    continue
                args = sub.parse_args([flag, text])
                assert getattr(args, action.dest) == value, (name, flag)
                checked += 1
        finally:
            for a, req in saved:
                a.required = req
            for g, req in groups:
                g.required = req
    assert checked >= 14  # --input-range alone is on ten commands


def test_the_readme_prints_those_values_with_a_space(tmp_path, capsys):
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "--input-range -150:150" in readme and "--fixed-zeros -94.248,-94.248" in readme
    code, _, err = run([*INVERT, "--cycles", "1", "--input-range", "-150:150", "-o", "-"], capsys)
    assert code == 0, err


def test_threshold_and_paper_threshold_are_one_or_the_other(tmp_path, capsys):
    out = tmp_path / "sw"
    code, _, err = run(
        ["sweep", "--out", str(out), "--threshold", "5", "--paper-threshold"], capsys
    )
    assert code == 2 and "--paper-threshold: not allowed with argument --threshold" in err
    assert not out.exists()


def test_every_option_the_package_names_exists():
    """Advice in the package's messages names only options that some command has."""
    flags = _flags() | {"--help", "--version"}
    named = set()
    for f in (ROOT / "src" / "stickslip").rglob("*.py"):
        named |= set(re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", f.read_text(encoding="utf-8")))
    named.discard("--name-with-dashes")  # the registry's docstring example
    assert named and named <= flags, sorted(named - flags)


def test_noncausal_on_the_paper_model_names_a_smoothing_that_works(tmp_path, capsys):
    args = [*INVERT, "--method", "noncausal", "-o", str(tmp_path / "d.csv")]  # 10 cycles
    code, _, err = run(args, capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "0 s of pre-actuation before" not in err and "finite_move" not in err
    assert "with_lead_in" not in err
    fix = re.search(r"smooth it more, (--\S+ \S+) works", err)
    assert fix is not None, err
    code, _, err = run([*args, *fix.group(1).split()], capsys)
    assert code == 0, err


def test_right_half_plane_zeros_name_cli_methods_that_work(tmp_path, capsys):
    model = tmp_path / "rhp.toml"
    model.write_text(RHP)
    assert not ss.load_model(model).is_minimum_phase
    args = [*INVERT, "--model", str(model), "--cycles", "2", "-o", str(tmp_path / "d.csv")]
    code, _, err = run(args, capsys)
    assert code == 2 and "--method noncausal" in err and "stickslip." not in err
    code, _, err = run([*args, "--method", "noncausal", "--force"], capsys)
    assert code == 0, err
    # held for a DAC: the refusal names a smoothing that works, not Python calls
    held = [*args, "--method", "noncausal", "--hold", "zoh", "--force"]
    code, _, err = run(held, capsys)
    if code != 0:
        assert "finite_move" not in err and "with_lead_in" not in err
        fix = re.search(r"smooth it more, (--\S+ \S+) works", err)
        assert fix is not None, err
        code, _, err = run([*held, *fix.group(1).split()], capsys)
        assert code == 0, err


def test_an_input_beyond_the_range_names_a_range_that_holds_it(tmp_path, capsys):
    args = [*INVERT, "--cycles", "2", "--input-range", "-10:10", "-o", str(tmp_path / "d.csv")]
    code, _, err = run(args, capsys)
    assert code == 2 and "--clip" in err  # invert has --clip
    rng = re.search(r"--input-range (\S+) holds this input", err)
    assert rng is not None, err
    code, _, err = run([*args[:-4], "--input-range", rng.group(1), *args[-2:]], capsys)
    assert code == 0, err
    # compare has no --clip, and does not offer it
    compare = ["compare", "--frequencies-hz", "200", "--methods", "inverse"]
    code, _, err = run([*compare, "--input-range", "-10:10", "--out", str(tmp_path / "c")], capsys)
    assert code == 2 and "--clip" not in err
    rng = re.search(r"--input-range (\S+) holds this input", err)
    assert rng is not None, err
    code, _, err = run(
        [*compare, "--input-range", rng.group(1), "--out", str(tmp_path / "c")], capsys
    )
    assert code == 0, err


def test_a_zero_response_names_the_estimate_layout_that_writes_it(tmp_path, capsys):
    t = np.arange(4096) / 20_000.0
    u = np.random.default_rng(0).normal(size=t.size)
    records = tmp_path / "rec.csv"
    np.savetxt(records, np.column_stack([t, u, 0 * u]), delimiter=",", comments="")
    records.write_text("time_s,input,output\n" + records.read_text())
    args = ["estimate", str(records), "--nperseg", "1024", "-o", str(tmp_path / "f.csv")]
    code, _, err = run(args, capsys)
    assert code == 2 and "layout=" in err
    layout = re.search(r"stickslip estimate (--layout \S+)\)", err)
    assert layout is not None, err
    code, _, err = run([*args, *layout.group(1).split()], capsys)
    assert code == 0, err
    assert (tmp_path / "f.csv").read_text().splitlines()[1].startswith("frequency_hz,real,imag")


def test_sample_rate_advice_is_a_rate_above_the_one_given(tmp_path, capsys):
    need = ss.required_sample_rate_hz(ss.Sawtooth(1.0), 200.0, ss.Smoothing(40_000.0))
    rate = need - 0.01  # shown as `need` by a 6-digit format
    args = [*INVERT, "--cycles", "1", "--cutoff-hz", "40000", "--input-range", "none"]
    args += ["-o", str(tmp_path / "d.csv")]
    code, _, err = run([*args, "--sample-rate-hz", repr(rate)], capsys)
    assert code == 2 and "--sample-rate-hz" in err
    m = re.search(r"sample rate (\S+) Hz is too low.*at least (\S+) Hz", err)
    assert m is not None, err
    assert m.group(1) != m.group(2) and float(m.group(2)) > rate
    code, _, err = run([*args, "--sample-rate-hz", m.group(2)], capsys)
    assert code == 0, err


def test_ctrl_c_in_a_sweep_without_a_journal_names_no_python_argument(
    tmp_path, capsys, monkeypatch
):
    from stickslip._sweep import engine

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(engine, "_run_serial", interrupted)
    out = tmp_path / "d"
    code, _, err = run(
        ["design", "--serial", "--frequencies-hz", "100,200", "--out", str(out)], capsys
    )
    assert code == 130 and "stickslip design: interrupted; nothing was written" in err
    assert "out_dir" not in err and not out.exists()


@pytest.mark.parametrize("bad", ["x", "5:2", "0:3"])
def test_order_scan_is_checked_before_anything_is_read(tmp_path, capsys, bad):
    out = tmp_path / "m.toml"
    fit = ["fit", str(tmp_path / "missing.csv"), "--poles", "4", "--zeros", "2"]
    code, _, err = run([*fit, "--order-scan", bad, "-o", str(out)], capsys)
    assert code == 2 and "--order-scan" in err and "Traceback" not in err and not out.exists()


def test_an_empty_report_folder_names_the_option_that_takes_it(tmp_path, capsys):
    frf = tmp_path / "frf.csv"
    f = np.logspace(1, 3, 50)
    h = 1.0 / (1 + 1j * f / 300.0)
    frf.write_text(
        "frequency_hz,real,imag\n"
        + "".join(f"{a},{b.real},{b.imag}\n" for a, b in zip(f, h, strict=True))
    )
    args = ["fit", str(frf), "--poles", "1", "--zeros", "0", "-o", str(tmp_path / "m.toml")]
    code, _, err = run([*args, "--report", ""], capsys)
    assert code == 2 and "--report results" in err and "--out" not in err
    (tmp_path / "a").write_text("")
    code, _, err = run([*args, "--report", str(tmp_path / "a")], capsys)
    assert code == 2 and "choose another --report" in err
    code, _, err = run([*args, "--report", str(tmp_path / "r")], capsys)  # the advice works
    assert code == 0, err
    assert (tmp_path / "r" / "fit.json").exists()


def test_a_fit_that_explains_none_of_the_data_is_refused(tmp_path, capsys):
    from stickslip._identify.workflow import synthetic_measurement

    d = synthetic_measurement(ss.paper_model(), np.logspace(1, 3.3, 400), noise=0.01, seed=1)
    frf = tmp_path / "frf.csv"
    rows = "".join(
        f"{f},{h.real},{h.imag}\n" for f, h in zip(d.frequency_hz, d.response, strict=True)
    )
    frf.write_text("frequency_hz,real,imag\n" + rows)
    out = tmp_path / "m.toml"
    code, _, err = run(["fit", str(frf), "--poles", "40", "--zeros", "0", "-o", str(out)], capsys)
    assert code == 2 and "misses the data" in err and "--order-scan 2:12" in err
    assert not out.exists()
    code, _, err = run(["fit", str(frf), "--poles", "6", "--zeros", "4", "-o", str(out)], capsys)
    assert code == 0, err
