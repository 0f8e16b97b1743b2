"""Time and check the identification: the refined fit against the linear fit it starts from.

Run: ``python benchmarks/bench_fit.py``.

- The paper's case: a 6-pole/4-zero fit (2 + 2 fixed, as in the paper) to 2000 points of the
  Table I response, 10 Hz-1 kHz, with 1 % complex Gaussian noise. Ours is the refined fit
  (vector fitting, then weighted nonlinear least squares from several starts); the named
  baseline is the same vector fit without the refinement (``refine=False``, the fit before
  issue 11). Both are timed in rounds taken in turn (best of each), with their errors against
  the noise-free response. The target: the refined fit under 0.2 s.
- Issue 11's actuator (modes 1.3/2.1 kHz, antiresonance 1.7 kHz, real poles 2.6/3.9 kHz,
  relative degree 2, DC 0.8 um/V; 600 points 20 Hz-5 kHz, 1 % noise): errors of both fits.
- A seeded population of random actuator-like models (``random_actuator``), 600 points, 1 %
  noise: largest relative error over the band and DC-gain error, for both fits.

Nothing is asserted (shared machines are noisy); the numbers are for reading.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

import stickslip as ss

sys.path.insert(0, str(Path(__file__).parent))
from _timing import best_of

from stickslip._identify.fit import fit_errors, fit_model, order_scan
from stickslip._identify.uncertainty import model_uncertainty
from stickslip._identify.workflow import random_actuator
from stickslip._model.paper import PHASE_COMPENSATING_POLES, PHASE_COMPENSATING_ZEROS


def _noisy(g: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    n = rng.standard_normal(g.size) + 1j * rng.standard_normal(g.size)
    return g * (1 + 0.01 * n / np.sqrt(2))


def _interleaved(fns: dict[str, object], rounds: int = 7) -> dict[str, float]:
    """Best time of each function over ``rounds`` rounds taken in turn."""
    best = dict.fromkeys(fns, float("inf"))
    for _ in range(rounds):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()  # type: ignore[operator]
            best[name] = min(best[name], time.perf_counter() - t0)
    return best


def _issue_actuator() -> ss.ActuatorModel:
    def pair(f_hz: float, zeta: float) -> list[complex]:
        w = 2 * np.pi * f_hz / 1e3
        p = complex(-zeta * w, w * np.sqrt(1 - zeta**2))
        return [p, p.conjugate()]

    poles = [*pair(1300, 0.03), *pair(2100, 0.025), -2 * np.pi * 2.6, -2 * np.pi * 3.9]
    zeros = [*pair(1700, 0.02), -2 * np.pi * 6.0, -2 * np.pi * 9.0]
    unit = ss.ActuatorModel.from_zpk(zeros, poles, 1.0, s_unit="rad/ms")
    return ss.ActuatorModel.from_zpk(zeros, poles, 0.8 / unit.dc_gain, s_unit="rad/ms")


def bench_paper() -> None:
    model = ss.paper_model()
    f = np.geomspace(10.0, 1000.0, 2000)
    truth = model.frequency_response(f)
    h = _noisy(truth, np.random.default_rng(0))
    fixed = dict(fixed_zeros=PHASE_COMPENSATING_ZEROS, fixed_poles=PHASE_COMPENSATING_POLES)

    def ours() -> ss.FitResult:
        return fit_model(f, h, n_poles=6, n_zeros=4, **fixed)  # type: ignore[arg-type]

    def baseline() -> ss.FitResult:
        return fit_model(f, h, n_poles=6, n_zeros=4, refine=False, **fixed)  # type: ignore[arg-type]

    times = _interleaved({"ours": ours, "baseline": baseline})
    print("fit 6/4 (2 + 2 fixed), paper model, 2000 points 10 Hz-1 kHz, 1 % noise")
    for label, fn, key in (
        ("refined (vf + nonlinear LS)", ours, "ours"),
        ("baseline: vf, refine=False", baseline, "baseline"),
    ):
        r = fn()
        e = fit_errors(r.model, f, truth)
        print(
            f"  {label:29s} {times[key] * 1e3:7.1f} ms   vs truth: |G/G0 - 1| max "
            f"{e['relative_max']:.4f}, rms {e['relative_rms']:.5f}; |dB| max "
            f"{e['magnitude_db_max']:.3f}, phase max {e['phase_deg_max']:.3f} deg; residual "
            f"{r.residual:.4f}"
        )
    verdict = "met" if times["ours"] < 0.2 else "NOT met"
    print(
        f"  ratio refined / baseline: {times['ours'] / times['baseline']:.2f}x; target "
        f"< 0.2 s: {verdict} ({times['ours'] * 1e3:.0f} ms)"
    )


def bench_issue_actuator() -> None:
    model = _issue_actuator()
    f = np.geomspace(20.0, 5000.0, 600)
    g = model.frequency_response(f)
    print("issue 11's actuator, 600 points 20 Hz-5 kHz, 1 % noise, 6/4 free (3 noise seeds)")
    for label, kw in (("refined", {}), ("vf, refine=False", {"refine": False})):
        for method in ("vf", "sk"):
            errs, dcs, t = [], [], 0.0
            for seed in range(3):
                h = _noisy(g, np.random.default_rng(seed))
                t0 = time.perf_counter()
                r = fit_model(f, h, n_poles=6, n_zeros=4, method=method, **kw)  # type: ignore[arg-type]
                t += time.perf_counter() - t0
                errs.append(float(np.max(np.abs(r.model.frequency_response(f) / g - 1))))
                dcs.append(r.model.dc_gain)
            print(
                f"  {label:17s} {method}: max |G/G0 - 1| {max(errs):.4f}; DC gain "
                f"{min(dcs):.4f}..{max(dcs):.4f} (true 0.8); {t / 3 * 1e3:.0f} ms per fit"
            )


def bench_population(n_models: int = 40) -> None:
    print(f"population of {n_models} random actuators (seed 20260101), 600 points, 1 % noise")
    for label, kw in (("refined", {}), ("vf, refine=False", {"refine": False})):
        rng = np.random.default_rng(20260101)
        errs, dcs, ts = [], [], []
        for _ in range(n_models):
            model, f = random_actuator(rng)
            g = model.frequency_response(f)
            h = _noisy(g, rng)
            t0 = time.perf_counter()
            r = fit_model(f, h, n_poles=model.order, n_zeros=model.zeros.size, **kw)  # type: ignore[arg-type]
            ts.append(time.perf_counter() - t0)
            errs.append(float(np.max(np.abs(r.model.frequency_response(f) / g - 1))))
            dcs.append(abs(r.model.dc_gain / model.dc_gain - 1))
        print(
            f"  {label:17s} max |G/G0 - 1| over the band: worst {max(errs):.4f}, median "
            f"{np.median(errs):.4f}, > 3 %: {sum(e > 0.03 for e in errs)}; DC gain error worst "
            f"{max(dcs):.4f}; time median {np.median(ts) * 1e3:.0f} ms, worst "
            f"{max(ts) * 1e3:.0f} ms"
        )


def main() -> None:
    bench_paper()
    bench_issue_actuator()
    bench_population()
    model = ss.paper_model()
    f = np.geomspace(10.0, 1000.0, 2000)
    truth = model.frequency_response(f)
    h = _noisy(truth, np.random.default_rng(0))
    fixed = dict(fixed_zeros=PHASE_COMPENSATING_ZEROS, fixed_poles=PHASE_COMPENSATING_POLES)
    t = best_of(lambda: fit_model(f, h, n_poles=4, n_zeros=2, target="magnitude"), repeats=3)
    low = fit_model(f, h, n_poles=4, n_zeros=2, target="magnitude")
    e = fit_errors(low.model, f, truth)
    print(
        f"fit 4/2 magnitude (lower-order), 2000 points: {t * 1e3:.1f} ms; vs truth: |dB| max "
        f"{e['magnitude_db_max']:.2f}, phase max {e['phase_deg_max']:.1f} deg at "
        f"{e['phase_deg_max_at_hz']:.0f} Hz"
    )
    t = best_of(
        lambda: order_scan(f, h, poles=range(4, 8), zeros=range(2, 5), **fixed),  # type: ignore[arg-type]
        repeats=1,
    )
    print(f"order scan 4..7 poles x 2..4 zeros: {t * 1e3:.0f} ms")
    t = best_of(lambda: model_uncertainty(model, f, h), repeats=3)
    u = model_uncertainty(model, f, h)
    print(f"model uncertainty, 2000 points: {t * 1e3:.0f} ms; {u.reason}")


if __name__ == "__main__":
    main()
