"""``stickslip sweep``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from .._errors import StickslipError
from .._motor.tasks import MOTOR_AXES
from .common import (
    axis_option,
    device_and_drive,
    device_options,
    engine_from,
    engine_options,
    limits_from,
    positive,
    prepare_out,
)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    sw = sub.add_parser("sweep", help="mean motor speed against driving frequency (Fig. 8)")
    where = sw.add_mutually_exclusive_group(required=True)
    where.add_argument("--out", type=Path, help="output folder (speed.csv, speed.png, sweep.json)")
    where.add_argument(
        "--resume",
        type=Path,
        metavar="DIR",
        help="carry on an interrupted sweep in DIR (same settings)",
    )
    device_options(sw)
    sw.add_argument("--frequencies-hz", default="30:200:10", help="START:STOP:STEP or a list")
    sw.add_argument("--methods", default="dc-gain,inverse", help="comma-separated methods")
    sw.add_argument(
        "--threshold",
        type=positive("threshold"),
        help="report |speed| below this as 0 (the paper's practice: 0.035 rad/s)",
    )
    sw.add_argument(
        "--paper-threshold",
        action="store_true",
        help="the paper's measurement practice: speeds below 0.035 rad/s reported as 0",
    )
    units = {
        "amplitude": "um",
        "cutoff_hz": "Hz",
        "inertia_kg_m2": "kg m^2",
        "contact_radius_m": "m",
    }
    for axis in MOTOR_AXES:
        unit = units.get(axis, "")
        sw.add_argument(
            "--" + axis_option(axis).replace("_", "-"),
            metavar="LIST",
            help=f"sweep axis {axis}{(' (' + unit + ')') if unit else ''}: a list or "
            "START:STOP:STEP",
        )
    engine_options(sw)
    sw.add_argument("--force", action="store_true", help="start afresh in an existing --out")
    return sw


def run(args: argparse.Namespace) -> int:
    from .._io import atomic_write_text
    from .._optional import skip_figure
    from .._studies.calibrate import speeds_csv
    from .._studies.speedsweep import (
        PAPER_THRESHOLD,
        curve_of,
        fig8_findings,
        parse_range,
        plot_speed,
        speed_rows,
        speed_sweep,
    )
    from .._sweep.engine import SweepInterrupted

    resume = args.resume is not None
    out: Path = args.resume if resume else args.out
    device, drive, model = device_and_drive(args)
    freqs = parse_range(args.frequencies_hz, "--frequencies-hz")
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    threshold = PAPER_THRESHOLD if args.paper_threshold else args.threshold
    axes = {}
    for axis in MOTOR_AXES:
        name = axis_option(axis)
        text = getattr(args, name)
        if text:
            axes[axis] = parse_range(text, "--" + name.replace("_", "-"))
    prepare_out(out, force=args.force, resume=resume)
    try:
        res = speed_sweep(
            device,
            model,
            drive,
            frequencies_hz=freqs,
            methods=methods,
            axes=axes,
            threshold=threshold,
            limits=limits_from(args),
            out_dir=out,
            resume=resume,
            **engine_from(args),
        )
    except SweepInterrupted as exc:
        done = len(exc.result.results)
        print(
            f"stickslip sweep: interrupted; {done} of {exc.n_total} points are kept in "
            f"{out}; carry on with: stickslip sweep --resume {out} (same options)",
            file=sys.stderr,
        )
        return 130
    rows = speed_rows(res)
    atomic_write_text(out / "speed.csv", speeds_csv(rows), force=True)
    curve = curve_of(res, device.speed_unit)
    drawn = not skip_figure("speed.png")
    if drawn:
        plot_speed(curve, out / "speed.png")
    summary: dict[str, Any] = {
        "device": device.name,
        "unit": device.speed_unit,
        "threshold": threshold,
        "points": len(rows),
        "resumed": res.n_resumed,
        "elapsed_s": res.elapsed_s,
        "speed": curve.as_dict(),
    }
    unsettled = [
        {"frequency_hz": t.get("frequency_hz"), "method": t.get("method")}
        | {k: t[k] for k in axes if k in t}
        for t, r in zip(res.tasks, res.results, strict=True)
        if r.get("feasible", True) and r.get("settled") is False
    ]
    if drive.steady_state == "periodic":
        summary["unsettled"] = unsettled
    if not axes and {"dc-gain", "inverse"} <= set(methods):
        try:
            summary["fig8_findings"] = fig8_findings(curve)
        except StickslipError:
            pass
    atomic_write_text(out / "sweep.json", json.dumps(summary, indent=2) + "\n", force=True)
    print(
        f"{len(rows)} points ({res.n_resumed} resumed) in {res.elapsed_s:.1f} s; wrote "
        f"{out / 'speed.csv'}, "
        + (f"{out / 'speed.png'}, " if drawn else "")
        + f"{out / 'sweep.json'}"
    )
    if drive.steady_state == "periodic" and unsettled:
        print(
            f"stickslip sweep: warning: {len(unsettled)} point(s) did not settle on an attracting "
            "periodic orbit (listed in sweep.json 'unsettled'); their speeds depend on the "
            "history of the run",
            file=sys.stderr,
        )
    return 0
