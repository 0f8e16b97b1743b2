"""
Non-minimum-phase actuators
===========================

The paper's actuator is minimum phase: all its zeros are in the left half plane, so the
internal dynamics of Eq. (9) is stable and the exact inverse runs forward in time. A sensor
that is not at the actuator's tip, or a flexible mount, can put zeros in the right half plane.
Such a model has the same magnitude response as one with mirrored zeros, but its causal inverse
grows without bound. This tutorial shows why :class:`~stickslip.ExactInverse` refuses it and
the inverses that work: the periodic inverse, the noncausal stable inverse (which acts before
the motion) and the preview inverse (which needs the trajectory a little ahead).
"""

# %%
# A non-minimum-phase actuator
# ----------------------------
# Mirror the paper's complex zero pair (466 Hz) into the right half plane. The magnitude
# response does not change at all; the phase does.

import subprocess
import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import stickslip as ss

paper = ss.paper_model()
zeros = paper.zeros.copy()
zeros[:2] = -zeros[:2].real + 1j * zeros[:2].imag
nmp = ss.ActuatorModel.from_zpk(
    zeros, paper.poles, paper.gain, s_unit="rad/ms", name="mirrored z1,2"
)
print(nmp.zeros, "minimum phase:", nmp.is_minimum_phase)
f = np.geomspace(10.0, 3000.0, 600)
ratio = np.abs(nmp.frequency_response(f)) / np.abs(paper.frequency_response(f))
print(f"|G_nmp / G_paper| between {ratio.min():.12f} and {ratio.max():.12f}")

fig, ax = plt.subplots(figsize=(7, 3))
for m in (paper, nmp):
    ax.semilogx(f, np.degrees(np.unwrap(np.angle(m.frequency_response(f)))), label=m.name)
ax.set_xlabel("frequency (Hz)")
ax.set_ylabel("phase (deg)")
ax.legend()
fig.tight_layout()

# %%
# Why the exact inverse refuses it
# --------------------------------
# The eigenvalues of the internal dynamics are the zeros (:class:`~stickslip.NormalForm`):
# with zeros at :math:`+0.118 \pm 2.92j` rad/ms, integrating Eq. (9) forward grows like
# :math:`e^{0.118 t}` (t in ms), a factor of about 1e5 in 0.1 s. The method declares it
# (``minimum_phase_only``) and :func:`~stickslip.feedforward` refuses before solving, naming
# the methods that do work.

form = ss.NormalForm.of(nmp)
eig = np.linalg.eigvals(form.a_eta * form.time_scale) / 1e3  # rad/ms
print("eigenvalues of the internal dynamics (rad/ms):", np.round(np.sort_complex(eig), 4))
print("ExactInverse.minimum_phase_only =", ss.ExactInverse.minimum_phase_only)

traj = ss.periodic_trajectory(
    ss.Sawtooth(duty=0.8), frequency_hz=200.0, amplitude=50.0, sample_rate_hz=100_000.0, cycles=4
)
try:
    ss.feedforward(nmp, traj, ss.ExactInverse())
except ss.StickslipError as exc:
    print("refused:", exc)

# %%
# The periodic and the noncausal inverse
# --------------------------------------
# For a periodic waveform the bounded inverse exists for any zeros: harmonic by harmonic,
# :math:`U_k = Y_k / G(j\omega_k)` (:class:`~stickslip.PeriodicInverse`). The noncausal stable
# inverse of Devasia, Chen and Paden (:class:`~stickslip.NoncausalInverse`) splits the internal
# dynamics into its stable part, integrated forward, and its unstable part, integrated
# backward from the future; on a periodic trajectory both give the periodic steady state.

for method in (ss.PeriodicInverse(), ss.NoncausalInverse()):
    ff = ss.feedforward(nmp, traj, method)
    y = ss.simulate(nmp, ff.input, traj.sample_rate_hz, x0=ff.initial_state).y
    print(f"{ff.method:9s} max tracking error {np.max(np.abs(y - traj.y)):.2g} um")

