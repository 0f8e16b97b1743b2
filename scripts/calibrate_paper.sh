#!/usr/bin/env bash
# Regenerate the shipped paper device: the calibration tool fitted to the paper's reported speeds
# (src/stickslip/data/paper_speeds.csv), from the paper-like disk with Coulomb friction, with the
# drive of `stickslip reproduce` (sawtooth, ramp fraction 0.8, 50 um, 500 Hz Butterworth).
set -euo pipefail
cd "$(dirname "$0")/.."
.venv/bin/stickslip calibrate src/stickslip/data/paper_speeds.csv --threshold 0.035 \
    --max-evaluations "${MAX_EVALUATIONS:-600}" -o src/stickslip/data/paper_device.toml --force
