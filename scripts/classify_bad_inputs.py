"""Run every bad or edge input of the hardening issues against the CLI and count the outcomes.

Usage::

    .venv/bin/python scripts/classify_bad_inputs.py [--only REGEX] [--skip-slow]
        [--timeout S] [--memory GIB] [--jobs N] [--json OUT.json] [--src OTHER/src]

Each case (``tests/_bad_inputs.py``) runs ``.venv/bin/python -m stickslip ...`` in a fresh
folder, as a subprocess under ``ulimit -v`` (``--memory``, default 4 GiB) and a timeout, and is
classified
as a clean refusal, a correct run, a traceback, a hang or memory blow-up, a refusal that left
files, a refusal buried in warnings, or a silently wrong result.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from _bad_inputs import CASES, CLASSES, Case, classify, snapshot  # noqa: E402


def _limits(memory: int, fsize: int | None):  # type: ignore[no-untyped-def]
    def preexec() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
        if fsize is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))

    return preexec


def run_case(
    case: Case, folder: Path, timeout: float, memory: int, src: Path | None
) -> dict[str, object]:
    before = snapshot(folder)
    exe = [str(ROOT / ".venv" / "bin" / "python"), "-m", "stickslip"]
    env = dict(os.environ)
    if src is not None:  # another checkout's package (e.g. main's, for the counts before)
        env["PYTHONPATH"] = str(src)
    t0 = time.monotonic()
    try:
        p = subprocess.run(
            [*exe, *case.argv],
            env=env,
            cwd=folder,
            capture_output=True,
            text=True,
            timeout=timeout,
            preexec_fn=_limits(memory, case.fsize),
        )
        code, out, err = p.returncode, p.stdout, p.stderr
    except subprocess.TimeoutExpired as exc:
        code = None
        out = (exc.stdout or b"").decode(errors="replace") if isinstance(exc.stdout, bytes) else ""
        err = (exc.stderr or b"").decode(errors="replace") if isinstance(exc.stderr, bytes) else ""
    elapsed = time.monotonic() - t0
    after = snapshot(folder)
    cls, detail = classify(case, code, out, err, before, after, folder)
    return {"name": case.name, "issue": case.issue, "class": cls, "detail": detail,
            "exit": code, "seconds": round(elapsed, 1), "stderr": err[-400:]}  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", help="run the cases whose name matches this regex")
    ap.add_argument("--skip-slow", action="store_true")
    ap.add_argument("--timeout", type=float, default=120.0)
    ap.add_argument("--memory", type=float, default=4.0, help="address-space limit, GiB")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json", type=Path, help="write the results here")
    ap.add_argument("--src", type=Path, help="run the package in this src folder instead")
    a = ap.parse_args()
    cases = [c for c in CASES if not (a.skip_slow and c.slow)]
    if a.only:
        cases = [c for c in cases if re.search(a.only, c.name)]
    memory = int(a.memory * 2**30)
    base = Path(tempfile.mkdtemp(prefix="classify-"))
    folders = []
    for i, c in enumerate(cases):  # setups in this process, one by one
        d = base / f"case{i:03d}"
        d.mkdir()
        if c.setup is not None:
            c.setup(d)
        folders.append(d)
    with ThreadPoolExecutor(a.jobs) as pool:
        jobs = [pool.submit(run_case, c, d, a.timeout, memory, a.src)
                for c, d in zip(cases, folders, strict=True)]  # fmt: skip
        results = [j.result() for j in jobs]
    shutil.rmtree(base, ignore_errors=True)
    for r in results:
        print(f"{r['class']:<27} {r['seconds']:>6}s  [{r['issue']}] {r['name']}  {r['detail']}")
    counts = collections.Counter(r["class"] for r in results)
    print()
    for k in CLASSES:
        print(f"{counts.get(k, 0):4d}  {k}")
    print(f"{len(results):4d}  cases")
    if a.json:
        a.json.write_text(json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
