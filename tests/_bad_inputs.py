"""The bad and edge inputs of the hardening issues (17, and 18 item 7), as data.

Each :class:`Case` is a command line run in a fresh folder after its ``setup`` wrote the files
it needs there; :func:`classify` names what happened. ``scripts/classify_bad_inputs.py`` runs
every case as a subprocess under a memory limit and a timeout and prints the counts per class;
``tests/test_fuzz.py`` runs them (and generated variants) in-process.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: What a run can be.
CLASSES = (
    "clean refusal",
    "correct run",
    "traceback",
    "hang or memory blow-up",
    "refusal that left files",
    "refusal buried in warnings",
    "silently wrong",
)

INVERT = ["invert", "--waveform", "sawtooth", "--frequency-hz", "200", "--amplitude", "50"]
EXPORT = ["export", "--waveform", "sawtooth", "--frequency-hz", "200", "--amplitude", "50"]

PAPER_MODEL = """[model]
s_unit = "rad/ms"
gain = {gain}
zeros = [[-0.1184, 2.9233], [-0.1184, -2.9233], -94.248, -94.248]
poles = [[-0.1209, 2.8495], [-0.1209, -2.8495], [-0.1097, 3.1888], [-0.1097, -3.1888],
         {p5}, -11.938]
"""


def model_text(gain: float = 0.2173, p5: float = -11.938) -> str:
    return PAPER_MODEL.format(gain=repr(gain), p5=repr(p5))


def many_pole_model(n: int) -> str:
    poles = ", ".join(repr(-1.0 - 0.01 * k) for k in range(n))
    return f'[model]\ns_unit = "rad/ms"\ngain = 1.0\nzeros = []\npoles = [{poles}]\n'


def device_text(**device: object) -> str:
    d = {
        "kind": '"disk"',
        "inertia_kg_m2": "1.4447e-05",
        "contact_radius_m": "0.027",
        "mass_kg": "0.034",
        "preload_n": "0.0",
        "n_actuators": "3",
    }
    d.update({k: str(v) for k, v in device.items() if not k.startswith("drive_")})
    drive = {k[6:]: v for k, v in device.items() if k.startswith("drive_")}
    text = "[device]\n" + "".join(f"{k} = {v}\n" for k, v in d.items())
    text += '[friction]\nmodel = "coulomb"\nmu_static = 0.64\nmu_kinetic = 0.2\n'
    text += "[drive]\nduty = 0.915\n" + "".join(f"{k} = {v}\n" for k, v in drive.items())
    return text


def write(name: str, text: str | bytes) -> Callable[[Path], None]:
    def setup(d: Path) -> None:
        p = d / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(text, bytes):
            p.write_bytes(text)
        else:
            p.write_text(text)

    return setup


def waveform_csv(rows: int, header: bool = True) -> str:
    y = np.linspace(0.0, 1.0, rows, endpoint=False)
    return ("position\n" if header else "") + "\n".join(f"{v:.9g}" for v in y) + "\n"


def response_csv(rows: int, lo_hz: float = 1.0, hi_hz: float = 5000.0) -> str:
    from stickslip import paper_model

    f = np.geomspace(lo_hz, hi_hz, rows)
    h = paper_model().frequency_response(f)
    arr = np.column_stack([f, 20 * np.log10(np.abs(h)), np.degrees(np.unwrap(np.angle(h)))])
    lines = "\n".join(f"{a:.9g},{b:.9g},{c:.9g}" for a, b, c in arr)
    return "frequency_hz,magnitude_db,phase_deg\n" + lines + "\n"


def input_csv(samples: int = 500, fs: float = 100_000.0) -> str:
    t = np.arange(samples) / fs
    u = 50 * np.sin(2 * np.pi * 200 * t)
    rows = "\n".join(f"{a:.9g},{b:.9g}" for a, b in zip(t, u, strict=True))
    return "time_s,input\n" + rows + "\n"


def records_csv(samples: int = 4000, fs: float = 20_000.0) -> str:
    rng = np.random.default_rng(0)
    t = np.arange(samples) / fs
    u = rng.normal(size=samples)
    y = np.convolve(u, [0.5, 0.3, 0.2])[:samples]
    rows = "\n".join(f"{a:.9g},{b:.9g},{c:.9g}" for a, b, c in zip(t, u, y, strict=True))
    return "time_s,input,output\n" + rows + "\n"


SPEEDS = "frequency_hz,method,speed,relation\n80,dc-gain,0.18,=\n180,inverse,0.42,=\n"


def iteration_state(edit: Callable[[dict], None]) -> Callable[[Path], None]:
    """An iteration state made by ``iterate --init`` (in-process), then hand-edited."""

    def setup(d: Path) -> None:
        import contextlib
        import io

        from stickslip._cli.main import main

        with contextlib.redirect_stdout(io.StringIO()):
            assert main(["iterate", "--state", str(d / "S"), "--init"]) == 0
        p = d / "S" / "state.json"
        state = json.loads(p.read_text())
        edit(state)
        p.write_text(json.dumps(state))

    return setup


def _set(key: str, value: object) -> Callable[[dict], None]:
    def edit(s: dict) -> None:
        s[key] = value

    return edit


def _cut_input(s: dict) -> None:
    s["inputs"][0]["re"] = s["inputs"][0]["re"][:3]


def _nan_input(s: dict) -> None:
    s["inputs"][0]["re"][1] = float("nan")


def sweep_journal(edit: Callable[[list[dict]], None]) -> Callable[[Path], None]:
    """A finished one-point sweep folder ``D`` (in-process), its journal lines edited."""

    def setup(d: Path) -> None:
        import contextlib
        import io

        from stickslip._cli.main import main

        argv = ["sweep", "--out", str(d / "D"), "--frequencies-hz", "100", "--methods",
                "dc-gain", "--serial", "--no-progress"]  # fmt: skip
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            assert main(argv) == 0
        p = d / "D" / "results.jsonl"
        lines = [json.loads(x) for x in p.read_text().splitlines() if x.strip()]
        edit(lines)
        p.write_text("".join(json.dumps(x) + "\n" for x in lines))
        for name in ("speed.csv", "speed.png", "sweep.json"):
            (d / "D" / name).unlink(missing_ok=True)

    return setup


def _drop_speed(lines: list[dict]) -> None:
    for x in lines:
        x.get("result", x).pop("speed", None)


def _nan_speed(lines: list[dict]) -> None:
    for x in lines:
        r = x.get("result", x)
        if "speed" in r:
            r["speed"] = float("nan")


def _chain(*setups: Callable[[Path], None]) -> Callable[[Path], None]:
    def setup(d: Path) -> None:
        for s in setups:
            s(d)

    return setup


def _no_nan_numbers(d: Path) -> str | None:
    """A written output must not hold NaN or inf as a number."""
    for p in d.rglob("*"):
        if p.is_file() and p.suffix in (".csv", ".json", ".toml", ".jsonl"):
            text = p.read_text(errors="replace")
            if re.search(r"(?<![A-Za-z_])(nan|NaN|-?inf|-?Infinity)(?![A-Za-z_])", text):
                return f"{p.name} holds a NaN or inf number"
    return None


def _input_within(limit: float, name: str) -> Callable[[Path], str | None]:
    def check(d: Path) -> str | None:
        p = next(d.rglob(name), None)
        if p is None:
            return None
        data = np.genfromtxt(p, delimiter=",", names=True)
        peak = float(np.max(np.abs(data["input"])))
        return None if peak <= limit * (1 + 1e-9) else f"input peaks at {peak:.6g} V"

    return check


def _evaluations_at_most(n: int) -> Callable[[Path, str], str | None]:
    def check(out: str) -> str | None:
        m = re.search(r"after (\d+) evaluations", out)
        if m and int(m.group(1)) > n:
            return f"ran {m.group(1)} evaluations"
        return None

    return check  # type: ignore[return-value]


def _headerless_kept(d: Path) -> str | None:
    from stickslip._waveform.waveform import Samples

    s = Samples.from_csv(d / "w.csv")
    n = len(np.asarray(s.y)) if hasattr(s, "y") else None
    return None if n in (None, 100) else f"read {n} of 100 samples"


@dataclass(frozen=True)
class Case:
    name: str
    argv: list[str]
    setup: Callable[[Path], None] | None = None
    #: "refuse": only a clean refusal is right; "either": a clean refusal or a correct run
    expect: str = "either"
    #: a check of the folder after a run that exited 0 (a message when the result is wrong)
    check: Callable[[Path], str | None] | None = _no_nan_numbers
    #: a check of stdout after a run that exited 0
    check_out: Callable[[str], str | None] | None = None
    #: limit the size of files written (bytes): a full disk
    fsize: int | None = None
    issue: str = "17"
    slow: bool = field(default=False)


def _cases() -> list[Case]:
    c: list[Case] = []
    add = c.append
    o = ["-o", "o.csv"]
    # 1. sizes and extreme numbers
    for extra in (["--sample-rate-hz", "1e12"], ["--sample-rate-hz", "1e9"],
                  ["--cycles", "1000000000"], ["--frequency-hz", "0.001"],
                  ["--method", "preview", "--preview-s", "1e9"], ["--frequency-hz", "1e308"],
                  ["--cutoff-hz", "1e308"], ["--amplitude", "1e308"],
                  ["--filter-order", "1000000"], ["--sample-rate-hz", "nan"]):  # fmt: skip
        add(Case("invert " + " ".join(extra), [*INVERT, *o, *extra], expect="refuse"))
    add(Case("invert --duty 1e-300", [*INVERT, *o, "--duty", "1e-300"]))
    add(Case("excite --duration-s 1e9",
             ["excite", "--kind", "chirp", "--band-hz", "10:1000", "--duration-s", "1e9", *o],
             expect="refuse"))  # fmt: skip
    add(Case("excite multisine --periods 1e6",
             ["excite", "--kind", "multisine", "--band-hz", "10:1000", "--periods", "1000000",
              *o], expect="refuse"))  # fmt: skip
    add(Case("excite --sample-rate-hz 1e12",
             ["excite", "--kind", "noise", "--band-hz", "10:1000", "--sample-rate-hz", "1e12",
              *o], expect="refuse"))  # fmt: skip
    add(Case("excite --band-hz 1e-300:1",
             ["excite", "--kind", "log-multisine", "--band-hz", "1e-300:1", *o]))  # fmt: skip
    add(Case("simulate --true-actuator --periods 1e6",
             ["simulate", "in.csv", "--true-actuator", "paper", "--periods", "1000000", *o],
             setup=write("in.csv", input_csv()), expect="refuse"))  # fmt: skip
    add(Case("calibrate 0.01 Hz speeds", ["calibrate", "sp.csv", "-o", "d.toml"],
             setup=write("sp.csv", "frequency_hz,method,speed\n0.01,dc-gain,0.1\n"),
             expect="refuse"))  # fmt: skip
    add(Case("export --sample-rate-hz 1e9", [*EXPORT, *o, "--sample-rate-hz", "1e9"],
             expect="refuse"))  # fmt: skip
    add(Case("export --frequency-hz 0.001", [*EXPORT[:3], "0.001", *EXPORT[4:], *o],
             expect="refuse"))  # fmt: skip
    add(Case("export --ramp-periods 1e12", [*EXPORT, *o, "--ramp-periods", "1e12"],
             expect="refuse"))  # fmt: skip
    add(Case("compare --frequencies-hz 0.001",
             ["compare", "--frequencies-hz", "0.001", "--methods", "dc-gain", "--out", "C"],
             expect="refuse"))  # fmt: skip
    add(Case("compare --frequencies-hz 1e308",
             ["compare", "--frequencies-hz", "1e308", "--methods", "dc-gain", "--out", "C"],
             expect="refuse"))  # fmt: skip
    add(
        Case(
            "iterate --init --sample-rate-hz 1e12",
            ["iterate", "--state", "S", "--init", "--sample-rate-hz", "1e12"],
            expect="refuse",
        )
    )
    add(
        Case(
            "iterate --init --frequency-hz 0.001",
            ["iterate", "--state", "S", "--init", "--frequency-hz", "0.001"],
            expect="refuse",
        )
    )
    add(Case("sweep --frequencies-hz 0.001",
             ["sweep", "--out", "D", "--frequencies-hz", "0.001", "--methods", "dc-gain",
              "--serial", "--no-progress"], expect="refuse"))  # fmt: skip
    add(Case("design --frequencies-hz 0.001",
             ["design", "--frequencies-hz", "0.001", "--methods", "dc-gain", "--serial",
              "--no-progress"], expect="refuse"))  # fmt: skip
    add(Case("move --frequency-hz 0.001",
             ["move", "--to", "0.01", "--tolerance", "1e-4", "--frequency-hz", "0.001",
              "--out", "M"], expect="refuse"))  # fmt: skip
    add(Case("move --sensor-rate-hz 1e12",
             ["move", "--to", "0.01", "--tolerance", "1e-4", "--frequency-hz", "100",
              "--sensor-rate-hz", "1e12", "--out", "M"], expect="refuse"))  # fmt: skip
    add(Case("move --max-time-s 1e12",
             ["move", "--to", "1e6", "--tolerance", "1e-4", "--frequency-hz", "100",
              "--max-time-s", "1e12", "--out", "M"], expect="refuse"))  # fmt: skip
    add(Case("montecarlo --frequencies-hz 0.001",
             ["montecarlo", "--out", "MC", "--frequencies-hz", "0.001", "--samples", "2",
              "--serial", "--no-progress"], expect="refuse"))  # fmt: skip
    add(Case("montecarlo --samples 1e9",
             ["montecarlo", "--out", "MC", "--samples", "1000000000", "--serial",
              "--no-progress"], expect="refuse"))  # fmt: skip
    add(Case("model --sample-rate-hz 1e308", ["model", "--sample-rate-hz", "1e308"]))
    add(Case("estimate --nperseg 1e9", ["estimate", "r.csv", "-o", "f.csv", "--nperseg",
             "1000000000"], setup=write("r.csv", records_csv()), expect="refuse"))  # fmt: skip
    # 2. models whose numbers overflow
    for label, text in (("gain 1e300", model_text(gain=1e300)),
                        ("pole 1e200", model_text(p5=-1e200)),
                        ("pole 1e-200", model_text(p5=-1e-200)),
                        ("gain 1e-300", model_text(gain=1e-300)),
                        ("400 poles", many_pole_model(400))):  # fmt: skip
        setup = write("m.toml", text)
        add(Case(f"model file {label}", ["model", "m.toml"], setup=setup, expect="refuse"))
        add(Case(f"invert --model ({label})", [*INVERT, *o, "--model", "m.toml"], setup=setup,
                 expect="refuse"))  # fmt: skip
        if label != "400 poles":
            add(Case(f"compare --model ({label})",
                     ["compare", "--model", "m.toml", "--methods", "dc-gain",
                      "--frequencies-hz", "100", "--out", "C"], setup=setup,
                     expect="refuse"))  # fmt: skip
            add(Case(f"iterate --init --model ({label})",
                     ["iterate", "--state", "S", "--init", "--model", "m.toml"], setup=setup,
                     expect="refuse"))  # fmt: skip
    actuator = model_text(gain=1e300).replace("[model]", "[[actuator]]")
    add(Case("device actuator gain 1e300",
             ["sweep", "--out", "D", "--device", "d.toml", "--frequencies-hz", "100",
              "--methods", "dc-gain", "--serial", "--no-progress"],
             setup=write("d.toml", device_text(n_actuators=1) + actuator),
             expect="refuse"))  # fmt: skip
    # 3. writing outputs
    add(Case("invert to a full disk", [*INVERT, *o], fsize=20_000))
    add(Case("invert -o an existing folder --force", [*INVERT, "-o", "o.csv", "--force"],
             setup=lambda d: (d / "o.csv").mkdir(), expect="refuse"))  # fmt: skip
    add(Case("invert -o ''", [*INVERT, "-o", ""], expect="refuse"))
    add(Case("invert -o into a missing folder", [*INVERT, "-o", "no/such/o.csv"],
             expect="refuse"))  # fmt: skip
    add(Case("simulate -o an existing folder", ["simulate", "in.csv", "-o", "x", "--force"],
             setup=_chain(write("in.csv", input_csv()), lambda d: (d / "x").mkdir()),
             expect="refuse"))  # fmt: skip
    # 4. refused, but something left behind
    add(Case("sweep --frequencies-hz 0", ["sweep", "--out", "D", "--frequencies-hz", "0"],
             expect="refuse"))  # fmt: skip
    add(Case("sweep --methods bogus", ["sweep", "--out", "D", "--methods", "bogus"],
             expect="refuse"))  # fmt: skip
    add(
        Case(
            "montecarlo --frequency-spread 7",
            ["montecarlo", "--out", "MC", "--frequency-spread", "7"],
            expect="refuse",
        )
    )
    add(Case("design --frequencies-hz 0", ["design", "--out", "X", "--frequencies-hz", "0"],
             expect="refuse"))  # fmt: skip
    add(Case("fit --report with bad data", ["fit", "bad.csv", "--poles", "6", "--zeros", "4",
             "-o", "m.toml", "--report", "R"], setup=write("bad.csv", "x,y\n1,2\n"),
             expect="refuse"))  # fmt: skip
    add(
        Case(
            "iterate --init --cutoff-hz 1e308",
            ["iterate", "--state", "S", "--init", "--cutoff-hz", "1e308"],
            expect="refuse",
        )
    )
    # 5. files that are not what they claim
    binary = bytes(range(256)) * 8
    add(Case("invert --waveform-file binary",
             [*INVERT[:2], "csv", *INVERT[3:], *o, "--waveform-file", "w.csv"],
             setup=write("w.csv", binary), expect="refuse"))  # fmt: skip
    add(Case("calibrate binary speeds", ["calibrate", "sp.csv", "-o", "d.toml"],
             setup=write("sp.csv", binary), expect="refuse"))  # fmt: skip
    add(Case("fit binary response", ["fit", "f.csv", "--poles", "6", "--zeros", "4", "-o",
             "m.toml"], setup=write("f.csv", binary), expect="refuse"))  # fmt: skip
    add(Case("simulate binary input", ["simulate", "in.csv", *o],
             setup=write("in.csv", binary), expect="refuse"))  # fmt: skip
    for label, edit in (("n_samples 0", _set("n_samples", 0)),
                        ("n_samples -5", _set("n_samples", -5)),
                        ("sample rate 0", _set("sample_rate_hz", 0.0)),
                        ("sample rate NaN", _set("sample_rate_hz", float("nan"))),
                        ("inputs []", _set("inputs", [])),
                        ("inputs cut", _cut_input),
                        ("NaN in inputs", _nan_input),
                        ("garbage model text", _set("model_text", "garbage = [")),
                        ("band beyond harmonics", _set("band", 100000)),
                        ("settings a list", _set("settings", [1, 2])),
                        ("period_s a string", _set("period_s", "x"))):  # fmt: skip
        add(Case(f"iterate --state ({label})",
                 ["iterate", "--state", "S", "--measured", "y.csv"],
                 setup=_chain(iteration_state(edit), write("y.csv", "time_s,output\n0,0\n")),
                 expect="refuse"))  # fmt: skip
    add(Case("sweep --resume journal without speed", ["sweep", "--resume", "D", "--serial",
             "--no-progress"], setup=sweep_journal(_drop_speed), expect="refuse"))  # fmt: skip
    add(Case("sweep --resume journal with NaN speed", ["sweep", "--resume", "D", "--serial",
             "--no-progress"], setup=sweep_journal(_nan_speed), expect="refuse"))  # fmt: skip
    add(Case("fit two grids", ["fit", "a.csv", "b.csv", "--poles", "6", "--zeros", "4", "-o",
             "m.toml"], setup=_chain(write("a.csv", response_csv(200)),
                                     write("b.csv", response_csv(150))),
             expect="refuse"))  # fmt: skip
    # 6. option parsing inside commands
    fit = ["fit", "f.csv", "--poles", "6", "--zeros", "4", "-o", "m.toml"]
    fsetup = write("f.csv", response_csv(200))
    add(Case("fit --order-scan a:b", [*fit, "--order-scan", "a:b"], setup=fsetup,
             expect="refuse"))  # fmt: skip
    add(Case("fit --order-scan 5", [*fit, "--order-scan", "5"], setup=fsetup, expect="refuse"))
    add(Case("fit --order-scan 5:2", [*fit, "--order-scan", "5:2"], setup=fsetup,
             expect="refuse"))  # fmt: skip
    for v in ("nan", "inf"):
        add(Case(f"estimate --skip-s {v}", ["estimate", "r.csv", "-o", "f.csv", "--skip-s", v],
                 setup=write("r.csv", records_csv()), expect="refuse"))  # fmt: skip
    add(Case("simulate --seed -1", ["simulate", "in.csv", *o, "--seed", "-1"],
             setup=write("in.csv", input_csv())))  # fmt: skip
    add(Case("compare --methods ''", ["compare", "--methods", "", "--out", "C"],
             expect="refuse"))  # fmt: skip
    add(Case("fit --poles 1000000", ["fit", "f.csv", "--poles", "1000000", "--zeros", "4",
             "-o", "m.toml"], setup=fsetup, expect="refuse"))  # fmt: skip
    add(Case("fit --zeros -3", ["fit", "f.csv", "--poles", "6", "--zeros", "-3", "-o",
             "m.toml"], setup=fsetup, expect="refuse"))  # fmt: skip
    add(Case("excite --margin nan", ["excite", "--kind", "chirp", "--band-hz", "10:1000",
             "--margin", "nan", *o], expect="refuse"))  # fmt: skip
    add(Case("excite --fade-s 1e308", ["excite", "--kind", "chirp", "--band-hz", "10:1000",
             "--fade-s", "1e308", *o], expect="refuse"))  # fmt: skip
    add(Case("export --frequency-tolerance nan", [*EXPORT, *o, "--frequency-tolerance", "nan"],
             expect="refuse"))  # fmt: skip
    add(Case("invert hybrid --blend nan", [*INVERT[:2], "hybrid", *INVERT[3:], *o, "--blend",
             "nan"], expect="refuse"))  # fmt: skip
    add(Case("export --latency-samples -5", [*EXPORT, *o, "--latency-samples", "-5"],
             expect="refuse"))  # fmt: skip
    # found by the property tests (tests/test_fuzz.py) and the token grid run once over every
    # option: overflow in a command's own arithmetic
    for extra in (["--ramp-periods", "1e308"], ["--amplifier-gain", "1e-308"],
                  ["--dac-lowpass-hz", "1e308"]):  # fmt: skip
        add(Case("export " + " ".join(extra), [*EXPORT, *o, *extra], expect="refuse"))
    add(Case("estimate --skip-s 1e308", ["estimate", "r.csv", "-o", "f.csv", "--skip-s",
             "1e308"], setup=write("r.csv", records_csv()), expect="refuse"))  # fmt: skip
    add(Case("model --sample-rate-hz 1e-308", ["model", "--sample-rate-hz", "1e-308"],
             expect="refuse"))  # fmt: skip
    add(Case("calibrate speed 1e308", ["calibrate", "sp.csv", "-o", "d.toml"],
             setup=write("sp.csv", "frequency_hz,method,speed\n80,dc-gain,1e308\n"),
             expect="refuse"))  # fmt: skip
    add(Case("calibrate frequency 1e-320", ["calibrate", "sp.csv", "-o", "d.toml"],
             setup=write("sp.csv", "frequency_hz,method,speed\n1e-320,dc-gain,0.1\n"),
             expect="refuse"))  # fmt: skip
    for extra in (["--frequencies-hz", "0:1e308:1e-300"], ["--frequency-scale", "1e308"],
                  ["--duty", "1e-320"], ["--amplitudes", "1:1e308"]):  # fmt: skip
        add(Case("sweep " + " ".join(extra), ["sweep", "--out", "D", "--methods", "dc-gain",
                 "--serial", "--no-progress", *extra], expect="refuse"))  # fmt: skip
    add(Case("fit --fixed-zeros 1e308", [*fit, "--fixed-zeros", "1e308"], setup=fsetup,
             expect="refuse"))  # fmt: skip
    # 7. refusals drowned in warnings
    add(Case("calibrate 1e6 Hz speeds", ["calibrate", "sp.csv", "-o", "d.toml"],
             setup=write("sp.csv", "frequency_hz,method,speed\n1e6,dc-gain,0.1\n"),
             expect="refuse"))  # fmt: skip
    add(Case("calibrate --free bogus", ["calibrate", "sp.csv", "-o", "d.toml", "--free",
             "bogus"], setup=write("sp.csv", SPEEDS), expect="refuse"))  # fmt: skip
    # 8. slow where it should not be
    for rows in (10_000, 100_000, 2_000_000):
        add(Case(f"invert csv waveform {rows} rows",
                 [*INVERT[:2], "csv", *INVERT[3:], *o, "--waveform-file", "w.csv"],
                 setup=write("w.csv", waveform_csv(rows)), slow=rows > 100_000))  # fmt: skip
    add(Case("fit 2 000 000 rows", fit, setup=write("f.csv", response_csv(2_000_000)),
             slow=True))  # fmt: skip
    add(Case("fit --order-scan 2:1000", [*fit, "--order-scan", "2:1000"], setup=fsetup,
             expect="refuse"))  # fmt: skip
    # issue 18 item 7: silently wrong results
    sw = ["--frequencies-hz", "100", "--methods", "dc-gain", "--serial", "--no-progress"]
    add(Case("sweep device mass_kg 1e308", ["sweep", "--out", "D", "--device", "d.toml", *sw],
             setup=write("d.toml", device_text(mass_kg="1e308")), issue="18.7"))  # fmt: skip
    add(Case("design device mass_kg 1e308",
             ["design", "--out", "X", "--device", "d.toml", *sw],
             setup=write("d.toml", device_text(mass_kg="1e308")), issue="18.7"))  # fmt: skip
    add(Case("device n_actuators 2.5", ["sweep", "--out", "D", "--device", "d.toml", *sw],
             setup=write("d.toml", device_text(n_actuators="2.5")), expect="refuse",
             issue="18.7"))  # fmt: skip
    add(Case("device [drive] amplitude = true",
             ["sweep", "--out", "D", "--device", "d.toml", *sw],
             setup=write("d.toml", device_text(drive_amplitude="true")), expect="refuse",
             issue="18.7"))  # fmt: skip
    add(Case("device substeps 1e9", ["sweep", "--out", "D", "--device", "d.toml", *sw],
             setup=write("d.toml", device_text(drive_substeps="1000000000")), expect="refuse",
             issue="18.7"))  # fmt: skip
    add(Case("simulate --noise 1e308", ["simulate", "in.csv", *o, "--noise", "1e308"],
             setup=write("in.csv", input_csv()), issue="18.7"))  # fmt: skip
    add(Case("invert headerless waveform",
             [*INVERT[:2], "csv", *INVERT[3:], *o, "--waveform-file", "w.csv"],
             setup=write("w.csv", waveform_csv(100, header=False)), check=_headerless_kept,
             issue="18.7"))  # fmt: skip
    add(Case("calibrate --max-evaluations 2",
             ["calibrate", "sp.csv", "-o", "d.toml", "--max-evaluations", "2"],
             setup=write("sp.csv", SPEEDS), check_out=_evaluations_at_most(2),
             issue="18.7", slow=True))  # fmt: skip
    add(Case("calibrate every weight 0", ["calibrate", "sp.csv", "-o", "d.toml"],
             setup=write("sp.csv", "frequency_hz,method,speed,weight\n80,dc-gain,0.18,0\n"
                         "180,inverse,0.42,0\n"), expect="refuse", issue="18.7"))  # fmt: skip
    add(Case("sweep --threshold 5 --paper-threshold",
             ["sweep", "--out", "D", "--threshold", "5", "--paper-threshold", *sw],
             expect="refuse", issue="18.7 (cli branch)"))  # fmt: skip
    add(Case("iterate --init --amplitude 1e6",
             ["iterate", "--state", "S", "--init", "--amplitude", "1e6"],
             check=_input_within(150.0, "input_0.csv"), issue="18.7"))  # fmt: skip
    add(Case("iterate --init --amplitude 1e6 --input-range none",
             ["iterate", "--state", "S", "--init", "--amplitude", "1e6", "--input-range",
              "none"], issue="18.7"))  # fmt: skip
    return c


CASES = _cases()


def snapshot(d: Path) -> dict[str, bytes | None]:
    """Every file and folder under ``d`` with its bytes (None for a folder)."""
    return {
        str(p.relative_to(d)): (None if p.is_dir() else p.read_bytes())
        for p in sorted(d.rglob("*"))
    }


def _own_lock(name: str, before: dict[str, bytes | None]) -> bool:
    return Path(name).name == ".stickslip-lock" and name in before


def classify(
    case: Case,
    code: int | None,
    out: str,
    err: str,
    before: dict[str, bytes | None],
    after: dict[str, bytes | None],
    folder: Path,
) -> tuple[str, str]:
    """The class of a run (one of :data:`CLASSES`) and a short detail."""
    first = err.strip().splitlines()[-1] if err.strip() else ""
    if code is None or "MemoryError" in err or (code < 0 and code != -15):
        return "hang or memory blow-up", f"exit {code}"
    if "Traceback" in err:
        return "traceback", first[:160]
    if code == 2:
        # a sweep folder's lock file holds the pid of the last run that held it: a refused
        # run's pid there is not a file left behind
        changed = [k for k in after if before.get(k, b"?") != after[k] and not _own_lock(k, before)]
        changed += [k for k in before if k not in after]
        if changed:
            return "refusal that left files", ", ".join(changed[:3])
        if len(err.strip().splitlines()) > 1:
            return "refusal buried in warnings", f"{len(err.strip().splitlines())} lines"
        return "clean refusal", first[:160]
    if code in (0, 1):
        if case.expect == "refuse":
            return "silently wrong", f"exit {code}; expected a refusal"
        why = case.check(folder) if case.check is not None else None
        why = why or (case.check_out(out) if case.check_out is not None else None)
        if why:
            return "silently wrong", why
        return "correct run", ""
    return "traceback", f"exit {code}: {first[:160]}"


def finite(x: float) -> bool:
    return math.isfinite(x)
