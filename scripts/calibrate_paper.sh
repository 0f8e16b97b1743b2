#!/usr/bin/env bash
# Regenerate the shipped paper device: the calibration tool fitted to the paper's reported speeds
# (src/stickslip/data/paper_speeds.csv), from the paper-like disk with Coulomb friction and the
# drive of `stickslip reproduce` (sawtooth, 50 um, 500 Hz Butterworth), with the ramp fraction
# freed: with the reproduction's 0.8 no plausible disk reproduces the DC-gain curve (rms 0.042
# rad/s with the contact radius, inertia and both friction coefficients free).
set -euo pipefail
cd "$(dirname "$0")/.."
.venv/bin/stickslip calibrate src/stickslip/data/paper_speeds.csv --threshold 0.035 \
    --free mu_static,mu_kinetic,inertia_kg_m2,contact_radius_m,duty \
    --max-evaluations "${MAX_EVALUATIONS:-600}" -o src/stickslip/data/paper_device.toml --force