# %%
# Preview
# -------
# Online, the backward integral can only look ahead as far as the trajectory is known.
# :class:`~stickslip.PreviewInverse` truncates it to a preview time :math:`T_p`; the error left
# decays like :math:`e^{-0.118\, T_p}` (ms), and :func:`~stickslip.preview_needed_s` gives the
# preview an accuracy needs.

print(f"preview for 1e-6 of the unstable transient: {ss.preview_needed_s(nmp, 1e-6):.3f} s")
previews = [0.005, 0.01, 0.02, 0.05, 0.1, 0.15]
errors = []
for tp in previews:
    ff = ss.feedforward(nmp, traj, ss.PreviewInverse(preview_s=tp))
    y = ss.simulate(nmp, ff.input, traj.sample_rate_hz, x0=ff.initial_state).y
    errors.append(np.max(np.abs(y - traj.y)))
    print(f"preview {1e3 * tp:5.0f} ms: max tracking error {errors[-1]:.2g} um")
fig, ax = plt.subplots(figsize=(7, 3))
ax.semilogy(1e3 * np.array(previews), errors, "o-")
ax.set_xlabel("preview (ms)")
ax.set_ylabel("max tracking error (um)")
fig.tight_layout()

# %%
# A finite move: acting before the motion
# ---------------------------------------
# A move that starts and ends at rest needs room for the noncausal input: it starts before the
# output moves (pre-actuation) and goes on after it stops. The method states how much
# (``finite_move_rest``); ``stickslip invert --method noncausal`` adds that rest by itself.

rest = ss.NoncausalInverse().finite_move_rest(nmp)
print(f"pre-actuation {1e3 * rest.before_s:.0f} ms, post-actuation {1e3 * rest.after_s:.0f} ms")
with tempfile.TemporaryDirectory() as tmp:
    ss.save_model(nmp, Path(tmp) / "nmp.toml")
    command = [
        sys.executable, "-m", "stickslip", "invert", "--model", str(Path(tmp) / "nmp.toml"),
        "--method", "noncausal", "--waveform", "sawtooth", "--duty", "0.8",
        "--frequency-hz", "200", "--amplitude", "50", "--cycles", "3",
        "-o", str(Path(tmp) / "drive.csv"),
    ]  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True, check=True)
    print(done.stdout.replace(tmp, "."))
    t_s, desired, u, simulated = np.loadtxt(Path(tmp) / "drive.csv", delimiter=",", skiprows=1).T

moving = np.flatnonzero(np.abs(desired) > 1e-3 * np.abs(desired).max())
acting = np.flatnonzero(np.abs(u) > 1e-3 * np.abs(u).max())
print(f"the input starts {1e3 * (t_s[moving[0]] - t_s[acting[0]]):.0f} ms before the motion")
fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 4.5))
ax1.semilogy(1e3 * t_s, np.abs(u) + 1e-12)
ax1.set_ylim(1e-6, 100.0)
ax1.set_ylabel("|input| (V)")
ax2.plot(1e3 * t_s, desired, "k:", label="desired")
ax2.plot(1e3 * t_s, simulated, label="simulated")
ax2.set_ylabel("tip (um)")
ax2.set_xlabel("time (ms)")
for ax in (ax1, ax2):
    ax.axvline(1e3 * t_s[moving[0]], color="tab:red", lw=0.8)
ax2.legend()
fig.tight_layout()

# %%
# On a log scale the pre-actuation shows: the input oscillates at the zeros' 466 Hz and grows
# like :math:`e^{0.118 t}` (t in ms) for about a hundred milliseconds before the output starts to
# move (red line). After the motion it dies out within a few milliseconds: the zeros left in the
# left half plane (-94 rad/ms) are fast. A causal inverse cannot act ahead of the motion; that is
# why the exact inverse refuses.
