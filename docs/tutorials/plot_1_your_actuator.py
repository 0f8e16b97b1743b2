"""
Your own actuator, end to end
=============================

The paper's Fig. 3 workflow on an actuator of your own: excite it, measure its response, estimate
the frequency response, fit a model, invert the model for the driving waveform, export the input
for a DAC, and iterate on what the model still misses. Here the "measurements" are simulated: the
paper's model with sensor noise stands in for the hardware in the identification, and a "true"
actuator (hysteresis, creep, a shifted resonance, noise) in the iterations. Each step names the
command that does the same from files.
"""

# %%
# 1. Excite
# ---------
# A multisine with lines every 4 Hz from 10 Hz to 2 kHz fills the amplifier range
# (-150 to 150 V) with a low crest factor; six periods of 0.25 s at 20 kHz, the first one to be
# dropped as the transient. ``write_excitation`` writes the CSV you play (``time_s,input``) and
# a JSON sidecar that the estimate reads back.
#
# .. code-block:: sh
#
#    stickslip excite --kind multisine --band-hz 10:2000 --duration-s 0.25 --periods 6 -o EXC.csv

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import stickslip as ss

tmp = tempfile.TemporaryDirectory(prefix="stickslip-tutorial-")  # nothing lands in your folder
work = Path(tmp.name)
exc = ss.multisine(10.0, 2000.0, 0.25, 20_000.0, periods=6)
ss.write_excitation(exc, work / "EXC.csv")
print(exc)

# %%
# 2. Measure
# ----------
# On hardware: play ``EXC.csv`` and record ``time_s,input,output`` at the same rate. Here the
# actuator is the paper's model, played with a smooth (cubic) reconstruction of the samples,
# plus 0.05 um of sensor noise.
#
# .. code-block:: sh
#
#    stickslip simulate EXC.csv --hold cubic --noise 0.05 -o RECORDS.csv

actuator = ss.paper_model()
rng = np.random.default_rng(1)
y = ss.simulate(actuator, exc.u, exc.sample_rate_hz, hold="cubic").y
y = y + rng.normal(0.0, 0.05, y.size)

# %%
# 3. Estimate
# -----------
# Whole periods of a multisine: a rectangular window, the first period dropped, the average
# over the others and the noise from their spread.
#
# .. code-block:: sh
#
#    stickslip estimate RECORDS.csv -o FRF.csv

frd = ss.estimate_periodic_response(
    exc.u, y, exc.sample_rate_hz, period_samples=5000, band_hz=(10.0, 2000.0)
)
print(frd)
print(f"median relative noise {np.median(frd.relative_noise):.2%}")

# %%
# 4. Fit
# ------
# Six poles and four zeros over 10 Hz - 1 kHz, with the pairs the paper places beyond the
# measured band (the double zero at 15 kHz and the double pole at 1.9 kHz) held fixed, in
# rad/ms as Table I writes them. ``identify`` also fits the lower-order model without the fixed
# pairs and estimates where the model can be trusted.
#
# .. code-block:: sh
#
#    stickslip fit FRF.csv --poles 6 --zeros 4 --band-hz 10:1000 \
#        --fixed-zeros -94.248,-94.248 --fixed-poles -11.938,-11.938 -o model.toml

ident = ss.identify(
    frd,
    n_poles=6,
    n_zeros=4,
    band_hz=(10.0, 1000.0),
    fixed_zeros=[-94.248, -94.248],
    fixed_poles=[-11.938, -11.938],
)
model = ident.model
ss.save_model(model, work / "model.toml")
for f0, zeta in model.resonances():
    print(f"resonance {f0:.1f} Hz, damping ratio {zeta:.4f}")
print(
    f"DC gain {model.dc_gain:.5g} {model.unit}; magnitude error max "
    f"{ident.errors['magnitude_db_max']:.3g} dB, phase error max "
    f"{ident.errors['phase_deg_max']:.3g} deg; recommended smoothing cutoff "
    f"{ident.uncertainty.recommended_cutoff_hz:.0f} Hz"
)

fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
fine = np.geomspace(10.0, 2000.0, 800)
ax1.semilogx(frd.frequency_hz, 20 * np.log10(np.abs(frd.response)), ".", ms=2, label="measured")
ax2.semilogx(frd.frequency_hz, np.degrees(np.unwrap(np.angle(frd.response))), ".", ms=2)
for label, m in (("fit", model), ("lower-order fit", ident.lower_order.model)):
    g = m.frequency_response(fine)
    ax1.semilogx(fine, 20 * np.log10(np.abs(g)), label=label)
    ax2.semilogx(fine, np.degrees(np.unwrap(np.angle(g))))
ax1.set_ylabel("magnitude (dB re 1 um/V)")
ax2.set_ylabel("phase (deg)")
ax2.set_xlabel("frequency (Hz)")
ax1.legend()
fig.tight_layout()

