"""Time the device simulator on the intended sweep: 18 frequencies x 0.3 s at 100 kHz samples.

Run: ``python benchmarks/bench_device.py``. The tip follows a sawtooth (50 µm, ramp fraction 0.8)
smoothed by a zero-phase 4th-order 500 Hz Butterworth magnitude, built as a Fourier series.
The Coulomb runs are repeated with a varying normal force (issue 14's normal-force modulation:
a tilt coupling ``z = TILT * y_tip``, ``N = N0 + m_i z''``, from the same series), timed
against the static load in the same run.
"""

from __future__ import annotations

import time

import numpy as np

from stickslip._device.bodies import RotaryDisk
from stickslip._device.friction import Coulomb, LuGre
from stickslip._device.simulate import simulate_device

TILT = -0.05  # vertical per tangential tip motion of the coupled runs (N / N0 0.57-1.43 at 200 Hz)


def smoothed_sawtooth(freq_hz, fs_hz, duration_s, amp=50e-6, rho=0.8, fc=500.0, order=4):
    w = 2 * np.pi * freq_hz
    k = np.arange(1, int(np.ceil(20 * fc / freq_hz)) + 1)
    dy = amp * (1 - np.exp(-2j * np.pi * k * rho)) * freq_hz**2 / (1j * k * w * rho * (1 - rho))
    c = 2 * dy / (1j * k * w) / np.sqrt(1 + (k * freq_hz / fc) ** (2 * order))
    t = np.arange(int(duration_s * fs_hz) + 1) / fs_hz
    x = np.empty(t.size)
    v = np.empty(t.size)
    a = np.empty(t.size)
    for i in range(0, t.size, 2048):
        e = np.exp(1j * np.outer(t[i : i + 2048], k * w))
        x[i : i + 2048] = amp / 2 + (e @ c).real
        v[i : i + 2048] = (e @ (1j * k * w * c)).real
        a[i : i + 2048] = (e @ (-((k * w) ** 2) * c)).real
    return x, v, a


def main() -> None:
    disk = RotaryDisk.paper_like()
    fs_hz, dur = 100e3, 0.3
    freqs = np.linspace(30, 200, 18)
    series = [smoothed_sawtooth(f, fs_hz, dur) for f in freqs]
    tips = [(x, v) for x, v, _ in series]
    n0 = disk.normal_force_n / disk.n_actuators
    loads = [n0 + disk.mass_kg / disk.n_actuators * TILT * a for _, _, a in series]
    # (law, scheme, actuator gains): None is identical actuators (one lumped contact), else the
    # three actuators' tips scaled by these gains (three contacts: "timestep", general "expmid")
    differing = (1.0, 1.0, 0.95)
    # (law, scheme, actuator gains, normal force varying)
    runs: tuple[tuple[Coulomb | LuGre, str, tuple[float, ...] | None, bool], ...] = (
        (Coulomb(), "auto", None, False),
        (Coulomb(), "auto", None, True),
        (Coulomb(), "auto", differing, False),
        (Coulomb(), "auto", differing, True),
        (LuGre(), "auto", None, False),
        (LuGre(), "auto", differing, False),
        (LuGre(), "sdirk2", None, False),
    )
    n = sum(x.size for x, _ in tips)
    static_ms: dict[tuple[str, tuple[float, ...] | None], float] = {}
    for fr, scheme, gains, varying in runs:

        def drive(x: np.ndarray, v: np.ndarray, gains=gains) -> tuple[np.ndarray, np.ndarray]:
            if gains is None:
                return x, v
            g = np.asarray(gains)[:, None]
            return g * x, g * v

        x, v = drive(*tips[0])
        # each tip's own vertical acceleration: the gains scale the dynamic part of the load
        normals = [n0 + drive(nf - n0, nf)[0] if varying else None for nf in loads]
        nf0 = None if normals[0] is None else normals[0][..., :100]
        simulate_device(
            disk, x[..., :100], v[..., :100], fs_hz, friction=fr, scheme=scheme, normal_force_n=nf0
        )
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
                normal_force_n=nf,
            )
            for f, (x, v), nf in zip(freqs, driven, normals, strict=True)
        ]
        dt = time.perf_counter() - t0
        speeds = [r.mean_speed() for r in results]
        tips_txt = "identical" if gains is None else f"gains {gains}"
        key = (fr.name + results[0].scheme, gains)
        extra = ""
        if varying:
            extra = f", N(t) varying: {dt * 1e3 / static_ms[key]:.2f}x the static load's time"
        else:
            static_ms[key] = dt * 1e3
        print(
            f"{fr.name:8s} {results[0].scheme:8s} {tips_txt:22s} {dt * 1e3:8.1f} ms for 18 x "
            f"{dur} s ({dt / n * 1e9:.0f} ns/sample){extra}; speeds rad/s: {np.round(speeds, 3)}"
        )


if __name__ == "__main__":
    main()
