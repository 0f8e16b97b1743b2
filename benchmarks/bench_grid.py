"""Sweeps at speed: a 10 000-point grid through the sweep engine, and ``stickslip reproduce``.

Run: ``python benchmarks/bench_grid.py`` (``make bench`` calls :func:`main`; ``--quick`` runs a
1 000-point grid and skips the cold reproduce).

The grid: 20 driving frequencies (30..220 Hz) x 25 amplitudes (38..62 um) x 20 static friction
coefficients (0.45..0.64), method "inverse", on the shipped calibrated paper device with its
drive (the periodic steady state of every point), 10 000 points. Timed:

* ours: :func:`stickslip.speed_sweep` on 2 local processes (the CLI's default on this machine:
  chunks of whole tip-sharing groups, BLAS held to one thread), from the call to the result,
  worker start-up included;
* ours, serially: the same sweep on a 1 000-point part of the grid, in this process;
* the baseline: the same points computed by a plain loop of ``motor_speed`` calls (each point's
  tip motion computed anew, as a script without the engine does), on a random sample of points;
* the floor: the sample's device simulations alone, their tip motions computed beforehand.

Per-point costs are compared as ratios measured in this run (the machine is shared and its
speed drifts); the baseline's speeds must equal the sweep's bit for bit. Then ``stickslip
reproduce --out DIR --force`` as a subprocess: warm (best of 2) and cold (a fresh numba cache
directory), next to the start-up floor (a Python that imports the CLI and matplotlib). The
targets of issue 15 (10 000 points < 60 s, reproduce warm < 5 s, cold < 10 s) are printed
next to the times; nothing is asserted.
"""

from __future__ import annotations

import os
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from threadpoolctl import threadpool_limits

import stickslip as ss
from stickslip._motor.devicefile import load_device, paper_device_path
from stickslip._motor.motor import motor_speed, motor_tips
from stickslip._motor.parameters import set_parameters

FREQUENCIES_HZ = [float(f) for f in range(30, 230, 10)]  # 20
AMPLITUDES_UM = [float(a) for a in range(38, 63)]  # 25
MU_STATIC = [round(0.45 + 0.01 * i, 2) for i in range(20)]  # 20
SAMPLE = 120  # points of the plain-loop baseline


def _grid(n_amplitudes: int) -> dict[str, list[float]]:
    return {"amplitude": AMPLITUDES_UM[:n_amplitudes], "mu_static": MU_STATIC}


def _point_speed(device, model, drive, f: float, amp: float, mu: float, tips=None) -> float:
    dev, drv = set_parameters(device, drive, {"amplitude": amp, "mu_static": mu})
    return motor_speed(dev, model, f, "inverse", drv, tips=tips).speed


