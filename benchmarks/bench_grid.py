"""Sweeps at speed: a 10 000-point grid through the sweep engine, and ``stickslip reproduce``.

Run: ``python benchmarks/bench_grid.py`` (``make bench`` calls :func:`main`; ``--quick`` runs a
1 000-point grid and skips the cold reproduce).

The grid: 20 driving frequencies (30..220 Hz) x 25 amplitudes (38..62 um) x 20 static friction
coefficients (0.45..0.64), method "inverse", on the shipped calibrated paper device with its
drive (the periodic steady state of every point), 10 000 points. Timed:

* ours: :func:`stickslip.speed_sweep` on 2 local processes (the CLI's default on this machine:
  chunks of whole tip-sharing groups, BLAS held to one thread), from the call to the result,
  worker start-up included;
* on an 80-point sub-grid spread over the grid (every fifth frequency, the first and last
  amplitude, every other mu_static), in this process: ours serially (BLAS at one thread); the
  baseline, the same points computed by a plain loop of ``motor_speed`` calls (each point's tip
  motion computed anew, as a script without the engine does), with the BLAS as it comes and
  held to one thread; and the floor, that loop computing each (frequency, amplitude)'s tip
  motion once (what the sweep computes, without the engine); in turn, the best of 3 rounds of
  each.

Per-point costs are compared as ratios measured in this run (the machine is shared and its
speed drifts); the baseline's speeds must equal the sweep's bit for bit. Then ``stickslip
reproduce --out DIR --force`` as a subprocess: warm (best and median of 5) and cold (a fresh
numba cache directory each time; best and median of 3), next to the start-up floor (a Python
that imports the CLI and matplotlib). The targets of issue 15 (10 000 points < 60 s, reproduce
warm < 5 s, cold < 10 s) are printed next to the times; nothing is asserted.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from threadpoolctl import threadpool_limits

import stickslip as ss
import stickslip._motor.tasks as tasks_mod
from stickslip._motor.devicefile import load_device, paper_device_path
from stickslip._motor.motor import motor_speed, motor_tips
from stickslip._motor.parameters import set_parameters

ROUNDS = 3  # rounds of the sub-grid comparison (best of each side)
FREQUENCIES_HZ = [float(f) for f in range(30, 230, 10)]  # 20
AMPLITUDES_UM = [float(a) for a in range(38, 63)]  # 25
MU_STATIC = [round(0.45 + 0.01 * i, 2) for i in range(20)]  # 20


def _grid(n_amplitudes: int) -> dict[str, list[float]]:
    return {"amplitude": AMPLITUDES_UM[:n_amplitudes], "mu_static": MU_STATIC}


def _point_speed(device, model, drive, f: float, amp: float, mu: float, tips=None) -> float:
    dev, drv = set_parameters(device, drive, {"amplitude": amp, "mu_static": mu})
    return motor_speed(dev, model, f, "inverse", drv, tips=tips).speed


def _children_cpu() -> float:
    """CPU time (user + system) of the finished child processes, in s."""
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def bench_grid(quick: bool) -> None:
    device, drive = load_device(paper_device_path())
    assert drive is not None
    model = ss.paper_model()
    n_amp = 3 if quick else len(AMPLITUDES_UM)  # quick: 20 x 3 x 20 = 1 200 points
    axes = _grid(n_amp)
    n_points = len(FREQUENCIES_HZ) * n_amp * len(MU_STATIC)
    engine = ss.EngineSettings(executor="processes", workers=2, progress=False)

    load = os.getloadavg()[0]
    cpu0 = _children_cpu()
    t0 = time.perf_counter()
    res = ss.speed_sweep(
        device, model, drive, frequencies_hz=FREQUENCIES_HZ, methods=("inverse",), axes=axes,
        engine=engine,
    )  # fmt: skip
    t_sweep = time.perf_counter() - t0
    cpu_workers = _children_cpu() - cpu0
    speeds = {
        (t["frequency_hz"], t["amplitude"], t["mu_static"]): r["raw_speed"]
        for t, r in zip(res.tasks, res.results, strict=True)
    }
    assert len(speeds) == n_points

    # a sub-grid spread over the grid (every fifth frequency, two amplitudes, every other
    # mu_static: 80 points): ours serially, the baselines and the floor, on the same points
    sub_f = FREQUENCIES_HZ[::5]
    sub_a = [axes["amplitude"][0], axes["amplitude"][-1]]
    sub_mu = MU_STATIC[::2]
    points = [(f, a, mu) for a in sub_a for mu in sub_mu for f in sub_f]
    n_sub = len(points)
    serial = ss.EngineSettings(executor="serial", progress=False)
    sub_axes = {"amplitude": sub_a, "mu_static": sub_mu}

    def ours_serial() -> list[float]:
        tasks_mod._TIPS_MEMO.clear()  # no tip motion left over from an earlier round
        res = ss.speed_sweep(
            device, model, drive, frequencies_hz=sub_f, methods=("inverse",), axes=sub_axes,
            engine=serial,
        )  # fmt: skip
        return [r["raw_speed"] for r in res.results]

    def plain() -> list[float]:
        return [_point_speed(device, model, drive, *p) for p in points]

    def plain1() -> list[float]:
        with threadpool_limits(limits=1):
            return plain()

    def floor() -> list[float]:
        out = {}
        with threadpool_limits(limits=1):
            for f in sub_f:
                for a in sub_a:
                    dev, drv = set_parameters(device, drive, {"amplitude": a})
                    tips = motor_tips(dev, model, f, "inverse", drv)
                    for mu in sub_mu:
                        out[(f, a, mu)] = _point_speed(device, model, drive, f, a, mu, tips=tips)
        return [out[p] for p in points]

    _point_speed(device, model, drive, *points[0])  # compiled code loaded in this process
    sides = {"serial": ours_serial, "plain": plain, "plain1": plain1, "floor": floor}
    best = dict.fromkeys(sides, float("inf"))
    got: dict[str, list[float]] = {}
    for _ in range(ROUNDS):  # in turn, best of each: the machine's speed drifts
        for name, fn in sides.items():
            t0 = time.perf_counter()
            got[name] = fn()
            best[name] = min(best[name], time.perf_counter() - t0)
    t_serial, t_plain, t_plain1, t_floor = (best[k] for k in sides)
    want = [speeds[p] for p in points]
    identical = all(got[k] == want for k in ("plain", "plain1", "floor"))
    same_serial = got["serial"] == want

    per_sweep = t_sweep / n_points
    per_serial = t_serial / n_sub
    per_plain = t_plain / n_sub
    per_floor = t_floor / n_sub
    per_plain1 = t_plain1 / n_sub
    print(
        f"grid sweep: {len(FREQUENCIES_HZ)} frequencies x {n_amp} amplitudes x "
        f"{len(MU_STATIC)} mu_static = {n_points} points, paper device, default drive "
        f"(load average {load:.1f} on {os.cpu_count()} cores at the start)"
    )
    print(
        f"  ours, 2 processes            {t_sweep:8.1f} s  ({per_sweep * 1e3:6.2f} ms a point)"
        + ("" if quick else f"   target < 60 s: {'met' if t_sweep < 60 else 'NOT met'}")
    )
    print(
        f"  the 2 workers' CPU time {cpu_workers:6.1f} s in all "
        f"({cpu_workers / n_points * 1e3:5.2f} ms a point, start-up included)"
    )
    print(f"  on a sub-grid of {n_sub} of those points (every 5th frequency, 2 amplitudes, 10 mu):")
    print(f"  ours, serial                   {per_serial * 1e3:6.2f} ms a point")
    print(f"  baseline: a plain loop of motor_speed calls   {per_plain * 1e3:6.2f} ms a point")
    print(f"  the same loop, BLAS held to 1 thread   {per_plain1 * 1e3:6.2f} ms a point")
    print(
        "  floor: that loop with each (frequency, amplitude)'s tip motion computed once, BLAS 1 "
        "thread   "
        f"{per_floor * 1e3:6.2f} ms a point"
    )
    print(
        f"  ratios: baseline / ours on 2 processes {per_plain / per_sweep:5.1f}x; "
        f"baseline / ours serial {per_plain / per_serial:5.1f}x; "
        f"ours serial / floor {per_serial / per_floor:5.2f}x (the engine's overhead)"
    )
    print(
        f"  speeds identical, bit for bit: plain loops vs the sweep {identical}; ours serial vs "
        f"ours on 2 processes {same_serial}"
    )


def _run(cmd: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall time and CPU time (the process and the helpers it waited for) of a command."""
    cpu0 = _children_cpu()
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    elapsed = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed: {proc.stderr.strip()[-400:]}")
    return elapsed, _children_cpu() - cpu0


