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
set -euo pipefail
cd "$(dirname "$0")/.."
.venv/bin/stickslip calibrate src/stickslip/data/paper_speeds.csv --threshold 0.035 \
    --device scripts/paper_device_start.toml \
    --free mu_static,mu_kinetic,inertia_kg_m2,contact_radius_m,participation_1,duty,amplitude \
    --bound inertia_kg_m2=4e-7,6e-5 --bound contact_radius_m=0.005,0.025 \
    --bound duty=0.80,0.86 --bound amplitude=42,48 --bound participation_1=-0.1,0.1 \
    --max-evaluations "${MAX_EVALUATIONS:-200}" -o src/stickslip/data/paper_device.toml --force