def bench_grid(quick: bool) -> None:
    device, drive = load_device(paper_device_path())
    assert drive is not None
    model = ss.paper_model()
    n_amp = 3 if quick else len(AMPLITUDES_UM)  # quick: 20 x 3 x 20 = 1 200 points
    axes = _grid(n_amp)
    n_points = len(FREQUENCIES_HZ) * n_amp * len(MU_STATIC)
    engine = ss.EngineSettings(executor="processes", workers=2, progress=False)

    t0 = time.perf_counter()
    res = ss.speed_sweep(
        device, model, drive, frequencies_hz=FREQUENCIES_HZ, methods=("inverse",), axes=axes,
        engine=engine,
    )  # fmt: skip
    t_sweep = time.perf_counter() - t0
    speeds = {
        (t["frequency_hz"], t["amplitude"], t["mu_static"]): r["raw_speed"]
        for t, r in zip(res.tasks, res.results, strict=True)
    }
    assert len(speeds) == n_points

    # ours, serially, on the first amplitudes' part of the grid (about 1 000 points)
    part = {"amplitude": AMPLITUDES_UM[: max(1, 1000 // (len(FREQUENCIES_HZ) * len(MU_STATIC)))]}
    part["mu_static"] = MU_STATIC
    serial = ss.EngineSettings(executor="serial", progress=False)
    t0 = time.perf_counter()
    res_s = ss.speed_sweep(
        device, model, drive, frequencies_hz=FREQUENCIES_HZ, methods=("inverse",), axes=part,
        engine=serial,
    )  # fmt: skip
    t_serial = time.perf_counter() - t0
    n_serial = len(res_s.results)
    same_serial = all(
        r["raw_speed"] == speeds[(t["frequency_hz"], t["amplitude"], t["mu_static"])]
        for t, r in zip(res_s.tasks, res_s.results, strict=True)
    )

    # the baselines and the floor on a random sample of whole tip-sharing groups
    rng = random.Random(0)
    groups = rng.sample([(f, a) for f in FREQUENCIES_HZ for a in axes["amplitude"]], SAMPLE // 20)
    sample = [(f, a, mu) for f, a in groups for mu in MU_STATIC]
    t0 = time.perf_counter()
    plain = [_point_speed(device, model, drive, *p) for p in sample]
    t_plain = time.perf_counter() - t0
    with threadpool_limits(limits=1):
        t0 = time.perf_counter()
        plain1 = [_point_speed(device, model, drive, *p) for p in sample]
        t_plain1 = time.perf_counter() - t0
        t0 = time.perf_counter()
        floor = []
        for f, amp in groups:
            dev, drv = set_parameters(device, drive, {"amplitude": amp})
            tips = motor_tips(dev, model, f, "inverse", drv)
            floor += [_point_speed(device, model, drive, f, amp, mu, tips=tips) for mu in MU_STATIC]
        t_floor = time.perf_counter() - t0
    identical = plain == [speeds[p] for p in sample] and floor == plain and plain1 == plain

    per_sweep = t_sweep / n_points
    per_serial = t_serial / n_serial
    per_plain = t_plain / SAMPLE
    per_floor = t_floor / SAMPLE
    per_plain1 = t_plain1 / SAMPLE
    print(
        f"grid sweep: {len(FREQUENCIES_HZ)} frequencies x {n_amp} amplitudes x "
        f"{len(MU_STATIC)} mu_static = {n_points} points, paper device, default drive"
    )
    print(
        f"  ours, 2 processes            {t_sweep:8.1f} s  ({per_sweep * 1e3:6.2f} ms a point)"
        + ("" if quick else f"   target < 60 s: {'met' if t_sweep < 60 else 'NOT met'}")
    )
    print(
        f"  ours, serial ({n_serial} points)   {t_serial:6.1f} s  "
        f"({per_serial * 1e3:6.2f} ms a point)"
    )
    print(
        f"  baseline: a plain loop of motor_speed calls ({SAMPLE} points of {SAMPLE // 20} random "
        f"(frequency, amplitude) groups)   {per_plain * 1e3:6.2f} ms a point"
    )
    print(f"  the same loop, BLAS held to 1 thread   {per_plain1 * 1e3:6.2f} ms a point")
    print(
        "  floor: that loop with each group's tip motion computed once, BLAS 1 thread   "
        f"{per_floor * 1e3:6.2f} ms a point"
    )
    print(
        f"  ratios: baseline / ours on 2 processes {per_plain / per_sweep:5.1f}x; "
        f"baseline / ours serial {per_plain / per_serial:5.1f}x; "
        f"ours serial / floor {per_serial / per_floor:5.2f}x (the engine's overhead)"
    )
    print(
        f"  speeds identical (sample vs sweep, bit for bit): {identical}; serial part vs "
        f"processes: {same_serial}"
    )


def _run(cmd: list[str], env: dict[str, str]) -> float:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    elapsed = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed: {proc.stderr.strip()[-400:]}")
    return elapsed


def bench_reproduce(quick: bool) -> None:
    exe = [sys.executable, "-m", "stickslip"]
    env = dict(os.environ)
    with tempfile.TemporaryDirectory() as tmp:
        out = str(Path(tmp) / "r")
        floor = min(
            _run([sys.executable, "-c", "import stickslip._cli.main, matplotlib.pyplot"], env)
            for _ in range(2)
        )
        warm = min(_run([*exe, "reproduce", "--out", out, "--force"], env) for _ in range(2))
        print("stickslip reproduce --out DIR --force (a subprocess)")
        print(
            f"  warm (best of 2)   {warm:6.1f} s   target < 5 s: {'met' if warm < 5 else 'NOT met'}"
        )
        if not quick:
            cold_env = dict(env, NUMBA_CACHE_DIR=str(Path(tmp) / "numba-cache"))
            cold = _run([*exe, "reproduce", "--out", out, "--force"], cold_env)
            print(
                f"  cold (fresh numba cache)   {cold:6.1f} s   target < 10 s: "
                f"{'met' if cold < 10 else 'NOT met'}"
            )
        print(
            f"  start-up floor (import the CLI and matplotlib)   {floor:6.1f} s; "
            f"warm reproduce / floor {warm / floor:4.1f}x"
        )


def main(argv: list[str] | None = None) -> None:
    args = sys.argv[1:] if argv is None else argv
    quick = "--quick" in args
    bench_grid(quick)
    bench_reproduce(quick)


if __name__ == "__main__":
    main()
