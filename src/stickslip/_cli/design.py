"""``stickslip design``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from .._io import check_output_folder
from .common import (
    device_and_drive,
    device_options,
    engine_from,
    engine_options,
    info,
    limits_from,
)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    de = sub.add_parser("design", help="find the drive that makes the motor fastest")
    device_options(de)
    de.add_argument(
        "--frequencies-hz",
        default="30:300:10",
        help="driving frequencies: START:STOP:STEP or a list",
    )
    de.add_argument("--methods", default="dc-gain,inverse", help="comma-separated methods")
    de.add_argument(
        "--amplitudes",
        metavar="LIST",
        help="also search these amplitudes (um; default: the drive's)",
    )
    de.add_argument(
        "--cutoffs-hz",
        metavar="LIST",
        help="also search these smoothing cutoffs (default: the drive's)",
    )
    de.add_argument(
        "--out", type=Path, help="folder for design.json and design.csv (default: print only)"
    )
    engine_options(de)
    de.add_argument(
        "--force", action="store_true", help="write into an existing --out (replacing only this "
        "command's files)"
    )  # fmt: skip
    return de


def run(args: argparse.Namespace) -> int:
    from .._io import staged_directory
    from .._studies.calibrate import speeds_csv
    from .._studies.design import design
    from .._studies.speedsweep import parse_range

    device, drive, model = device_and_drive(args)
    if args.out is not None:
        check_output_folder(args.out, force=args.force)
    res = design(
        device,
        model,
        drive,
        frequencies_hz=parse_range(args.frequencies_hz, "--frequencies-hz"),
        methods=[m.strip() for m in args.methods.split(",") if m.strip()],
        amplitudes=parse_range(args.amplitudes, "--amplitudes") if args.amplitudes else None,
        cutoffs_hz=parse_range(args.cutoffs_hz, "--cutoffs-hz") if args.cutoffs_hz else None,
        limits=limits_from(args),
        engine=engine_from(args),
    )
    unit = res.unit
    for m, b in res.best.items():
        info(
            f"{m:>8}: {b['speed']:.4f} {unit} at {b['frequency_hz']:g} Hz, amplitude "
            f"{b['amplitude']:g} um, cutoff {b['cutoff_hz']:g} Hz, peak input "
            f"{b['peak_input']:.1f} V"
        )
    for m in res.summary()["best"].keys() ^ {m.strip() for m in args.methods.split(",")}:
        info(f"{m:>8}: no feasible setting within the input limits")
    if res.gain_over_dc is not None:
        info(f"inversion is {res.gain_over_dc:.2f} times as fast as the DC-gain drive")
    if args.out is not None:
        with staged_directory(args.out, force=args.force) as tmp:
            (tmp / "design.json").write_text(json.dumps(res.summary(), indent=2) + "\n")
            (tmp / "design.csv").write_text(speeds_csv(list(res.rows)))
        info(f"wrote {args.out / 'design.json'} and {args.out / 'design.csv'}")
    return 0


__all__ = [
    "add_parser",
    "run",
]
