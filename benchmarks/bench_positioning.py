"""Closed-loop positioning on the calibrated paper device (issue 13): what a move achieves.

Run: ``python benchmarks/bench_positioning.py``. The drive frequency of each method is the one
``design`` picks (run here, serially, over the paper's 30-200 Hz). Printed:

- a 1 rad and a -0.3 rad move with each drive (tolerance 2 urad, 0.1 urad sensor): time to
  target, coarse phase, steps, final error, and the DC-gain / inversion ratio of the coarse phase
  (Fig. 8's speed ratio);
- the final error against the sensor (resolution and noise), both drives, and with an ideal
  sensor (what the drive alone leaves);
- time to target against move length, 1 mrad to 3 rad;
- how fast the block-by-block simulation runs (simulated s per wall s), and how long the report's
  section takes.

Nothing is asserted (shared machines are noisy); the numbers are for reading.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import stickslip as ss

sys.path.insert(0, str(Path(__file__).parent))

from stickslip._control.positioning import PositionSensor, plan_positioning, simulate_move
from stickslip._report.reproduce import ReproduceSettings, positioning_section

TOL = 2e-6
SENSOR = PositionSensor(resolution=1e-7)


def main() -> None:
    device, drive = ss.load_device(ss.paper_device_path())
    model = ss.paper_model()
    plans = {}
    for method in ("inverse", "dc-gain"):
        t0 = time.perf_counter()
        plans[method] = plan_positioning(
            device, model, method=method, drive=drive, limits=ss.InputLimits()
        )
        p = plans[method]
        print(
            f"plan {method:8s}: design picks {p.frequency_hz:.4g} Hz (design speed "
            f"{p.frequency_choice['design_speed']:.4f} rad/s; model train {p.steady_step:.4g} "
            f"rad/step = {p.steady_step * p.frequency_hz:.4f} rad/s), fine stroke "
            f"{p.fine_stroke * 1e3:.3f} mrad; {time.perf_counter() - t0:.1f} s"
        )
    print(f"moves on the calibrated paper device, tolerance {TOL:g} rad, 0.1 urad sensor:")
    results = {}
    for target in (1.0, -0.3):
        for method, plan in plans.items():
            t0 = time.perf_counter()
            r = simulate_move(plan, target, tolerance=TOL, sensor=SENSOR, trace_rate_hz=1000.0)
            wall = time.perf_counter() - t0
            results[method, target] = r
            print(
                f"  {target:+5.2f} rad {method:8s}: settled {r.settled}, time to target "
                f"{r.time_to_target_s:.4g} s (coarse {r.coarse_time_s:.4g} s, {r.coarse_steps} "
                f"steps; approach {r.approach_steps}, fine {r.fine_moves}), final error "
                f"{r.final_error:+.3g} rad, overshoot {r.max_overshoot:.2g} rad; "
                f"{r.duration_s / wall:.1f} simulated s per wall s"
            )
        dc, inv = results["dc-gain", target], results["inverse", target]
        ratio = dc.coarse_time_s / inv.coarse_time_s
        ttt = (dc.time_to_target_s or float("nan")) / (inv.time_to_target_s or float("nan"))
        print(
            f"  {target:+5.2f} rad: DC-gain / inversion coarse phase {ratio:.2f}x, to target "
            f"{ttt:.2f}x"
        )
    print("final error against the sensor (move of 0.0371 rad, |error| in rad):")
    for res_, noise in ((1e-6, 0.0), (1e-7, 0.0), (1e-8, 0.0), (1e-7, 1e-7), (1e-7, 3e-7)):
        sensor = PositionSensor(resolution=res_, noise=noise)
        errs = []
        for method, plan in plans.items():
            r = simulate_move(plan, 0.0371, tolerance=max(TOL, 20 * res_), sensor=sensor, seed=1)
            how = "settled" if r.settled else r.status
            errs.append(f"{method} {abs(r.final_error):.2e} ({how})")
        print(f"  resolution {res_:.0e}, noise {noise:.0e}: " + "; ".join(errs))
    ideal = simulate_move(plans["inverse"], 0.0371, tolerance=1e-9, sensor=PositionSensor(0.0))
    print(f"  ideal sensor (no counts, no noise), inversion: |error| {abs(ideal.final_error):.2e}")
    print("time to target against move length (s):")
    print(f"  {'length (rad)':>12} {'inverse':>9} {'dc-gain':>9} {'ratio':>6}")
    for length in (1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0, 3.0):
        t = {
            m: simulate_move(p, length, tolerance=TOL, sensor=SENSOR, trace_rate_hz=100.0)
            for m, p in plans.items()
        }
        a, b = t["inverse"].time_to_target_s, t["dc-gain"].time_to_target_s
        print(f"  {length:12g} {a:9.4g} {b:9.4g} {b / a:6.2f}")
    t0 = time.perf_counter()
    moves = positioning_section(
        model,
        ReproduceSettings(),
        {"frequency_hz": [120.0, 200.0], "inverse": [0.0, 1.0], "dc_gain": [1.0, 0.0]},
    )
    print(
        f"reproduce's positioning section (default lengths): {time.perf_counter() - t0:.1f} s "
        f"(its own clock: {moves['elapsed_s']:.1f} s)"
    )


if __name__ == "__main__":
    main()