# %%
# 5. Invert
# ---------
# The fitted model inverted for a 200 Hz sawtooth (ramp over 80 % of the period, 50 um, the
# 500 Hz smoothing of Remark 2), within the amplifier range. Played through the actuator (here
# the paper's model again), the exact inverse tracks where the DC-gain drive misses by about
# 19 um.
#
# .. code-block:: sh
#
#    stickslip invert --model model.toml --waveform sawtooth --frequency-hz 200 --amplitude 50 \
#        --duty 0.8 --input-range -150:150 -o drive.csv
#
# ``drive.csv`` (``time_s,desired,input,simulated``) is what your DAC plays, with
# ``drive.json`` stating the settings and units.

traj = ss.periodic_trajectory(
    ss.Sawtooth(duty=0.8),
    frequency_hz=200.0,
    amplitude=50.0,
    sample_rate_hz=100_000.0,
    cycles=4,
    smoothing=ss.Smoothing(cutoff_hz=500.0),
)
limits = ss.InputLimits(-150.0, 150.0)
fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
for method in (ss.DCGain(), ss.ExactInverse()):
    ff = ss.feedforward(model, traj, method, limits=limits)
    out = ss.simulate(actuator, ff.input, traj.sample_rate_hz, x0=ff.initial_state)
    err = np.max(np.abs(out.y - traj.y))
    print(f"{ff.method:8s} peak input {np.max(np.abs(ff.input)):5.1f} V, max error {err:.3g} um")
    ax1.plot(1e3 * traj.t_s, ff.input, label=ff.method)
    ax2.plot(1e3 * traj.t_s, out.y, label=ff.method)
ax2.plot(1e3 * traj.t_s, traj.y, "k:", label="desired")
ax1.set_ylabel("input (V)")
ax2.set_ylabel("tip (um)")
ax2.set_xlabel("time (ms)")
ax1.legend()
ax2.legend()
fig.tight_layout()

# %%
# 6. Export
# ---------
# A DAC holds each sample until the next (a zero-order hold), and a waveform generator plays a
# stored loop over and over. ``looped_drive`` computes the input for the DAC's hold, in three
# segments: a ramp-in from rest, a loop of whole samples holding whole periods (played as often
# as wanted), and a ramp-out back to rest; ``quantize`` turns it into the DAC's integer codes
# (here 16 bits over -10 to 10 V into an amplifier of gain 15). ``stickslip export`` writes the
# codes as CSV, NPY, WAV or raw binary with a JSON sidecar.
#
# .. code-block:: sh
#
#    stickslip export --model model.toml --waveform sawtooth --frequency-hz 200 --amplitude 50 \
#        --duty 0.8 --dac-range -10:10 --dac-bits 16 --amplifier-gain 15 -o drive.wav

drive = ss.looped_drive(
    model,
    ss.Sawtooth(duty=0.8),
    ss.ExactInverse(hold="zoh"),
    frequency_hz=200.0,
    amplitude=50.0,
    sample_rate_hz=100_000.0,
    limits=limits,
)
codes = ss.quantize(drive.input, ss.DAC(-10.0, 10.0, bits=16, amplifier_gain=15.0))
print({name: (stop - start) for name, (start, stop) in drive.segments.items()}, "samples")
played = ss.simulate(actuator, codes.played, 100_000.0, hold="zoh").y  # what the DAC plays
start, stop = drive.segments["loop"]
print(
    f"codes {codes.codes.dtype}, largest quantization error {codes.max_error:.2g} V; in the loop "
    f"the tip follows the sawtooth to {np.max(np.abs(played - drive.desired)[start:stop]):.2g} um"
)

# %%
# 7. Iterate
# ----------
# A real actuator is not its model: creep, hysteresis and a resonance a little off leave an
# error the model cannot see. Inversion-based iterative control corrects the input harmonic by
# harmonic from each measured period (the model-based law of Tien, Zou and Devasia, with its
# convergence condition checked per harmonic). The simulated "true" actuator is calibrated so
# that plain inversion leaves about the paper's measured 1.6 um at 200 Hz.
#
# .. code-block:: sh
#
#    stickslip iterate --state it --init --model model.toml --frequency-hz 200 --amplitude 50 \
#        --duty 0.8
#    # play it/input_0.csv, record the output, then, for each measurement:
#    stickslip iterate --state it --measured measured_0.csv     # writes it/input_1.csv
#
# (``stickslip simulate it/input_0.csv --true-actuator paper -o measured_0.csv`` stands in for
# the hardware.)

true_actuator = ss.paper_true_actuator()
state, _ = ss.start_iteration(model, traj)
reports = ss.run_iterations(state, lambda u: true_actuator.respond(u, traj.sample_rate_hz), 4)
for r in reports:
    print(f"measured with input {r.iteration - 1}: max error {r.max_error:.3g} {r.unit}")

fig, ax = plt.subplots(figsize=(7, 3))
ax.semilogy([r.iteration - 1 for r in reports], [r.max_error for r in reports], "o-")
ax.set_xlabel("iteration")
ax.set_ylabel("max tracking error (um)")
ax.set_xticks(range(len(reports)))
fig.tight_layout()

# %%
# The files of this run are in a temporary folder; the model file reads back as it was written:

print(ss.load_model(work / "model.toml"))
tmp.cleanup()
