"""
Choosing a drive for speed
==========================

How fast a stick-slip motor runs depends on the drive: the waveform's frequency, amplitude and
smoothing, and how the input is computed. This tutorial sweeps the driving frequency on the
calibrated paper device (the paper's Fig. 8, at a few frequencies), lets ``design`` pick the
fastest drive for each method within the amplifier range, and compares the feedforward methods
at one frequency. The grids are small so that the page builds quickly; the same calls take any
grid, on local processes or a Dask cluster.
"""

# %%
# The device and its drive
# ------------------------
# The shipped device file is the paper's glass disk on three actuators, calibrated to the
# speeds the paper reports (friction coefficients, inertia, contact radius and the ramp
# fraction were fitted). The actuator model is Table I.

import matplotlib.pyplot as plt

import stickslip as ss

model = ss.paper_model()
device, drive = ss.load_device(ss.paper_device_path())
print(device.body)
print(device.friction)
print(drive)

# %%
# A speed sweep
# -------------
# Each point is the mean speed of the settled motor: the actuator on its periodic steady state,
# then the body on its own. ``executor="serial"`` computes in this process; the default uses
# local processes and ``scheduler=`` a Dask cluster (``stickslip sweep --out DIR`` writes the
# same as ``speed.csv``, ``speed.png`` and ``sweep.json``, journaled and resumable).

freqs = [40.0, 80.0, 120.0, 160.0, 200.0]
sweep = ss.speed_sweep(
    device,
    model,
    drive,
    frequencies_hz=freqs,
    methods=["dc-gain", "inverse"],
    executor="serial",
    progress=False,
)
print(sweep)
speed = {
    m: [r["speed"] for t, r in zip(sweep.tasks, sweep.results, strict=True) if t["method"] == m]
    for m in ("dc-gain", "inverse")
}
for f, dc, inv in zip(freqs, speed["dc-gain"], speed["inverse"], strict=True):
    print(f"{f:5.0f} Hz: DC gain {dc:7.3f}, inverse {inv:6.3f} {device.speed_unit}")
fig, ax = plt.subplots(figsize=(7, 3.5))
ax.plot(freqs, speed["dc-gain"], "d--", label="DC gain")
ax.plot(freqs, speed["inverse"], "o-", label="inverse")
ax.axhline(0.0, color="0.6", lw=0.8)
ax.set_xlabel("driving frequency (Hz)")
ax.set_ylabel(f"speed ({device.speed_unit})")
ax.legend()
fig.tight_layout()

# %%
# The DC-gain drive is fastest near 120 Hz and runs backwards at 200 Hz: the ringing actuator
# no longer carries the disk through the ramp. The inverse keeps the tip on the sawtooth, so
# the speed keeps rising with the frequency. (On the paper's hardware the DC-gain curve peaks at
# 80 Hz; the rigid-tip friction model calibrated here puts its peak near 120 Hz, as the
# reproduction report discusses.)
#
# Designing the drive
# -------------------
# ``design`` searches the frequencies (and, if given, amplitudes and smoothing cutoffs) for
# the fastest forward speed of each method within the amplifier range, and reports what
# inversion gains over the DC-gain drive (``stickslip design`` on the command line).

best = ss.design(
    device,
    model,
    drive,
    frequencies_hz=[80.0, 120.0, 160.0, 200.0, 240.0],
    methods=["dc-gain", "inverse"],
    amplitudes=[40.0, 50.0],
    limits=ss.InputLimits(-150.0, 150.0),
    executor="serial",
    progress=False,
)
for method, row in best.best.items():
    print(
        f"{method:8s} fastest at {row['frequency_hz']:g} Hz, amplitude {row['amplitude']:g} um: "
        f"{row['speed']:.3f} {best.unit} (peak input {row['peak_input']:.1f} V)"
    )
print(f"inversion is {best.gain_over_dc:.2f} times as fast as the DC-gain drive")

# %%
# Comparing methods
# -----------------
# At 200 Hz, the usual alternatives to exact inversion: input shaping (ZVD shapers on the
# two resonances, applied to the DC-gain drive), ZPETC on the sampled model, and optimal
# inversion with a small input weight. ``compare`` reports the tracking error, the peak input
# and the device speed of each (``stickslip compare`` writes them as CSV, JSON and a figure).

rows = ss.compare(
    model,
    device,
    drive,
    frequencies_hz=[200.0],
    methods=["dc-gain", "input-shaping", "zpetc", "inverse", "optimal"],
)
print(f"{'method':>14} {'max error (um)':>15} {'peak input (V)':>15} {'speed':>8}")
for r in rows:
    print(f"{r.method:>14} {r.max_error:15.3g} {r.peak_input:15.1f} {r.speed:8.3f}")
