#!/usr/bin/env bash
# Regenerate the shipped paper device: the calibration tool fitted to the paper's reported speeds
# (src/stickslip/data/paper_speeds.csv) with normal-force modulation (issue 14): the 454 Hz
# mode's vertical participation free jointly with the friction coefficients, inertia, contact
# radius, ramp fraction and amplitude, from PHYSICS.md's prototype refit
# (scripts/paper_device_start.toml). The disk is kept to glass disks of 15-40 mm radius and
# 2-6 mm thickness (inertia 4e-7..6e-5 kg m^2), the contacts inside 25 mm, the ramp fraction and
# amplitude to the range that matches the paper's 17.4 um DC-gain error at 200 Hz and its good
# 50 Hz tracking (0.80-0.86, 42-48 um); the smoothing stays at the paper's 500 Hz.
# Without the vertical motion (the previous device: ramp fraction 0.915, friction, inertia and
# contact radius free) the DC-gain speed peaked at 120 Hz: rms 0.029 rad/s on the 36 points.
#
# SPEEDS, OUTPUT and MAX_EVALUATIONS override the speed file, the device written and the budget;
# FREE_MORE adds free parameters (with their --bound options in BOUNDS_MORE).
# SPEEDS=scripts/paper_speeds_agreement.csv adds the paper's "similar performance at 30-60 Hz"
# as agreements of the two drives (issue 14). Measured (200 evaluations, 3 min on one core):
# DC-gain 0.038/0.069/0.053/0.095 rad/s against 0.060/0.087/0.112/0.137 with inversion at
# 30/40/50/60 Hz, 50 Hz still off; with FREE_MORE=participation_2,tilt (+-0.1, +-0.02; 300
# evaluations) 0.035/0.070/0.056/0.092 against 0.057/0.085/0.110/0.136; every other target met
# by both, so the shipped device is unchanged. The DC-gain disk never sticks at 30-100 Hz
# (stick fraction <= 0.07): the fits' stick limit (mu_s g m R^2 / J ~ 0.7 m/s^2) is far below
# the 6-25 m/s^2 of the DC-gain drive's residual 454/508 Hz ringing in the ramp, so its speed
# follows the ringing the retrace's two corners leave: least at a retrace of about one ring
# period (the 80 Hz peak), most at about 1.5 periods, near 2/3 of the peak's frequency (50-55 Hz
# at ramp fraction 0.844); a stick limit above that ringing stops the inversion's smooth
# retrace from slipping at 30-50 Hz (its speed goes to 0). The 30-60 Hz rows alone (friction,
# disk, ramp fraction and amplitude free; bounds as here) end at ramp fraction 0.800, the bound,
# 60 Hz off by 0.014 rad/s; with the ramp fraction down to 0.60 they are met at 0.788, where
# the DC-gain peak moves to 120 Hz (0.24 rad/s, 110-120 Hz above 0.19 for every participation of
# either mode within +-0.2). With BOUNDS_MORE="--bound duty=0.76,0.86" (300 evaluations) the
# whole file ends at 0.857 again, 50 Hz off (0.055 against 0.114 rad/s).
set -euo pipefail
cd "$(dirname "$0")/.."
FREE="mu_static,mu_kinetic,inertia_kg_m2,contact_radius_m,participation_1,duty,amplitude"
# shellcheck disable=SC2086  # BOUNDS_MORE is a list of options
.venv/bin/stickslip calibrate "${SPEEDS:-src/stickslip/data/paper_speeds.csv}" --threshold 0.035 \
    --device scripts/paper_device_start.toml \
    --free "$FREE${FREE_MORE:+,$FREE_MORE}" \
    --bound inertia_kg_m2=4e-7,6e-5 --bound contact_radius_m=0.005,0.025 \
    --bound duty=0.80,0.86 --bound amplitude=42,48 --bound participation_1=-0.1,0.1 \
    ${BOUNDS_MORE:-} \
    --max-evaluations "${MAX_EVALUATIONS:-200}" \
    -o "${OUTPUT:-src/stickslip/data/paper_device.toml}" --force
