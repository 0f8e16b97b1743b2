"""Time the device simulator on the intended sweep: 18 frequencies x 0.3 s at 100 kHz samples.

Run: ``python benchmarks/bench_device.py``. The tip follows a sawtooth (50 µm, ramp fraction 0.8)
smoothed by a zero-phase 4th-order 500 Hz Butterworth magnitude, built as a Fourier series.
"""

from __future__ import annotations

import time

import numpy as np

from stickslip._device.bodies import RotaryDisk
from stickslip._device.friction import Coulomb, LuGre
from stickslip._device.simulate import simulate_device


def smoothed_sawtooth(freq_hz, fs_hz, duration_s, amp=50e-6, rho=0.8, fc=500.0, order=4):
    w = 2 * np.pi * freq_hz
    k = np.arange(1, int(np.ceil(20 * fc / freq_hz)) + 1)
    dy = amp * (1 - np.exp(-2j * np.pi * k * rho)) * freq_hz**2 / (1j * k * w * rho * (1 - rho))
    c = 2 * dy / (1j * k * w) / np.sqrt(1 + (k * freq_hz / fc) ** (2 * order))
    t = np.arange(int(duration_s * fs_hz) + 1) / fs_hz
    x = np.empty(t.size)
    v = np.empty(t.size)
    for i in range(0, t.size, 2048):
        e = np.exp(1j * np.outer(t[i : i + 2048], k * w))
        x[i : i + 2048] = amp / 2 + (e @ c).real
        v[i : i + 2048] = (e @ (1j * k * w * c)).real
    return x, v


def main() -> None:
    disk = RotaryDisk.paper_like()
    fs_hz, dur = 100e3, 0.3
    freqs = np.linspace(30, 200, 18)
    tips = [smoothed_sawtooth(f, fs_hz, dur) for f in freqs]
    # (law, scheme, actuator gains): None is identical actuators (one lumped contact), else the
    # three actuators' tips scaled by these gains (three contacts: "timestep", general "expmid")
    differing = (1.0, 1.0, 0.95)
    runs: tuple[tuple[Coulomb | LuGre, str, tuple[float, ...] | None], ...] = (
        (Coulomb(), "auto", None),
        (Coulomb(), "auto", differing),
        (LuGre(), "auto", None),
        (LuGre(), "auto", differing),
        (LuGre(), "sdirk2", None),
    )
    n = sum(x.size for x, _ in tips)
    for fr, scheme, gains in runs:

        def drive(x: np.ndarray, v: np.ndarray, gains=gains) -> tuple[np.ndarray, np.ndarray]:
            if gains is None:
                return x, v
            g = np.asarray(gains)[:, None]
            return g * x, g * v

        x, v = drive(*tips[0])
        simulate_device(disk, x[..., :100], v[..., :100], fs_hz, friction=fr, scheme=scheme)
        driven = [drive(x, v) for x, v in tips]
        t0 = time.perf_counter()
        results = [
            simulate_device(
                disk,
                x,
                v,
                fs_hz,
                friction=fr,
                period_s=1 / f,
                initial_velocity=float(np.ravel(v)[0]) / disk.contact_radius_m,
                scheme=scheme,
            )
            for f, (x, v) in zip(freqs, driven, strict=True)
        ]
        dt = time.perf_counter() - t0
        speeds = [r.mean_speed() for r in results]
        tips_txt = "identical" if gains is None else f"gains {gains}"
        print(
            f"{fr.name:8s} {results[0].scheme:8s} {tips_txt:22s} {dt * 1e3:8.1f} ms for 18 x "
            f"{dur} s ({dt / n * 1e9:.0f} ns/sample); speeds rad/s: {np.round(speeds, 3)}"
        )


if __name__ == "__main__":
    main()
