"""Issue 18's cases ("nothing lost"), run as a user would: real subprocesses of the CLI, one
line per case (ok / FAIL), the count at the end. Each case also has a test in tests/; this
script runs them end to end in a few minutes (not part of `make test`).

Usage: .venv/bin/python scripts/check_nothing_lost.py .venv/bin/stickslip
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

EXE = str(Path(sys.argv[1]).absolute())
results: list[tuple[str, bool, str]] = []


def run(*args, cwd, timeout=600):
    p = subprocess.run([EXE, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout)
    return p.returncode, p.stdout, p.stderr


def case(name, ok, detail=""):
    results.append((name, bool(ok), detail))
    print(f"{'ok  ' if ok else 'FAIL'} {name} {detail}", flush=True)


def one_line(err):
    lines = [x for x in err.strip().splitlines() if x.strip()]
    return len(lines) == 1 and "Traceback" not in err


INVERT = ["invert", "--waveform", "sawtooth", "--frequency-hz", "200", "--amplitude", "50"]
SMALL = ["--frequencies-hz", "30:50:10", "--methods", "dc-gain", "--serial", "--no-progress"]

with tempfile.TemporaryDirectory() as tmp:
    w = Path(tmp)
    # 1. --force deletes only what the tool wrote
    for cmd, extra in (
        ("compare", ["--frequencies-hz", "50", "--methods", "dc-gain,inverse"]),
        (
            "design",
            ["--frequencies-hz", "50:60:10", "--methods", "inverse", "--serial", "--no-progress"],
        ),
    ):
        u = w / f"user_{cmd}"
        u.mkdir()
        (u / "thesis.txt").write_text("a day's data\n")
        rc, _, err = run(cmd, *extra, "--out", str(u), "--force", cwd=w)
        case(f"1 {cmd} --force keeps a foreign file", (u / "thesis.txt").exists(), f"rc {rc}")
    d = w / "D"
    rc, _, err = run("sweep", "--out", str(d), *SMALL, cwd=w)
    journal = (d / "results.jsonl").read_bytes() if (d / "results.jsonl").exists() else None
    rc, _, err = run(
        "sweep",
        "--out",
        str(d),
        "--force",
        "--methods",
        "bogus",
        "--frequencies-hz",
        "30:50:10",
        "--serial",
        cwd=w,
    )
    case(
        "1 sweep --force --methods bogus keeps the journal",
        rc == 2
        and one_line(err)
        and journal is not None
        and (d / "results.jsonl").read_bytes() == journal,
        f"rc {rc}",
    )
    m = w / "M"
    rc0, _, _ = run(
        "montecarlo",
        "--out",
        str(m),
        "--samples",
        "2",
        "--frequencies-hz",
        "200",
        "--methods",
        "dc-gain",
        "--serial",
        "--no-progress",
        cwd=w,
    )
    mj = {p.name: p.read_bytes() for p in m.iterdir()} if m.exists() else {}
    rc, _, err = run(
        "montecarlo",
        "--out",
        str(m),
        "--force",
        "--samples",
        "2",
        "--frequency-spread",
        "7",
        "--serial",
        cwd=w,
    )
    case(
        "1 montecarlo --force --frequency-spread 7 keeps the folder",
        rc0 == 0
        and rc == 2
        and one_line(err)
        and {p.name: p.read_bytes() for p in m.iterdir()} == mj,
        f"rc {rc0},{rc}",
    )
    # 2. resume restores the request; another request refused
    d2 = w / "D2"
    run(
        "sweep",
        "--out",
        str(d2),
        "--frequencies-hz",
        "30:60:15",
        "--methods",
        "dc-gain",
        "--serial",
        "--no-progress",
        cwd=w,
    )
    rc, _, err = run("sweep", "--resume", str(d2), "--serial", "--no-progress", cwd=w)
    text = (d2 / "speed.csv").read_text() if (d2 / "speed.csv").exists() else ""
    rows = [r.split(",")[0] for r in text.splitlines()[1:]]
    case(
        "2 bare sweep --resume keeps the grid",
        rc == 0 and rows and all(float(x) in (30, 45, 60) for x in rows),
        f"rc {rc} rows {rows[:4]}",
    )
    rc, _, err = run(
        "sweep", "--resume", str(d2), "--frequencies-hz", "31:61:15", "--serial", cwd=w
    )
    case(
        "2 sweep --resume with another grid is refused",
        rc == 2 and one_line(err),
        f"rc {rc}: {err.strip()[:120]}",
    )
    rc, _, err = run("sweep", "--resume", str(d2), "--methods", "inverse", "--serial", cwd=w)
    case("2 sweep --resume with other methods is refused", rc == 2 and one_line(err), f"rc {rc}")
    rc, _, err = run(
        "montecarlo",
        "--out",
        str(m),
        "--resume",
        "--samples",
        "2",
        "--frequencies-hz",
        "200",
        "--methods",
        "dc-gain",
        "--seed",
        "5",
        "--serial",
        cwd=w,
    )
    case(
        "2 montecarlo --resume with another seed is refused",
        rc == 2 and one_line(err),
        f"rc {rc}: {err.strip()[:120]}",
    )
    # 3. two runs in one folder
    d3 = w / "D3"
    p1 = subprocess.Popen(
        [
            EXE,
            "sweep",
            "--out",
            str(d3),
            "--frequencies-hz",
            "30:200:5",
            "--methods",
            "dc-gain,inverse",
            "--serial",
            "--no-progress",
        ],
        cwd=w,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    for _ in range(200):
        if (d3 / "results.jsonl").exists():
            break
        time.sleep(0.1)
    rc, _, err = run("sweep", "--out", str(d3), "--force", *SMALL, cwd=w)
    case(
        "3 a second run in a running folder is refused naming the process",
        rc == 2 and one_line(err) and str(p1.pid) in err,
        f"rc {rc}: {err.strip()[:120]}",
    )
    p1.send_signal(signal.SIGTERM)
    p1.wait(timeout=60)
    # 4. a journal line with NaN
    d4 = w / "D4"
    run("sweep", "--out", str(d4), *SMALL, cwd=w)
    lines = (d4 / "results.jsonl").read_text().splitlines()
    rec = json.loads(lines[-1])
    rec["speed"] = float("nan")
    lines[-1] = json.dumps(rec)
    (d4 / "results.jsonl").write_text("\n".join(lines) + "\n")
    rc, _, err = run("sweep", "--resume", str(d4), "--serial", "--no-progress", cwd=w)
    case(
        "4 a journal line with NaN speed is refused on resume",
        rc == 2 and one_line(err),
        f"rc {rc}: {err.strip()[:120]}",
    )
    # 5. leftovers, refused folders, pairs
    rc, _, err = run("sweep", "--out", str(w / "D5"), "--frequencies-hz", "0", "--serial", cwd=w)
    case("5 a refused sweep leaves no folder", rc == 2 and not (w / "D5").exists(), f"rc {rc}")
    (w / "x.json").mkdir()
    (w / "x.csv").write_text("old\n")
    rc, _, err = run(
        *INVERT,
        "-o",
        str(w / "x.csv"),
        "--force",
        cwd=w,
    )
    case(
        "5 invert --force with the sidecar a folder writes nothing",
        rc == 2 and one_line(err) and (w / "x.csv").read_text() == "old\n",
        f"rc {rc}",
    )
    big = w / "big"
    big.mkdir()
    p = subprocess.Popen(
        [
            EXE,
            *INVERT,
            "--cycles",
            "3000",
            "-o",
            str(big / "big.csv"),
        ],
        cwd=w,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    seen = False
    for _ in range(600):
        if any(x.name.startswith(".") for x in big.iterdir()):
            seen = True
            break
        time.sleep(0.05)
    p.kill()
    p.wait()
    left = [x.name for x in big.iterdir()]
    run(
        *INVERT,
        "-o",
        str(big / "small.csv"),
        cwd=w,
    )
    after = [x.name for x in big.iterdir() if x.name.startswith(".")]
    case(
        "5 kill -9 during a write: the next run in the folder removes the temporary",
        seen and not after,
        f"left by kill {left}, after the next run {after}",
    )
    st = w / "S"
    rc, _, err = run("iterate", "--state", str(st), "--init", cwd=w)
    before = (st / "input_0.csv").read_bytes() if (st / "input_0.csv").exists() else None
    rc2, _, err2 = run("iterate", "--state", str(st), "--init", "--amplitude", "40", cwd=w)
    case(
        "5 iterate --init again without --force is refused",
        rc == 0 and rc2 == 2 and one_line(err2) and (st / "input_0.csv").read_bytes() == before,
        f"rc {rc},{rc2}",
    )
    # 1/6 fit --report --force keeps foreign files; the README's --fixed-zeros with a minus
    import numpy as np

    f = np.logspace(1, 3, 300)
    import stickslip as ss

    g = ss.paper_model().frequency_response(f)
    rows = ["frequency_hz,magnitude_db,phase_deg"] + [
        f"{a:.8g},{20 * np.log10(abs(b)):.10g},{np.degrees(np.angle(b)):.10g}"
        for a, b in zip(f, g, strict=True)
    ]
    (w / "frf.csv").write_text("\n".join(rows) + "\n")
    rep = w / "rep"
    rep.mkdir()
    (rep / "thesis.txt").write_text("mine\n")
    rc, _, err = run(
        "fit",
        str(w / "frf.csv"),
        "--poles",
        "6",
        "--zeros",
        "4",
        "--fixed-zeros",
        "-94.248,-94.248",
        "--fixed-poles",
        "-11.938,-11.938",
        "-o",
        str(w / "m.toml"),
        "--report",
        str(rep),
        "--force",
        cwd=w,
    )
    case(
        "6 fit --fixed-zeros -94.248,-94.248 (README syntax)",
        rc == 0,
        f"rc {rc}: {err.strip()[:100]}",
    )
    case("1 fit --report --force keeps a foreign file", (rep / "thesis.txt").exists(), f"rc {rc}")
    # 7. silently wrong results: a refusal or a right result, never a NaN written as a number
    from stickslip._motor.devicefile import paper_device_path

    base = paper_device_path().read_text().split("# written by")[0]
    for key, val in (("mass_kg", "1e308"), ("n_actuators", "2.5"), ("inertia_kg_m2", "1e308")):
        lines = [
            f"{key} = {val}" if line.startswith(key + " ") else line for line in base.splitlines()
        ]
        (w / f"dev_{key}.toml").write_text("\n".join(lines) + "\n")
        rc, out, err = run(
            "sweep",
            "--out",
            str(w / f"sw_{key}"),
            "--device",
            str(w / f"dev_{key}.toml"),
            *SMALL,
            cwd=w,
        )
        csv = (
            (w / f"sw_{key}" / "speed.csv").read_text()
            if (w / f"sw_{key}" / "speed.csv").exists()
            else ""
        )
        case(
            f"7 device {key} = {val}: refused or finite",
            (rc == 2 and one_line(err))
            or (key != "n_actuators" and rc == 0 and "nan" not in csv.lower()),
            f"rc {rc}: {err.strip()[:110]}",
        )
    lines = base.splitlines()
    lines.insert(lines.index("[drive]") + 1, "substeps = 1000000000")
    (w / "dev_sub.toml").write_text("\n".join(lines) + "\n")
    rc, out, err = run(
        "sweep",
        "--out",
        str(w / "sw_sub"),
        "--device",
        str(w / "dev_sub.toml"),
        *SMALL,
        cwd=w,
        timeout=300,
    )
    case(
        "7 device substeps = 1e9: refused",
        rc == 2 and one_line(err),
        f"rc {rc}: {err.strip()[:110]}",
    )
    (w / "u.csv").write_text(
        "time_s,input\n" + "".join(f"{i * 1e-5},{(i % 50) * 0.1}\n" for i in range(2000))
    )
    rc, out, err = run(
        "simulate", str(w / "u.csv"), "--noise", "1e308", "-o", str(w / "sim.csv"), cwd=w
    )
    text = (w / "sim.csv").read_text().lower() if (w / "sim.csv").exists() else ""
    case(
        "7 simulate --noise 1e308: refused or finite",
        (rc == 2 and one_line(err)) or (rc == 0 and "inf" not in text and "nan" not in text),
        f"rc {rc}: {err.strip()[:110]}",
    )
    st2 = w / "S2"
    rc, out, err = run("iterate", "--state", str(st2), "--init", "--amplitude", "1e6", cwd=w)
    peak = 0.0
    if (st2 / "input_0.csv").exists():
        rows_ = (st2 / "input_0.csv").read_text().splitlines()[1:]
        peak = max(abs(float(r.split(",")[1])) for r in rows_)
    case(
        "7 iterate --init --amplitude 1e6: refused or within the amplifier range",
        (rc == 2 and one_line(err)) or (rc == 0 and peak <= 150.0),
        f"rc {rc} peak {peak:.4g}: {err.strip()[:100]}",
    )
    rc, out, err = run(
        "sweep", "--out", str(w / "swt"), "--threshold", "5", "--paper-threshold", *SMALL, cwd=w
    )
    case(
        "7 --threshold 5 --paper-threshold: refused",
        rc == 2 and one_line(err) and not (w / "swt").exists(),
        f"rc {rc}",
    )
    (w / "nohead.csv").write_text(
        "".join(f"{i / 100:.6g},{(i % 10) / 10:.6g}\n" for i in range(100))
    )
    # 8. advice names options that exist, with values that work
    rc, out, err = run(
        *INVERT,
        "--method",
        "noncausal",
        "-o",
        str(w / "nc.csv"),
        cwd=w,
    )
    import re as _re

    opts = _re.findall(r"(--[a-z][a-z-]+)(?: ([^ ;,)]+))?", err)
    ok = rc == 0 or (rc == 2 and one_line(err) and opts)
    if rc == 2 and opts:
        flag, val = opts[-1]
        extra = [flag] + ([val] if val else [])
        rc2, _, err2 = run(
            *INVERT,
            "--method",
            "noncausal",
            *extra,
            "-o",
            str(w / "nc.csv"),
            cwd=w,
        )
        ok = ok and rc2 == 0
    case(
        "8 invert --method noncausal: the advice, followed, works",
        ok,
        f"rc {rc}: {err.strip()[-90:]}",
    )
    rc, out, err = run(
        *INVERT,
        "--sample-rate-hz",
        "1000",
        "-o",
        str(w / "sr.csv"),
        cwd=w,
    )
    m_ = _re.search(r"--sample-rate-hz (?:at least )?([0-9.e+]+)", err) or _re.search(
        r"at least ([0-9.e+]+) Hz", err
    )
    ok = rc == 2 and one_line(err) and m_ is not None
    if ok:
        rc2, _, err2 = run(
            *INVERT,
            "--sample-rate-hz",
            m_.group(1),
            "-o",
            str(w / "sr.csv"),
            "--force",
            cwd=w,
        )
        ok = rc2 == 0
    case("8 too low a sample rate: the rate it names works", ok, f"rc {rc}: {err.strip()[:140]}")
    # 6. the README's syntax with a leading minus
    rc, _, err = run(
        *INVERT,
        "--input-range",
        "-150:150",
        "-o",
        str(w / "ir.csv"),
        cwd=w,
    )
    case("6 --input-range -150:150", rc == 0, f"rc {rc}: {err.strip()[:100]}")

n_ok = sum(ok for _, ok, _ in results)
print(
    f"\n{n_ok} of {len(results)} cases as wanted; failing: {[n for n, ok, _ in results if not ok]}"
)
