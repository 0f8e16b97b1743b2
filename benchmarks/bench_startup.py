"""Start-up: ``stickslip --help``, an argument refusal and ``import stickslip``, each a fresh
process, against ``python -c pass`` in the same run.

Run: ``python benchmarks/bench_startup.py``. The commands are run in turn, round after round
(interleaved, so that all see the same load from elsewhere on a shared machine); each one's best
round is reported, as an absolute time and as its excess over and ratio to the bare interpreter.
Targets (issue 15): ``--help`` and a refusal in < 0.5 s, ``import stickslip`` in < 1 s. For
reading, also the first use of the feedforward API (what the lazy imports defer, not avoid).
Nothing is asserted (shared machines are noisy).

Then the compiled kernels on a cold numba cache (a fresh cache folder, a fresh process, best of
3): numba's start (``start_compiler``), the actuator's kernel (``prepare_simulate`` on the paper
model), the Coulomb event scheme and cycle metrics (``prepare_event_scheme``), the streamed exact
inverse (a first ``feedforward``), each timed alone in that order, and the same loaded from the
warm cache. These are the times ``stickslip reproduce`` spreads over its two processes
(bench_grid times the whole command).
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


COMPILE = """
import json, sys, time
t0 = time.perf_counter()
import stickslip as ss
from stickslip._jit import start_compiler
from stickslip._actuator.simulate import prepare_simulate
from stickslip._device.simulate import prepare_event_scheme
model = ss.paper_model()
inverse = ss.ExactInverse()
traj = ss.periodic_trajectory(ss.Sawtooth(0.8), frequency_hz=100.0, amplitude=10.0,
                              sample_rate_hz=1e5, cycles=1, smoothing=ss.Smoothing())
times = {}
for name, fn in (
    ("numba start (start_compiler)", start_compiler),
    ("actuator kernel (prepare_simulate)", lambda: prepare_simulate(model)),
    ("event scheme + cycle metrics (prepare_event_scheme)", prepare_event_scheme),
    ("streamed exact inverse (feedforward)", lambda: ss.feedforward(model, traj, inverse)),
):
    t = time.perf_counter()
    fn()
    times[name] = time.perf_counter() - t
print(json.dumps(times))
"""


def bench_compile() -> None:
    import json
    import tempfile

    cold: dict[str, float] = {}
    warm: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(3):
            env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / f"c{k}"))
            for dest in (cold, warm):  # the first run compiles, the second loads
                out = subprocess.run(
                    [sys.executable, "-c", COMPILE], capture_output=True, text=True, env=env
                )
                if out.returncode != 0:
                    raise RuntimeError(out.stderr[-400:])
                for name, t in json.loads(out.stdout).items():
                    dest[name] = min(dest.get(name, float("inf")), t)
    print("compiled kernels: cold numba cache (compiled) and warm (loaded), best of 3")
    for name in cold:
        print(f"  {name:52} {cold[name]:6.2f} s   {warm[name] * 1e3:6.0f} ms")


if __name__ == "__main__":
    main()
    bench_compile()
