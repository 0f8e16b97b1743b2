"""Time the identification: a 6-pole/4-zero fit (2 + 2 fixed, as in the paper) to 2000 points.

Run: ``python benchmarks/bench_fit.py``. The data are the paper's Table I response, 10 Hz-1 kHz,
with 1 % complex Gaussian noise. Prints the best-of-5 time and the fit errors against the
noise-free response; nothing is asserted (shared machines are noisy).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import stickslip as ss

sys.path.insert(0, str(Path(__file__).parent))
from _timing import best_of

from stickslip._identify.fit import fit_errors, fit_model, order_scan
from stickslip._identify.uncertainty import model_uncertainty
from stickslip._model.paper import PHASE_COMPENSATING_POLES, PHASE_COMPENSATING_ZEROS


def main() -> None:
    model = ss.paper_model()
    f = np.geomspace(10.0, 1000.0, 2000)
    truth = model.frequency_response(f)
    rng = np.random.default_rng(0)
    noise = rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)
    h = truth * (1 + 0.01 * noise / np.sqrt(2))
    fixed = dict(fixed_zeros=PHASE_COMPENSATING_ZEROS, fixed_poles=PHASE_COMPENSATING_POLES)
    for method in ("sk", "vf"):
        result = fit_model(f, h, n_poles=6, n_zeros=4, method=method, **fixed)  # type: ignore[arg-type]
        t = best_of(lambda m=method: fit_model(f, h, n_poles=6, n_zeros=4, method=m, **fixed))  # type: ignore[misc]
        e = fit_errors(result.model, f, truth)
        res = ", ".join(f"{fn:.2f} Hz / zeta {z:.4f}" for fn, z in result.model.resonances())
        print(
            f"fit 6/4 ({method}), 2000 points: {t * 1e3:.1f} ms, {result.iterations} iterations; "
            f"vs truth: |dB| max {e['magnitude_db_max']:.3f}, phase max {e['phase_deg_max']:.3f} "
            f"deg; residual {result.residual:.4f}; {res}"
        )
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
