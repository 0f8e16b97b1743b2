"""The conventions every command follows: help and defaults for every option, ``-`` for stdin and
stdout, ``--quiet``/``--verbose``, quiet on a broken pipe with the files written first, and outputs
created with the user's umask."""

import argparse
import io
import os
import re
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import stickslip as ss
from _helpers import run
from stickslip._cli.common import input_file, output_file, shown_default
from stickslip._cli.main import EXIT_BROKEN_PIPE, build_parser, command_parsers

STICKSLIP = Path(sys.executable).with_name("stickslip")
INVERT = ["invert", "--waveform", "sawtooth", "--frequency-hz", "200", "--amplitude", "50"]


def _options(parser):
    for name, sub in command_parsers(parser).items():
        for a in sub._actions:
            if not isinstance(a, argparse._HelpAction):
                yield name, sub, a


def test_every_option_has_help_and_shows_its_default():
    parser = build_parser()
    commands = command_parsers(parser)
    sub_action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert {c.dest for c in sub_action._choices_actions} == set(commands)
    assert all(c.help for c in sub_action._choices_actions)  # one line per command
    seen = 0
    for name, sub, a in _options(parser):
        flag = a.option_strings[-1] if a.option_strings else a.dest
        assert a.help and a.help.strip(), f"stickslip {name} {flag} has no help text"
        text = sub._get_formatter()._expand_help(a)
        shown = shown_default(a)
        if shown is not None:
            # the formatter's "(default: X)", and no second, hand-written default to go stale
            assert f"(default: {shown})" in text, f"stickslip {name} {flag}: {text!r}"
            assert len(re.findall("default", text, re.IGNORECASE)) == 1, (name, flag, text)
        if a.type is input_file:
            assert "(- for stdin)" in text
        if a.type is output_file:
            assert "(- for stdout)" in text
        seen += 1
    assert seen > 200
    # the rendered help of a command shows them (the formatter is the commands' own)
    fit = commands["fit"].format_help()
    assert "(default: rad/ms)" in fit and "--quiet" in fit and "--verbose" in fit
    assert "(default: -150:150)" in commands["invert"].format_help()


def test_quiet_and_verbose_on_every_command():
    parser = build_parser()
    for name, sub in command_parsers(parser).items():
        flags = {s for a in sub._actions for s in a.option_strings}
        assert {"-q", "--quiet", "-v", "--verbose"} <= flags, name


def test_quiet_verbose_and_where_they_go(capsys):
    code, out, err = run(["model"], capsys)
    assert code == 0 and "DC gain: 1.39995" in out and err == ""
    code, out, err = run(["model", "--quiet"], capsys)
    assert code == 0 and out == "" and err == ""
    code, out, err = run(["model", "-v", "--sample-rate-hz", "50000"], capsys)
    assert code == 0 and "DC gain" in out
    assert "stickslip model: settings: " in err and "sample_rate_hz=50000" in err
    assert re.search(r"finished in \d+\.\d\d s \(exit code 0\)", err)
    code, _, err = run(["model", "-q", "-v"], capsys)  # one or the other
    assert code == 2 and "not allowed with" in err
    code, out, err = run(["--quiet", "model"], capsys)  # they go after the command name
    assert code == 2 and out == "" and "--quiet goes after the command name" in err
    # --quiet keeps the errors
    code, out, err = run(["model", "--quiet", str(Path("no-such.toml"))], capsys)
    assert code == 2 and out == "" and "not found" in err and len(err.splitlines()) == 1


def test_dash_writes_the_csv_to_stdout_and_nothing_else(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run([*INVERT, "--cycles", "2", "-o", "-"], capsys)
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0] == "time_s,desired,input,simulated"
    data = np.array([row.split(",") for row in lines[1:]], dtype=float)
    assert data.shape[1] == 4 and np.allclose(np.diff(data[:, 0]), 1e-5)
    assert "wrote stdout" in err and "sidecar is not written" in err  # summary on stderr
    assert list(tmp_path.iterdir()) == []  # no sidecar, no temporary file
    # the same samples as a file
    code, _, err = run([*INVERT, "--cycles", "2", "-o", "d.csv"], capsys)
    assert code == 0 and (tmp_path / "d.csv").read_text() == out
    code, out, err = run([*INVERT, "--cycles", "2", "-o", "-", "--quiet"], capsys)
    assert code == 0 and out.startswith("time_s,") and err == ""


