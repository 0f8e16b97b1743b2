"""The actuator simulation and the streamed exact inverse, against scipy in the same run.

Run: ``python benchmarks/bench_actuator.py`` (``make bench`` calls :func:`main`).

* ``stickslip.simulate`` (exact discretization for a zero-order, linear or cubic input hold,
  returning y, dy and the final state) against ``scipy.signal.sosfilt`` on the model's own
  zero-order-hold second-order sections (``model.discretize(fs).sos``, computed beforehand),
  on the same input samples: the paper model and a model that is not the paper's (relative
  degree 3, four sections), at 1e5 and 1e6 samples. The ratio is sosfilt's time over ours
  (above 1: ours is faster). Accuracy: the zero-order hold against sosfilt, every hold
  against the whole-state recursion that ``simulate`` used before (``_simulate_reference``).
  One line compares the linear hold with ``control.forced_response``.
* The streamed exact inverse (``exact_inverse_blocks``, paper model, 1e6 samples of a 200 Hz
  sawtooth trajectory) in blocks of 1000 and of 100 000 samples (each its own array, as a
  producer hands them over; and 1000-sample column views of one array), in MS/s per whole
  stream (the plan is kept with the model after its first build, printed apart), against two
  baselines in the same rounds: ``sosfilt`` over the same number of samples and the recursion
  the stream used before (``inverse_recursion`` on the scaled derivatives, one call). Its
  input must be the same, bit for bit.

Times are the best of interleaved rounds (the machine is shared and drifts); nothing is asserted.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import control
import numpy as np
import scipy.signal

import stickslip as ss
from stickslip._actuator import kernels
from stickslip._actuator.simulate import _simulate_reference
from stickslip._feedforward.core import InversePlan, exact_inverse_blocks

sys.path.insert(0, str(Path(__file__).parent))
from _timing import best_of, interleaved_best

FS = 100_000.0
HOLDS = ("zoh", "foh", "cubic")
SIZES = (1000, 100_000)


def _resonance(f_hz: float, zeta: float) -> list[complex]:
    w = 2 * np.pi * f_hz
    p = complex(-zeta * w, w * math.sqrt(1 - zeta**2))
    return [p, p.conjugate()]


def other_model() -> ss.ActuatorModel:
    """Not the paper's: resonances at 800, 2400 and 4800 Hz, a real pole, one zero (relative
    degree 3, four sections), DC gain 1."""
    zeros = [-3000.0 + 0j]
    poles = [*_resonance(800, 0.2), *_resonance(2400, 0.05), *_resonance(4800, 0.007), -700.0]
    k = np.prod(-np.asarray(poles)) / np.prod(-np.asarray(zeros))
    return ss.ActuatorModel.from_zpk(zeros, poles, float(k.real), name="other")


def drive(n: int) -> np.ndarray:
    """A DC-gain sawtooth drive (200 Hz, 50 um), repeated to n samples."""
    traj = ss.periodic_trajectory(
        ss.Sawtooth(0.8), frequency_hz=200, amplitude=50, sample_rate_hz=FS, cycles=200
    )
    u = ss.feedforward(ss.paper_model(), traj, ss.DCGain()).input
    return np.ascontiguousarray(np.resize(u, n))


def bench_simulate() -> None:
    for model in (ss.paper_model(), other_model()):
        sos = np.array(model.discretize(FS).sos)
        print(f"simulate vs sosfilt: {model.name} ({model.order} states, {sos.shape[0]} sos)")
        for n in (100_000, 1_000_000):
            u = drive(n)
            fns = {h: (lambda h=h, m=model, u=u: ss.simulate(m, u, FS, hold=h)) for h in HOLDS}
            fns["sosfilt"] = lambda s=sos, u=u: scipy.signal.sosfilt(s, u)
            best = interleaved_best(fns, rounds=25 if n <= 100_000 else 12)
            base = best["sosfilt"]
            cells = "  ".join(
                f"{h} {best[h] / n * 1e9:5.2f} ns ({base / best[h]:4.2f}x)" for h in HOLDS
            )
            print(f"  {n:>9} samples: sosfilt {base / n * 1e9:5.2f} ns/sample;  {cells}")
        u = drive(20_000)
        zoh = ss.simulate(model, u, FS, hold="zoh").y
        ref = scipy.signal.sosfilt(sos, u)
        scale = float(np.max(np.abs(ref)))
        print(f"  zoh vs sosfilt: max |dy| / max |y| = {np.max(np.abs(zoh - ref)) / scale:.1e}")
        diffs = []
        for h in HOLDS:
            new = ss.simulate(model, u, FS, hold=h)
            old = _simulate_reference(model, u, FS, np.zeros(model.order), h)
            dy = np.max(np.abs(new.y - old.y)) / np.max(np.abs(old.y))
            ddy = np.max(np.abs(new.dy - old.dy)) / np.max(np.abs(old.dy))
            diffs.append(f"{h} y {dy:.1e}, dy {ddy:.1e}")
        print("  vs the whole-state recursion (relative): " + "; ".join(diffs))
    model = ss.paper_model()
    u = drive(100_000)
    t = np.arange(u.size) / FS
    sys_c = model.to_control()
    best = interleaved_best(
        {
            "ours": lambda: ss.simulate(model, u, FS, hold="foh"),
            "control": lambda: control.forced_response(sys_c, T=t, U=u),
        },
        rounds=3,
    )
    y_ref = np.squeeze(control.forced_response(sys_c, T=t, U=u).outputs)
    diff = float(np.max(np.abs(ss.simulate(model, u, FS, hold="foh").y - y_ref)))
    print(
        f"simulate (foh) vs control.forced_response, {u.size} samples: "
        f"{best['ours'] * 1e3:.2f} ms vs {best['control'] * 1e3:.1f} ms "
        f"({best['control'] / best['ours']:.0f}x), max |dy| = {diff:.2e} um"
    )
    first = best_of(lambda: ss.simulate(ss.paper_model(), u, FS), repeats=3)
    print(
        f"simulate on a new model (discretization not yet kept): {first * 1e3:.2f} ms "
        f"for {u.size} samples"
    )


def bench_inverse() -> None:
    model = ss.paper_model()
    traj = ss.periodic_trajectory(
        ss.Sawtooth(0.8), frequency_hz=200, amplitude=50, sample_rate_hz=FS, cycles=200
    )
    r = model.relative_degree
    d = np.ascontiguousarray(np.tile(traj.derivatives[: r + 2], (1, 10)))  # 1e6 samples
    n = d.shape[1]
    plan = InversePlan.build(model, FS)
    k = plan.form.ca_r[0] @ plan.form.t_inv
    weights = np.stack(plan.weights)
    # blocks as a producer would hand them over (each its own array), and as column views
    blocks = {size: [d[:, i : i + size].copy() for i in range(0, n, size)] for size in SIZES}
    views = [d[:, i : i + 1000] for i in range(0, n, 1000)]

    def old() -> np.ndarray:
        scaled = plan.form.scale_derivatives(d)
        return kernels.inverse_recursion(
            plan.phi, weights, k[:r], k[r:], plan.form.cab, scaled, np.zeros(4)
        )[0]

    def stream(source: list[np.ndarray]) -> list[np.ndarray]:
        return list(exact_inverse_blocks(model, iter(source), FS))

    y = np.ascontiguousarray(d[0])
    sos = np.array(model.discretize(FS).sos)
    fns = {f"blocks of {size}": (lambda b=blocks[size]: stream(b)) for size in SIZES}
    fns["views of 1000"] = lambda: stream(views)
    fns["sosfilt"] = lambda: scipy.signal.sosfilt(sos, y)
    fns["old recursion"] = old
    best = interleaved_best(fns, rounds=11)
    ref = old()
    same = all(np.array_equal(np.concatenate(stream(b)), ref) for b in [*blocks.values(), views])
    print(f"streamed exact inverse: {model.name}, {n} samples (best of 11 interleaved)")
    for name, t in best.items():
        print(f"  {name:16s} {n / t / 1e6:7.1f} MS/s   ({best['sosfilt'] / t:.2f} x sosfilt's)")
    print(f"  input identical to the old recursion, bit for bit, for every split: {same}")
    build = best_of(lambda: InversePlan.build(ss.paper_model(), FS), repeats=5)
    print(f"  a plan for a new model (a stream's first block): {build * 1e3:.2f} ms")
    ss.feedforward(model, traj, ss.ExactInverse())
    ex = best_of(lambda: ss.feedforward(model, traj, ss.ExactInverse()))
    pe = best_of(lambda: ss.feedforward(model, traj, ss.PeriodicInverse()))
    print(
        f"feedforward, {traj.n_samples} samples: exact inverse {ex * 1e3:.2f} ms, "
        f"periodic inverse {pe * 1e3:.2f} ms"
    )


def main() -> None:
    bench_simulate()
    print()
    bench_inverse()


if __name__ == "__main__":
    main()
