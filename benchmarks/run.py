"""`make bench`: speed against named baselines, measured in the same run.

Each benchmark prints the time of ours and of the baseline (best of several repeats), their
ratio, and the accuracy check that makes the comparison fair. Nothing here asserts a time:
the machines are shared and noisy; the numbers are for reading.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import control
import numpy as np

import stickslip as ss

sys.path.insert(0, str(Path(__file__).parent))
from _timing import best_of


def bench_simulate() -> None:
    """Actuator simulation vs control.forced_response (same model, input, linear hold)."""
    model = ss.paper_model()
    fs = 100_000.0
    traj = ss.periodic_trajectory(
        ss.Sawtooth(0.8), frequency_hz=200, amplitude=50, sample_rate_hz=fs, cycles=200
    )  # 1 s, 100 000 samples
    u = ss.feedforward(model, traj, ss.DCGain()).input
    t = traj.t_s
    sys_c = model.to_control()
    ss.simulate(model, u[:100], fs, hold="foh")  # compile / warm up
    ours = best_of(lambda: ss.simulate(model, u, fs, hold="foh"))
    base = best_of(lambda: control.forced_response(sys_c, T=t, U=u), repeats=3)
    y_ours = ss.simulate(model, u, fs, hold="foh").y
    y_ref = np.squeeze(control.forced_response(sys_c, T=t, U=u).outputs)
    diff = float(np.max(np.abs(y_ours - y_ref)))
    print(f"simulate: {u.size} samples, paper model, linear (FOH) input hold")
    print(f"  stickslip.simulate        {ours * 1e3:9.2f} ms")
    print(f"  control.forced_response   {base * 1e3:9.2f} ms")
    print(f"  ratio (forced_response / ours): {base / ours:8.1f}x   max |dy| = {diff:.2e} um")
    cubic = best_of(lambda: ss.simulate(model, u, fs))
    print(f"  stickslip.simulate, cubic hold (default): {cubic * 1e3:.2f} ms")


def bench_inverse() -> None:
    """Exact inverse throughput and the cost per sample."""
    model = ss.paper_model()
    fs = 100_000.0
    traj = ss.periodic_trajectory(
        ss.Sawtooth(0.8), frequency_hz=200, amplitude=50, sample_rate_hz=fs, cycles=200
    )
    ss.feedforward(model, traj, ss.ExactInverse())
    ex = best_of(lambda: ss.feedforward(model, traj, ss.ExactInverse()))
    pe = best_of(lambda: ss.feedforward(model, traj, ss.PeriodicInverse()))
    print(f"feedforward: {traj.n_samples} samples")
    per_sample = ex / traj.n_samples * 1e9
    print(f"  exact inverse (Eqs. 6-9)  {ex * 1e3:9.2f} ms  ({per_sample:.0f} ns/sample)")
    print(f"  periodic inverse          {pe * 1e3:9.2f} ms")


def main() -> int:
    bench_simulate()
    bench_inverse()
    for name in (
        "bench_device",
        "bench_sweep",
        "bench_fit",
        "bench_startup",
        "bench_positioning",
        "bench_grid",
    ):
        path = Path(__file__).with_name(f"{name}.py")
        spec = importlib.util.spec_from_file_location(name, path)
        assert spec and spec.loader
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod  # dataclasses look their module up while the file executes
        spec.loader.exec_module(mod)
        print()
        mod.main()
    return 0


if __name__ == "__main__":
    sys.exit(main())
