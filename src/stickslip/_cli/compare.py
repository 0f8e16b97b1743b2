"""``stickslip compare``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from .._feedforward.registry import COMPARE_METHODS, NAMES
from .._io import check_output_folder
from .common import (
    device_and_drive,
    device_options,
    info,
    limits_from,
    method_options,
    method_settings,
    positive,
)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    co = sub.add_parser("compare", help="DC-gain, shaping, ZPETC, exact, optimal, iterative")
    device_options(co)
    co.add_argument(
        "--frequencies-hz",
        default="50,100,200",
        help="driving frequencies: a list or START:STOP:STEP",
    )
    co.add_argument(
        "--methods",
        default=",".join(COMPARE_METHODS),
        help=f"comma-separated, any of: {', '.join(NAMES)}, iterative",
    )
    co.add_argument(
        "--optimal-weight",
        type=positive("optimal weight"),
        default=1e-2,
        help="input weight of the optimal inverse, relative to |G(0)|^2",
    )
    method_options(co, skip=("input_weight",))
    co.add_argument(
        "--out", required=True, type=Path, help="folder for compare.csv, compare.json, compare.png"
    )
    co.add_argument(
        "--force", action="store_true", help="write into an existing --out (replacing only this "
        "command's files)"
    )  # fmt: skip
    return co


def run(args: argparse.Namespace) -> int:
    from .._io import staged_directory
    from .._optional import skip_figure
    from .._studies.calibrate import speeds_csv
    from .._studies.compare import compare, plot_compare
    from .._studies.speedsweep import parse_range

    check_output_folder(args.out, force=args.force)
    device, drive, model = device_and_drive(args)
    rows = compare(
        model,
        device,
        drive,
        frequencies_hz=parse_range(args.frequencies_hz, "--frequencies-hz"),
        methods=[m.strip() for m in args.methods.split(",") if m.strip()],
        limits=limits_from(args),
        optimal_weight=args.optimal_weight,
        settings=method_settings(args),
    )
    info(
        f"{'method':>14} {'Hz':>6} {'max err':>10} {'rms err':>10} {'peak in':>9} "
        f"{'speed':>8}  ({model.output_unit}, {model.input_unit}, {device.speed_unit})"
    )
    for r in rows:
        sp = "-" if r.speed is None else f"{r.speed:.4f}"
        info(
            f"{r.method:>14} {r.frequency_hz:6g} {r.max_error:10.3g} {r.rms_error:10.3g} "
            f"{r.peak_input:9.2f} {sp:>8}"
        )
    table = [r.as_dict() for r in rows]
    with staged_directory(args.out, force=args.force) as tmp:
        (tmp / "compare.json").write_text(json.dumps(table, indent=2) + "\n")
        (tmp / "compare.csv").write_text(
            speeds_csv(
                [
                    {
                        "frequency_hz": r.frequency_hz,
                        "method": r.method,
                        "speed": r.speed,
                        "max_error": r.max_error,
                        "rms_error": r.rms_error,
                        "peak_input": r.peak_input,
                    }
                    for r in rows
                ]
            )
        )
        drawn = not skip_figure("compare.png")
        if drawn:
            plot_compare(rows, str(tmp / "compare.png"))
    info(f"wrote {args.out / 'compare.csv'}, compare.json" + (", compare.png" if drawn else ""))
    return 0


__all__ = [
    "add_parser",
    "run",
]
