"""Bad input over every command, as properties (issue 17, "How to make it stay fixed").

Whatever the input, a command

- exits 0 (1 for a move that did not settle) or 2, with no traceback;
- on exit 2 prints exactly one line on stderr, and leaves the folder as it was: no new file or
  folder, an existing output byte for byte the same;
- stays within a memory bound (the in-process runs under a small ``STICKSLIP_MEMORY_BUDGET``
  and an address-space limit; the size cases as subprocesses under ``RLIMIT_AS``).

The inputs: the cases of the hardening issues (``tests/_bad_inputs.py``, which
``scripts/classify_bad_inputs.py`` runs as subprocesses), and hypothesis strategies for numbers
given to options, model files, CSV files, iteration states and sweep journals. Examples are
few and derandomized, so CI is repeatable and fast.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import traceback
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from _bad_inputs import CASES, Case, model_text, records_csv, response_csv, snapshot
from stickslip._budget import ENV_VAR
from stickslip._cli.main import main

FUZZ = settings(
    max_examples=int(os.environ.get("STICKSLIP_FUZZ_EXAMPLES", "12")),
    derandomize=os.environ.get("STICKSLIP_FUZZ_EXAMPLES") is None,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
#: The budget of the in-process runs: sizes above it are refused before any allocation.
BUDGET = "256M"
#: Address space the in-process runs may add to the test process (MemoryError beyond).
HEADROOM = 3 * 2**30


@contextlib.contextmanager
def _address_space_limit(extra: int) -> Iterator[None]:
    """Limit this process's address space to what it uses now plus ``extra`` bytes."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    try:
        with open("/proc/self/statm") as f:
            now = int(f.read().split()[0]) * resource.getpagesize()
    except OSError:  # not Linux: the memory budget alone bounds the runs
        yield
        return
    limit = now + extra
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def _to_stderr(message, category, filename, lineno, file=None, line=None):  # type: ignore[no-untyped-def]
    sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def run_in(folder: Path, argv: list[str]) -> tuple[int, str, str]:
    """Run the CLI in-process in ``folder``: (exit code, stdout, stderr); an exception escaping
    ``main`` is printed as a traceback on stderr (code -1)."""
    out, err = io.StringIO(), io.StringIO()
    old_cwd = os.getcwd()
    old_env = os.environ.get(ENV_VAR)
    os.environ[ENV_VAR] = BUDGET
    os.chdir(folder)
    try:
        with (
            contextlib.redirect_stdout(out),
            contextlib.redirect_stderr(err),
            warnings.catch_warnings(),
        ):
            warnings.simplefilter("default")
            warnings.showwarning = _to_stderr
            with _address_space_limit(HEADROOM):
                try:
                    code = main(argv)
                except BaseException:  # what the property is about
                    traceback.print_exc(file=err)
                    code = -1
    finally:
        os.chdir(old_cwd)
        if old_env is None:
            os.environ.pop(ENV_VAR, None)
        else:
            os.environ[ENV_VAR] = old_env
    return code, out.getvalue(), err.getvalue()


def check_run(folder: Path, argv: list[str], *, allow_exit_1: bool = False) -> tuple[int, str]:
    """Run ``argv`` in ``folder`` and assert the properties; (exit code, stdout)."""
    before = snapshot(folder)
    code, out, err = run_in(folder, argv)
    where = f"stickslip {' '.join(argv)!r}"
    assert "Traceback" not in err, f"{where}: traceback\n{err}"
    assert code in ((0, 1, 2) if allow_exit_1 else (0, 2)), f"{where}: exit {code}\n{err}"
    if code == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1, f"{where}: {len(lines)} lines on stderr\n{err}"
        after = snapshot(folder)
        lock = [k for k in after if Path(k).name == ".stickslip-lock" and k in before]
        for k in lock:  # the lock file of a folder holds the pid of the last run
            after[k] = before[k]
        assert after == before, f"{where}: refused but changed {sorted(set(after) ^ set(before))}"
    return code, out


def fresh(setup: Callable[[Path], None] | None = None) -> Path:
    d = Path(tempfile.mkdtemp(prefix="stickslip-fuzz-"))
    if setup is not None:
        setup(d)
    return d


# ------------------------------------------------------------------ the issues' cases
#: Cases too slow or too large for an in-process run (they run in the classification script;
#: the size ones also below as subprocesses under a memory limit).
_SLOW = ("rows", "sweep", "design", "montecarlo", "move", "calibrate", "compare", "full disk")
#: the refusals of those that come before any work
_QUICK = ("sweep --frequencies-hz 0:", "sweep --frequency-scale", "sweep --duty 1e-320",
          "calibrate frequency 1e-320", "calibrate speed 1e308")  # fmt: skip