def bench_reproduce(quick: bool) -> None:
    exe = [sys.executable, "-m", "stickslip"]
    env = dict(os.environ)
    with tempfile.TemporaryDirectory() as tmp:
        out = str(Path(tmp) / "r")
        floor = min(
            _run([sys.executable, "-c", "import stickslip._cli.main, matplotlib.pyplot"], env)
            for _ in range(2)
        )
        runs = [_run([*exe, "reproduce", "--out", out, "--force"], env) for _ in range(5)]
        warm, warm_median = min(runs), sorted(runs)[len(runs) // 2]
        print(
            "stickslip reproduce --out DIR --force (a subprocess; CPU time of it and its "
            f"helper process; load average {os.getloadavg()[0]:.1f})"
        )
        met = "met" if warm[0] < 5 else "NOT met"
        print(
            f"  warm (best of 5)   {warm[0]:6.1f} s, CPU {warm[1]:5.1f} s   target < 5 s: {met}"
            f"   (median {warm_median[0]:.1f} s)"
        )
        if not quick:
            colds = []
            for k in range(3):
                cold_env = dict(env, NUMBA_CACHE_DIR=str(Path(tmp) / f"numba-cache-{k}"))
                colds.append(_run([*exe, "reproduce", "--out", out, "--force"], cold_env))
            cold, cold_median = min(colds), sorted(colds)[1]
            met = "met" if cold[0] < 10 else "NOT met"
            print(
                f"  cold (fresh numba cache, best of 3)   {cold[0]:6.1f} s, CPU {cold[1]:5.1f} s"
                f"   target < 10 s: {met}   (median {cold_median[0]:.1f} s)"
            )
        print(
            f"  start-up floor (import the CLI and matplotlib)   {floor[0]:6.1f} s, CPU "
            f"{floor[1]:4.1f} s; warm reproduce / floor {warm[0] / floor[0]:4.1f}x"
        )


def main(argv: list[str] | None = None) -> None:
    args = sys.argv[1:] if argv is None else argv
    quick = "--quick" in args
    bench_grid(quick)
    bench_reproduce(quick)


if __name__ == "__main__":
    main()
