"""Quickstart: the paper's model, a smoothed sawtooth, DC-gain vs exact inverse at 200 Hz.

Run: python examples/quickstart.py [--cycles N]
"""

from __future__ import annotations

import argparse

import numpy as np

import stickslip as ss


def main(cycles: int = 40) -> dict[str, float]:
    model = ss.paper_model()  # Table I: s in rad/ms, V -> um, DC gain 1.40 um/V
    traj = ss.periodic_trajectory(
        ss.Sawtooth(duty=0.8),  # ramp over 80 % of the period, retrace over 20 %
        frequency_hz=200.0,
        amplitude=50.0,  # um
        sample_rate_hz=100_000.0,
        cycles=cycles,
        smoothing=ss.Smoothing(cutoff_hz=500.0),  # Remark 2: zero-phase Butterworth
    )
    last = slice(-500, None)  # the last period (500 samples at 100 kHz)
    errors = {}
    for method in (ss.DCGain(), ss.ExactInverse()):
        ff = ss.feedforward(model, traj, method, limits=ss.InputLimits(-150.0, 150.0))
        y = ss.simulate(model, ff.input, traj.sample_rate_hz, x0=ff.initial_state).y
        errors[ff.method] = float(np.max(np.abs(y[last] - traj.y[last])))
        print(
            f"{ff.method:9s} max |input| {np.max(np.abs(ff.input)):6.2f} V, "
            f"max tracking error {errors[ff.method]:.3g} um"
        )
    return errors


if __name__ == "__main__":
    p = argparse.ArgumentParser()
    p.add_argument("--cycles", type=int, default=40)
    main(p.parse_args().cycles)