def test_dash_reads_stdin(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)

    def stdin(data: bytes) -> None:
        monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(data)))

    model = ss.paper_lower_order_model()
    ss.save_model(model, tmp_path / "m.toml")
    stdin((tmp_path / "m.toml").read_bytes())
    code, out, err = run(["model", "-"], capsys)
    assert code == 0 and f"DC gain: {model.dc_gain:.6g}" in out, err
    # a frequency response piped into fit, the model piped out: as from files
    f = np.geomspace(10, 1500, 120)
    frf = ss.FrequencyResponseData(f, model.frequency_response(f))
    ss.write_frequency_response(frf, tmp_path / "frf.csv")
    fit = ["fit", "--poles", "4", "--zeros", "2"]
    code, _, err = run([*fit, "frf.csv", "-o", "file.toml"], capsys)
    assert code == 0, err
    stdin((tmp_path / "frf.csv").read_bytes())
    code, out, err = run([*fit, "-", "-o", "-"], capsys)
    assert code == 0, err
    assert "fitted 4 poles" in err and "wrote stdout" in err  # the summary on stderr
    piped = ss.load_model(tmp_path / "file.toml")
    (tmp_path / "piped.toml").write_text(out)
    back = ss.load_model(tmp_path / "piped.toml")
    assert back.name == "fit of <stdin>" and piped.name == "fit of frf.csv"
    assert np.allclose(back.poles, piped.poles) and back.gain == pytest.approx(piped.gain)
    # a bad file on stdin is named as stdin, and its copy is gone
    stdin(b"frequency_hz,magnitude_db\n10,abc\n")
    code, _, err = run([*fit, "-", "-o", "x.toml"], capsys)
    assert code == 2 and "<stdin>" in err and ".stickslip-tmp" not in err
    assert len(err.strip().splitlines()) == 1
    # one input per run from stdin
    stdin(b"")
    code, _, err = run(["simulate", "-", "--model", "-", "-o", "y.csv"], capsys)
    assert code == 2 and "only one input can be read from stdin" in err
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == ["file.toml", "frf.csv", "m.toml", "piped.toml"]  # no copy of stdin


def test_stdin_to_stdout_through_simulate(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    t = np.arange(2000) / 20_000.0
    u = 10 * np.sin(2 * np.pi * 100 * t)
    text = "time_s,input\n" + "\n".join(
        f"{a!r},{b!r}" for a, b in zip(t.tolist(), u.tolist(), strict=True)
    )
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(text.encode())))
    code, out, err = run(["simulate", "-", "-o", "-", "-q"], capsys)
    assert code == 0 and err == ""
    data = np.loadtxt(io.StringIO(out), delimiter=",", skiprows=1)
    y = ss.simulate(ss.paper_model(), u, 20_000.0, hold="zoh").y
    assert np.allclose(data[:, 2], y, rtol=1e-8, atol=1e-12)
    assert list(tmp_path.iterdir()) == []


def test_excite_dash_skips_the_sidecar(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    args = ["excite", "--kind", "chirp", "--band-hz", "10:100", "--duration-s", "0.05"]
    code, out, err = run([*args, "-o", "-"], capsys)
    assert code == 0 and out.startswith("time_s,input\n")
    assert "JSON sidecar is not written" in err
    assert np.loadtxt(io.StringIO(out), delimiter=",", skiprows=1).shape == (1000, 2)
    assert list(tmp_path.iterdir()) == []


def test_a_closed_pipe_ends_quietly_with_the_files_written(tmp_path):
    # `stickslip fit ... | head -3`: the reader is gone before the summary is printed
    model = ss.paper_lower_order_model()
    f = np.geomspace(10, 1500, 120)
    ss.write_frequency_response(
        ss.FrequencyResponseData(f, model.frequency_response(f)), tmp_path / "frf.csv"
    )
    out = tmp_path / "m.toml"
    fit = ["fit", str(tmp_path / "frf.csv"), "--poles", "4", "--zeros", "2", "-o", str(out)]
    proc = subprocess.Popen(
        [str(STICKSLIP), *fit],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "nb")},
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # the pipe's reader quits at once
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == EXIT_BROKEN_PIPE == 141
    assert err == ""  # no traceback, no "Exception ignored"
    assert ss.load_model(out).order == 4  # written before anything was printed