IN_PROCESS = [
    c
    for c in CASES
    if not c.slow and (not any(w in c.name for w in _SLOW) or c.name.startswith(_QUICK))
]


@pytest.mark.parametrize("case", IN_PROCESS, ids=[c.name for c in IN_PROCESS])
def test_issue_cases(case: Case):
    d = fresh(case.setup)
    try:
        code, _ = check_run(d, case.argv)
        if case.expect == "refuse":
            assert code == 2, f"{case.name}: expected a refusal"
        elif code == 0:
            why = case.check(d) if case.check is not None else None
            assert why is None, f"{case.name}: {why}"
    finally:
        shutil.rmtree(d, ignore_errors=True)


#: Size requests that must be refused before allocating, run as subprocesses under RLIMIT_AS.
SIZE_ARGV = [
    ["invert", "--waveform", "sawtooth", "--frequency-hz", "200", "--amplitude", "50",
     "--sample-rate-hz", "1e9", "-o", "o.csv"],
    ["excite", "--kind", "multisine", "--band-hz", "10:1000", "--periods", "1000000", "-o",
     "o.csv"],
    ["sweep", "--out", "D", "--frequencies-hz", "1:1e9:0.001", "--serial", "--no-progress"],
]  # fmt: skip


@pytest.mark.parametrize("argv", SIZE_ARGV, ids=[a[0] for a in SIZE_ARGV])
def test_sizes_refused_under_a_memory_limit(tmp_path, argv):
    limit = 1536 * 2**20

    def preexec() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    env = {k: v for k, v in os.environ.items() if k != ENV_VAR}
    p = subprocess.run(
        [sys.executable, "-m", "stickslip", *argv],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=preexec,
        env=env,
    )
    assert p.returncode == 2, p.stderr
    assert "memory budget" in p.stderr and p.stderr.count("\n") == 1, p.stderr
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ strategies
NASTY = ["nan", "NaN", "inf", "-inf", "1e308", "-1e308", "1e400", "1e-320", "0", "-0", "-1",
         "2.5", "1e9", "1e12", "abc", "", "0x10", "1_000", " 5", "5e", "--", "1:2",
         "-1e-300"]  # fmt: skip
numbers = st.one_of(
    st.sampled_from(NASTY),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(2**70), 2**70).map(str),
)
cheap_invert = ["invert", "--waveform", "sawtooth", "--frequency-hz", "200", "--amplitude", "20",
                "--cycles", "1", "--sample-rate-hz", "20000", "-o", "o.csv"]  # fmt: skip
cheap_export = ["export", "--waveform", "sawtooth", "--frequency-hz", "200", "--amplitude", "20",
                "--sample-rate-hz", "20000", "--ramp-periods", "2", "-o", "o.csv"]  # fmt: skip
cheap_excite = ["excite", "--kind", "chirp", "--band-hz", "10:1000", "--duration-s", "0.05",
                "-o", "o.csv"]  # fmt: skip
