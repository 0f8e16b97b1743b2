"""Start-up: ``stickslip --help``, an argument refusal and ``import stickslip``, each a fresh
process, against ``python -c pass`` in the same run.

Run: ``python benchmarks/bench_startup.py``. The commands are run in turn, round after round
(interleaved, so that all see the same load from elsewhere on a shared machine); each one's best
round is reported, as an absolute time and as its excess over and ratio to the bare interpreter.
Targets (issue 15): ``--help`` and a refusal in < 0.5 s, ``import stickslip`` in < 1 s. For
reading, also the first use of the feedforward API (what the lazy imports defer, not avoid).
Nothing is asserted (shared machines are noisy).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

ROUNDS = 9

#: The ``stickslip`` script beside this interpreter (what a user runs), else ``python -m``.
_SCRIPT = Path(sys.executable).with_name("stickslip")
_CLI = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "stickslip"]

COMMANDS: dict[str, tuple[list[str], int, float | None]] = {
    # name: (argv, expected exit code, target in s)
    "python -c pass": ([sys.executable, "-c", "pass"], 0, None),
    "import stickslip": ([sys.executable, "-c", "import stickslip"], 0, 1.0),
    "stickslip --help": ([*_CLI, "--help"], 0, 0.5),
    "refusal (invert --frequency-hz -1)": (
        [
            *_CLI,
            "invert",
            "--waveform",
            "sawtooth",
            "--frequency-hz",
            "-1",
            "--amplitude",
            "1",
            "-o",
            os.devnull + ".csv",
        ],
        2,
        0.5,
    ),
    "first feedforward use": (
        [sys.executable, "-c", "import stickslip as s; s.feedforward; s.ExactInverse"],
        0,
        None,
    ),
}


def _run(argv: list[str], code: int) -> float:
    t0 = time.perf_counter()
    done = subprocess.run(argv, capture_output=True, check=False)
    t = time.perf_counter() - t0
    if done.returncode != code:
        raise RuntimeError(
            f"{argv} exited {done.returncode}, expected {code}: {done.stderr.decode()[-300:]}"
        )
    return t


def main() -> None:
    for argv, code, _ in COMMANDS.values():  # warm the file cache and the bytecode once
        _run(argv, code)
    best = {name: float("inf") for name in COMMANDS}
    for _ in range(ROUNDS):
        for name, (argv, code, _) in COMMANDS.items():
            best[name] = min(best[name], _run(argv, code))
    base = best["python -c pass"]
    print(f"start-up: fresh processes, best of {ROUNDS} interleaved rounds")
    print(f"  {'command':36} {'time':>9} {'- python':>9} {'/ python':>9}  target")
    for name, (_, _, target) in COMMANDS.items():
        t = best[name]
        mark = "" if target is None else f"< {target:g} s: {'met' if t < target else 'MISSED'}"
        print(f"  {name:36} {t * 1e3:7.0f} ms {(t - base) * 1e3:6.0f} ms {t / base:8.1f}x  {mark}")


if __name__ == "__main__":
    main()