def test_outputs_get_the_users_umask(tmp_path, capsys):
    old = os.umask(0o022)
    try:
        code, _, err = run([*INVERT, "--cycles", "1", "-o", str(tmp_path / "d.csv")], capsys)
        assert code == 0, err
        code, _, err = run(["model", "--export", str(tmp_path / "m.toml")], capsys)
        assert code == 0, err
    finally:
        os.umask(old)
    for name in ("d.csv", "d.json", "m.toml"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o644, name


def test_stdin_above_the_budget_is_refused_without_reading_it_whole(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("STICKSLIP_MEMORY_BUDGET", "1M")
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(b"0" * (3 << 20))))
    code, _, err = run(["model", "-"], capsys)
    assert code == 2 and "stdin holds more than 1 MiB" in err
    assert len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []  # the partial copy is gone


def test_a_pipe_closed_during_a_large_dash_output_exits_141(tmp_path):
    # 100 cycles (~2.7 MB) do not fit a pipe's buffer: the write meets the closed pipe
    args = [*INVERT, "--cycles", "100", "-o", "-"]
    proc = subprocess.Popen(
        [str(STICKSLIP), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path
    )
    assert proc.stdout is not None and proc.stderr is not None
    assert proc.stdout.read(100).startswith(b"time_s,")
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == EXIT_BROKEN_PIPE, err
    assert "Traceback" not in err and "wrote stdout" not in err


def test_fit_with_a_report_that_fails_writes_no_model(tmp_path, capsys, monkeypatch):
    from stickslip._errors import StickslipError
    from stickslip._identify import workflow

    model = ss.paper_lower_order_model()
    f = np.geomspace(10, 1500, 120)
    ss.write_frequency_response(
        ss.FrequencyResponseData(f, model.frequency_response(f)), tmp_path / "frf.csv"
    )

    def broken(*_a, **_k):
        raise StickslipError("the report could not be drawn")

    monkeypatch.setattr(workflow, "write_report", broken)
    fit = ["fit", str(tmp_path / "frf.csv"), "--poles", "4", "--zeros", "2"]
    code, _, err = run(
        [*fit, "-o", str(tmp_path / "m.toml"), "--report", str(tmp_path / "r")], capsys
    )
    assert code == 2 and "could not be drawn" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frf.csv"]  # neither model nor report


def test_stdin_that_cannot_be_copied_is_refused_in_one_line(tmp_path):
    import resource

    def small_files() -> None:  # a full disk, as far as the copy of stdin is concerned
        resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))

    proc = subprocess.run(
        [str(STICKSLIP), "model", "-"],
        input=b"# padding\n" * 2000,
        capture_output=True,
        cwd=tmp_path,
        preexec_fn=small_files,
        timeout=120,
    )
    err = proc.stderr.decode()
    assert proc.returncode == 2, err
    where = tmp_path.resolve()
    assert err.strip() == (
        f"stickslip model: error: cannot write a copy of stdin in {where}: file too large"
    )
    assert list(tmp_path.iterdir()) == []


CTRL_C_WHILE_LOADING = """
import builtins, os, signal, sys
real = builtins.__import__
def hook(name, *args, **kw):
    if name == "argparse":  # the first import of the command-line modules
        builtins.__import__ = real
        os.kill(os.getpid(), signal.SIGINT)
    return real(name, *args, **kw)
sys.argv = ["stickslip", "--version"]
from stickslip._cli import console
builtins.__import__ = hook
console()
"""


def test_ctrl_c_while_the_command_line_loads_is_one_line_and_130():
    proc = subprocess.run(
        [sys.executable, "-c", CTRL_C_WHILE_LOADING], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr == "stickslip: interrupted; nothing was written\n"