#: (base command line, files it needs, options that take a number)
NUMBER_OPTIONS: list[tuple[list[str], dict[str, str], list[str]]] = [
    (cheap_invert, {}, ["--frequency-hz", "--amplitude", "--duty", "--blend", "--cutoff-hz",
                        "--filter-order", "--sample-rate-hz", "--cycles", "--slew-rate"]),
    (cheap_export, {}, ["--frequency-tolerance", "--ramp-periods", "--dac-bits",
                        "--amplifier-gain", "--latency-samples", "--dac-lowpass-hz"]),
    (cheap_excite, {}, ["--duration-s", "--sample-rate-hz", "--margin", "--fade-s", "--seed"]),
    (["excite", "--kind", "multisine", "--band-hz", "100:1000", "--duration-s", "0.01", "-o",
      "o.csv"], {}, ["--periods", "--lines", "--crest-factor"]),
    (["simulate", "in.csv", "-o", "o.csv"], {"in.csv": "input"}, ["--noise", "--seed"]),
    (["estimate", "r.csv", "-o", "o.csv"], {"r.csv": "records"},
     ["--skip-s", "--nperseg", "--transient-periods", "--skip-rows"]),
    (["fit", "f.csv", "--poles", "4", "--zeros", "2", "-o", "o.toml"], {"f.csv": "response"},
     ["--poles", "--zeros", "--skip-rows"]),
    (["model"], {}, ["--sample-rate-hz"]),
    (["iterate", "--state", "S", "--init"], {},
     ["--frequency-hz", "--amplitude", "--duty", "--cutoff-hz", "--gain", "--sample-rate-hz"]),
    (["sweep", "--out", "D", "--methods", "dc-gain", "--serial", "--no-progress"], {},
     ["--frequencies-hz", "--threshold", "--amplitudes", "--duty", "--workers"]),
    (["montecarlo", "--out", "D", "--samples", "1", "--methods", "dc-gain", "--serial",
      "--no-progress"], {}, ["--samples", "--frequency-spread", "--damping-spread",
                             "--gain-spread", "--seed"]),
    (["move", "--to", "0.001", "--tolerance", "1e-4", "--out", "M"], {},
     ["--to", "--tolerance", "--sensor-rate-hz", "--max-time-s", "--trace-rate-hz"]),
    (["calibrate", "sp.csv", "-o", "o.toml"], {"sp.csv": "speeds"}, ["--max-evaluations"]),
    (["compare", "--methods", "dc-gain", "--out", "C"], {},
     ["--frequencies-hz", "--optimal-weight"]),
]  # fmt: skip
_FILES = {
    "input": lambda: "time_s,input\n" + "".join(f"{k / 2e4:.6g},{k % 7}\n" for k in range(64)),
    "records": lambda: records_csv(1024),
    "response": lambda: response_csv(60, 10.0, 3000.0),
    "speeds": lambda: "frequency_hz,method,speed\n80,dc-gain,0.18\n",
}
#: numbers that make a command run (slowly) rather than be refused, for the commands whose runs
#: take seconds: only values a parser or a check refuses are tried there
_SLOW_COMMANDS = {"sweep", "montecarlo", "move", "calibrate", "compare"}


def _refused_number(text: str) -> bool:
    try:
        v = float(text)
    except ValueError:
        return True
    return not (abs(v) < 1e300) or v <= 0 or v > 1e9


@given(
    which=st.integers(0, len(NUMBER_OPTIONS) - 1),
    pick=st.integers(0, 100),
    value=numbers,
    force=st.booleans(),
)
@FUZZ
def test_number_options(which, pick, value, force):
    base, files, options = NUMBER_OPTIONS[which]
    option = options[pick % len(options)]
    if base[0] in _SLOW_COMMANDS and not _refused_number(value):
        value = "nan"
    d = fresh()
    try:
        for name, kind in files.items():
            (d / name).write_text(_FILES[kind]())
        (d / "o.csv").write_text("an existing output\n")  # must survive a refusal
        argv = [*base, f"{option}={value}", *(["--force"] if force else [])]
        check_run(d, argv, allow_exit_1=base[0] == "move")
    finally:
        shutil.rmtree(d, ignore_errors=True)


# model files
roots = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=2, max_size=2),
    st.sampled_from(["x", True, [1.0], []]),
)


def _toml_value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return (
            "nan" if v != v else ("inf" if v == float("inf") else "-inf" if v < -1e308 else repr(v))
        )
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return str(v)


@given(
    gain=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(["x", 0])),
    zeros=st.lists(roots, max_size=4),
    poles=st.lists(roots, max_size=6),
    s_unit=st.sampled_from(["rad/ms", "rad/s", "rad/us", "Hz", 3]),
    garbage=st.sampled_from(["", "[model\n", "extra = 1\n", "\x00", "[other]\nx = 1\n"]),
)
@FUZZ
def test_model_files(gain, zeros, poles, s_unit, garbage):
    text = (
        f"[model]\ns_unit = {_toml_value(s_unit)}\ngain = {_toml_value(gain)}\n"
        f"zeros = {_toml_value(zeros)}\npoles = {_toml_value(poles)}\n{garbage}"
    )
    d = fresh()
    try:
        (d / "m.toml").write_text(text)
        check_run(d, ["model", "m.toml"])
    finally:
        shutil.rmtree(d, ignore_errors=True)


def test_model_file_edge_values():
    """Overflowing numbers in a model file used by a command that samples (not only shown)."""
    for text in (model_text(gain=1e300), model_text(p5=-1e-200), model_text(p5=1e5)):
        d = fresh()
        try:
            (d / "m.toml").write_text(text)
            code, _ = check_run(d, [*cheap_invert, "--model", "m.toml"])
            assert code == 2
        finally:
            shutil.rmtree(d, ignore_errors=True)


