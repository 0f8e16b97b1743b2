#!/usr/bin/env bash
# Regenerate the shipped paper device: the calibration tool fitted to the paper's reported speeds
# (src/stickslip/data/paper_speeds.csv) with the friction coefficients, inertia, contact radius
# and the ramp fraction free. With the reproduction's ramp fraction 0.8 fixed no plausible disk
# gives the DC-gain curve (rms 0.042 rad/s; the DC-gain speed peaks at 120 Hz). Freed from the
# paper-like disk with 0.8, the fit ends at mu_static 0.98 and a ramp fraction of 0.96 (rms
# 0.029 rad/s, the 30-60 Hz agreement lost); from scripts/paper_device_start.toml (the earlier
# calibration, ramp fraction 0.85) it ends at plausible values with the same rms.
set -euo pipefail
cd "$(dirname "$0")/.."
.venv/bin/stickslip calibrate src/stickslip/data/paper_speeds.csv --threshold 0.035 \
    --device scripts/paper_device_start.toml \
    --free mu_static,mu_kinetic,inertia_kg_m2,contact_radius_m,duty \
    --max-evaluations "${MAX_EVALUATIONS:-600}" -o src/stickslip/data/paper_device.toml --force
