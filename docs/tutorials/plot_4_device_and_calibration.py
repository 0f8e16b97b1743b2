"""
The device model, its calibration, and closed-loop positioning
==============================================================

The paper's device is a glass disk resting on steel balls on three actuators at 120 degrees
(Sec. II-A). While the actuator tips ramp slowly, static friction carries the disk (stick);
when they retrace fast, the disk's inertia overcomes friction and it slips. stickslip simulates
the disk (or a linear slider) under the tip motion with Coulomb friction (exact stick/slip
events) or LuGre friction. This tutorial looks at one drive cycle, calibrates the friction
coefficients to a few measured speeds, and makes closed-loop moves with a position sensor.
"""

# %%
# Stick and slip
# --------------
# The calibrated paper device at 180 Hz: with the DC-gain drive the ringing tips never let the
# disk stick and it runs backwards; the inverse drive makes it stick during each ramp.

import dataclasses

import matplotlib.pyplot as plt
import numpy as np

import stickslip as ss

model = ss.paper_model()
device, drive = ss.load_device(ss.paper_device_path())
print(device.body)
print(device.friction)

fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
for ax, method in zip(axes, ("dc-gain", "inverse"), strict=True):
    tips = ss.motor_tips(device, model, 180.0, method, drive)
    record, point = ss.simulate_motor(device, model, 180.0, method, drive, tips=tips)
    print(
        f"{method:8s} {point.speed:+.3f} {point.unit}, step {1e3 * point.step_per_cycle:+.3f} "
        f"mrad per cycle, sticking {point.stick_fraction:.0%} of the time"
    )
    n = round(4 * drive.sample_rate_hz / 180.0)  # four cycles
    t_ms = 1e3 * record.t_s[:n]
    angle = record.position[:n] - record.position[0]
    tip = (tips.pos_m[:n] - tips.pos_m[0]) / device.body.contact_radius_m  # as an angle
    ax.plot(t_ms, 1e3 * tip, label="tips (as an angle)")
    ax.plot(t_ms, 1e3 * angle, label="disk")
    ax.fill_between(t_ms, 0, 1, where=record.stick[:n], transform=ax.get_xaxis_transform(),
                    color="tab:green", alpha=0.15, lw=0, label="stick")  # fmt: skip
    ax.set_ylabel("mrad")
    ax.set_title(f"{method}, 180 Hz", fontsize=10)
axes[0].legend(fontsize=8, loc="upper left")
axes[1].set_xlabel("time (ms)")
fig.tight_layout()

# %%
# The tips also move vertically
# -----------------------------
# Bimorph benders do not move their tips along the tangent only: the ringing of a drive also
# lifts and lowers them, which loads and unloads the disk, and the friction limit follows the
# normal force. ``Device.vertical`` (:class:`~stickslip.VerticalCoupling`, a ``[vertical]``
# table in a device file) gives each mode of the actuator model a signed participation in the
# vertical tip motion (``ss.modal_pairs(model)`` lists the modes: 454 and 508 Hz here), and
# ``normal_forces`` the resulting force at each contact, ``max(0, N0 + m z'')`` in the
# simulation. At 120 Hz the DC-gain drive rings and its normal force swings; the inverse drive
# does not ring.

print([f"{abs(p) * model.s_scale / (2 * np.pi):.0f} Hz" for p, _ in ss.modal_pairs(model)])
shaken = device if device.vertical else dataclasses.replace(
    device, vertical=ss.VerticalCoupling(participations=(-0.04,))
)  # fmt: skip
n0 = shaken.body.normal_force_n / shaken.body.n_actuators
for method in ("dc-gain", "inverse"):
    tips = ss.motor_tips(shaken, model, 120.0, method, drive)
    force = ss.normal_forces(shaken, tips)
    _, point = ss.simulate_motor(shaken, model, 120.0, method, drive, tips=tips)
    print(
        f"{method:8s}: normal force {force.min() / n0:.2f} to {force.max() / n0:.2f} times the "
        f"static load, speed {point.speed:+.3f} rad/s"
    )

# %%
# Calibrating the device to measured speeds
# -----------------------------------------
# The friction coefficients, inertia and contact radius of a real device are rarely known
# well; ``calibrate`` fits them (any subset, and the drive's amplitude, ramp fraction or
# smoothing) to a measured speed curve. Here the "measurements" are the calibrated device's
# own speeds at three frequencies, and the fit starts from handbook friction coefficients
# (0.5 and 0.3). The shipped device file was made the same way from the paper's reported
# speeds (``scripts/calibrate_paper.sh``, ``stickslip calibrate SPEEDS.csv -o device.toml``).

rows = [
    (f, m, ss.motor_speed(device, model, f, m, drive).speed)
    for f in (60.0, 120.0, 180.0)
    for m in ("dc-gain", "inverse")
]
measured = ss.SpeedData(
    np.array([r[0] for r in rows]),
    tuple(r[1] for r in rows),
    np.array([r[2] for r in rows]),
    np.ones(len(rows)),
)
start = dataclasses.replace(device, friction=ss.Coulomb(mu_static=0.5, mu_kinetic=0.3))
cal = ss.calibrate(
    measured, model, start, drive, free=("mu_static", "mu_kinetic"), max_evaluations=40, n_global=8
)
print(cal)
for name, value in cal.fitted.items():
    truth = getattr(device.friction, name)
    print(f"{name}: start {cal.initial[name]:.3f}, fitted {value:.4f}, true {truth:.4f}")

# %%
# With few points and a small budget the fit lands close to, not on, the coefficients that
# made the data; ``cal.points`` lists the residual at each point, and ``stickslip calibrate``
# writes them into the device file.
#
# Closed-loop positioning
# -----------------------
# The speed is a means; the task is a move to a target. ``plan_positioning`` picks the drive
# for a method (the fastest frequency ``design`` finds on the grid), and ``simulate_move`` runs
# the controller (:class:`~stickslip.PositioningController`: sensor readings in, the next input
# block out) on the device model: coarse stick-slip steps, single steps of reduced amplitude
# near the target, then the actuator's own stroke. ``stickslip move`` does it from the command
# line and writes the trace, a summary and a figure.

sensor = ss.PositionSensor(resolution=1e-7)  # rad per count
fig, ax = plt.subplots(figsize=(7, 3.5))
for method in ("inverse", "dc-gain"):
    plan = ss.plan_positioning(
        device, model, method=method, drive=drive, frequencies_hz=(60.0, 120.0, 180.0)
    )
    move = ss.simulate_move(plan, 0.2, tolerance=2e-6, sensor=sensor)
    print(
        f"{method:8s} at {move.frequency_hz:.4g} Hz: within 2 urad after "
        f"{move.time_to_target_s:.3g} s ({move.coarse_steps} coarse steps), final error "
        f"{move.final_error:.2g} rad"
    )
    ax.plot(move.t_s, move.position, label=f"{method} ({move.frequency_hz:.0f} Hz)")
ax.axhline(0.2, color="k", ls=":", lw=0.8)
ax.set_xlabel("time (s)")
ax.set_ylabel("disk angle (rad)")
ax.legend()
fig.tight_layout()