# CSV files
cells = st.one_of(st.sampled_from(NASTY), st.floats(allow_nan=True).map(repr), st.just("1"))
csv_text = st.one_of(
    st.builds(
        lambda header, rows: header + "\n" + "\n".join(",".join(r) for r in rows),
        st.sampled_from(["time_s,input", "time_s,input,output", "frequency_hz,magnitude_db,"
                         "phase_deg", "frequency_hz,method,speed", "position", "a;b", ""]),
        st.lists(st.lists(cells, min_size=1, max_size=4), max_size=12),
    ),
    st.binary(max_size=200).map(lambda b: b.decode("latin-1")),
)  # fmt: skip
CSV_COMMANDS = [
    ["simulate", "x.csv", "-o", "o.csv"],
    ["estimate", "x.csv", "-o", "o.csv"],
    ["fit", "x.csv", "--poles", "2", "--zeros", "0", "-o", "o.toml"],
    ["invert", "--waveform", "csv", "--waveform-file", "x.csv", "--frequency-hz", "200",
     "--amplitude", "20", "--cycles", "1", "--sample-rate-hz", "20000", "-o", "o.csv"],
    ["calibrate", "x.csv", "-o", "o.toml", "--max-evaluations", "1"],
]  # fmt: skip


@given(text=csv_text, which=st.integers(0, len(CSV_COMMANDS) - 1))
@FUZZ
def test_csv_files(text, which):
    d = fresh()
    try:
        (d / "x.csv").write_bytes(text.encode("utf-8", errors="surrogateescape"))
        (d / "o.csv").write_text("an existing output\n")
        check_run(d, CSV_COMMANDS[which])
    finally:
        shutil.rmtree(d, ignore_errors=True)


# iteration states and sweep journals
json_values = st.one_of(
    st.none(),
    st.booleans(),
    st.sampled_from([0, -1, 7, 2**40, 1e308, -1e-300, "x", "", [], {}, [1, 2], {"re": []}]),
    st.floats(allow_nan=True, allow_infinity=True),
)


@pytest.fixture(scope="module")
def iteration_folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("state")
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["iterate", "--state", str(d / "S"), "--init"]) == 0
    return d


@given(key=st.integers(0, 100), value=json_values, nested=st.booleans())
@FUZZ
def test_iteration_states(iteration_folder, key, value, nested):
    state = json.loads((iteration_folder / "S" / "state.json").read_text())
    keys = sorted(state)
    k = keys[key % len(keys)]
    if nested and isinstance(state[k], dict) and state[k]:
        sub = sorted(state[k])
        state[k][sub[key % len(sub)]] = value
    elif nested and isinstance(state[k], list) and state[k]:
        state[k][0] = value
    else:
        state[k] = value
    d = fresh()
    try:
        shutil.copytree(iteration_folder / "S", d / "S")
        (d / "S" / "state.json").write_text(json.dumps(state))
        (d / "y.csv").write_text("time_s,output\n0,0\n1e-5,0\n")
        check_run(d, ["iterate", "--state", "S", "--measured", "y.csv"])
    finally:
        shutil.rmtree(d, ignore_errors=True)


@pytest.fixture(scope="module")
def sweep_folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    argv = ["sweep", "--out", str(d / "D"), "--frequencies-hz", "100", "--methods", "dc-gain",
            "--serial", "--no-progress"]  # fmt: skip
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        assert main(argv) == 0
    return d


def _edit_journal(lines: list[dict], key: int, value: object, drop: bool) -> None:
    line = lines[0]
    target = line.get("result") if isinstance(line.get("result"), dict) else line
    keys = sorted(target)
    k = keys[key % len(keys)]
    if drop:
        del target[k]
    else:
        target[k] = value


@given(key=st.integers(0, 100), value=json_values, drop=st.booleans())
@FUZZ
def test_sweep_journals(sweep_folder, key, value, drop):
    journal = sweep_folder / "D" / "results.jsonl"
    lines = [json.loads(x) for x in journal.read_text().splitlines() if x.strip()]
    _edit_journal(lines, key, value, drop)
    d = fresh()
    try:
        shutil.copytree(sweep_folder / "D", d / "D")
        (d / "D" / "results.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines))
        check_run(d, ["sweep", "--resume", "D", "--serial", "--no-progress"])
    finally:
        shutil.rmtree(d, ignore_errors=True)
