"""Hardware output: the drive stream's cost per block against the block's real time, and the
export's pieces.

Run: ``python benchmarks/bench_output.py``. Target (issue 12): a 1000-sample block at 100 kHz
(10 ms of output) comes out far inside its 10 ms, steady and during a change. Measured in the
same run, interleaved round after round (the machine is shared): the stream's block (steady,
and inside a frequency transition), and two baselines, the existing streaming exact inverse
for the smooth reconstruction (``exact_inverse_blocks``, given the block's derivatives) and
the offline held inverse of the same samples (``HeldInverse.move``). The accuracy check that
makes it fair: the streamed input, played through the zero-order hold, gives the planned
output. Nothing is asserted.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

import stickslip as ss
from stickslip._feedforward.exact import exact_inverse_blocks
from stickslip._feedforward.held import HeldInverse

sys.path.insert(0, str(Path(__file__).parent))

FS = 100_000.0
BLOCK = 1000
ROUNDS = 7
PER_ROUND = 20


def _stream(start: str = "periodic") -> ss.DriveStream:
    return ss.DriveStream(
        ss.paper_model(),
        ss.Sawtooth(0.8),
        frequency_hz=200.0,
        amplitude=50.0,
        sample_rate_hz=FS,
        block_samples=BLOCK,
        start=start,
    )


def main() -> None:
    model = ss.paper_model()
    steady = _stream()
    moving = _stream()
    for s in (steady, moving):  # compile and warm up
        s.read()
    traj = ss.periodic_trajectory(
        ss.Sawtooth(0.8), frequency_hz=200.0, amplitude=50.0, sample_rate_hz=FS, cycles=2,
    )  # fmt: skip
    deriv = np.asarray(traj.derivatives[: model.relative_degree + 2, :BLOCK])
    inv = HeldInverse.of(model, FS, "zoh")
    y_block = np.asarray(traj.y[:BLOCK])
    import itertools

    gen = exact_inverse_blocks(model, itertools.repeat(deriv), FS)
    next(gen)
    inv.move(y_block)

    # keep ``moving`` inside transitions: a new change whenever the last one is nearly done
    def moving_block() -> None:
        if moving.horizon - moving.samples_played <= moving.preview_samples + BLOCK:
            f = 180.0 if moving.frequency_hz == 200.0 else 200.0
            moving.change(frequency_hz=f, transition_s=0.2)
        moving.read()

    runs = {
        "stream, steady": steady.read,
        "stream, in a transition": moving_block,
        "exact_inverse_blocks (cubic)": lambda: next(gen),
        "HeldInverse.move (offline)": lambda: inv.move(y_block),
    }
    best = {k: np.inf for k in runs}
    mean = {k: 0.0 for k in runs}
    for _ in range(ROUNDS):
        for name, fn in runs.items():
            t0 = time.perf_counter()
            for _ in range(PER_ROUND):
                fn()
            t = (time.perf_counter() - t0) / PER_ROUND
            best[name] = min(best[name], t)
            mean[name] += t / ROUNDS
    budget = BLOCK / FS
    print(f"output: {BLOCK}-sample blocks at {FS:g} Hz ({budget * 1e3:g} ms of output each)")
    for name in runs:
        print(
            f"  {name:32s} best {best[name] * 1e3:7.3f} ms  mean {mean[name] * 1e3:7.3f} ms  "
            f"({budget / best[name]:6.1f}x faster than real time)"
        )
    print(
        f"  ratio stream (steady) / exact_inverse_blocks: "
        f"{best['stream, steady'] / best['exact_inverse_blocks (cubic)']:.2f}"
    )
    # accuracy: the streamed input through the zero-order hold gives the planned output
    check = _stream("rest")
    us, ys = [], []
    for i in range(40):
        if i == 8:
            check.change(frequency_hz=180.0, direction="backward")
        us.append(check.read())
        ys.append(check.last_desired)
    u, y_d = np.concatenate(us), np.concatenate(ys)
    y = ss.simulate(model, u, FS, hold="zoh").y
    print(
        f"  check: 40 blocks from rest with a change of frequency and direction, "
        f"max |y - y_d| = {np.max(np.abs(y - y_d)):.2e} um"
    )
    # the export's pieces, for reading
    t0 = time.perf_counter()
    drive = ss.looped_drive(
        model,
        ss.Sawtooth(0.8),
        ss.ExactInverse(hold="zoh"),
        frequency_hz=180.0,
        amplitude=50.0,
        sample_rate_hz=FS,
    )
    t_drive = time.perf_counter() - t0
    t0 = time.perf_counter()
    ss.quantize(drive.input, ss.DAC())
    t_q = time.perf_counter() - t0
    print(
        f"  export pieces: looped_drive ({drive.input.size} samples) {t_drive * 1e3:.0f} ms, "
        f"quantize {t_q * 1e3:.2f} ms"
    )


if __name__ == "__main__":
    main()
