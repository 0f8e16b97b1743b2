"""``stickslip move``: closed-loop move to a target on the simulated device.

Writes ``DIR/trace.csv`` (``time_s,position,target,input,phase``), ``DIR/move.json`` (the
figures of the move and its settings) and ``DIR/move.png``; with ``--compare`` also
``DIR/compare.csv`` (every feedforward method that needs no setting, on the same move). An
existing ``DIR`` that holds results needs ``--force``, which replaces only the files stickslip
wrote there. Exit code 1 when the move did not settle (the files are written), 2 for bad input
(nothing written).
"""

from __future__ import annotations

import argparse
import io
import json
import math
import sys
from pathlib import Path
from typing import Any

from .common import device_and_drive, device_options, info, limits_from, positive

OUTPUTS = ("trace.csv", "move.json", "move.png")
COMPARE_FILE = "compare.csv"


def _number(name: str) -> Any:
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{name} must be finite, got {text!r}")
        return v

    return parse


def _nonnegative(name: str) -> Any:
    def parse(text: str) -> float:
        v = _number(name)(text)
        if v < 0:
            raise argparse.ArgumentTypeError(f"{name} must be >= 0, got {text!r}")
        return v

    return parse


def _travel(text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"travel must be LOW:HIGH in the body's unit (e.g. 0:0.01), got {text!r}"
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise argparse.ArgumentTypeError(f"travel needs LOW < HIGH, got {text!r}")
    return lo, hi


def _compare_names() -> list[str]:
    """The methods ``--compare`` runs: every one that needs no setting of its own."""
    from .._feedforward.registry import METHOD_ENTRIES

    return [e.name for e in METHOD_ENTRIES if not any(o.required for o in e.options)]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    from .._feedforward.registry import DEFAULT_METHOD, NAMES

    mv = sub.add_parser(
        "move",
        help="closed-loop move to a target: coarse steps, approach, fine stroke, hold",
        description="Move the simulated device's body from rest to a target with a sensor in "
        "the loop. Positions in the body's unit: rad for a disk, m for a slider.",
    )
    mv.add_argument("--to", required=True, type=_number("--to"), help="target position")
    mv.add_argument(
        "--tolerance", required=True, type=positive("tolerance"), help="required final |error|"
    )
    mv.add_argument(
        "--from", dest="start", type=_number("--from"), default=0.0, help="start position"
    )
    mv.add_argument(
        "--method",
        default=DEFAULT_METHOD,
        choices=NAMES,
        metavar="METHOD",
        help=f"coarse and approach drive, one of {', '.join(NAMES)} (with its standard "
        "settings); the fine moves are inverted exactly",
    )
    device_options(mv)
    mv.add_argument(
        "--frequency-hz",
        type=positive("frequency"),
        help="driving frequency; default: the one `design` finds fastest for the method",
    )
    mv.add_argument(
        "--frequencies-hz",
        default="30:200:10",
        help="the design's grid START:STOP:STEP or a list (where the paper device is calibrated)",
    )
    mv.add_argument(
        "--sensor-resolution",
        type=_nonnegative("sensor resolution"),
        default=1e-7,
        help="position per count (0: not quantized)",
    )
    mv.add_argument(
        "--sensor-noise",
        type=_nonnegative("sensor noise"),
        default=0.0,
        help="rms sensor noise",
    )
    mv.add_argument(
        "--sensor-rate-hz",
        type=positive("sensor rate"),
        default=20_000.0,
        help="sensor readings per second",
    )
    mv.add_argument(
        "--sensor-latency-s",
        type=_nonnegative("sensor latency"),
        default=1e-4,
        help="delay of a reading, s",
    )
    mv.add_argument(
        "--fine-stroke-um",
        type=positive("fine stroke"),
        help="tip offset range of the fine phase, +-um (default: the drive amplitude)",
    )
    mv.add_argument(
        "--approach-steps",
        type=_nonnegative("approach steps"),
        default=1.0,
        help="the coarse train stops this many steps short",
    )
    mv.add_argument(
        "--travel",
        type=_travel,
        help="the body's travel LOW:HIGH (a slider's ends; default: unlimited)",
    )
    mv.add_argument("--seed", type=int, default=0, help="sensor noise seed")
    mv.add_argument(
        "--trace-rate-hz",
        type=positive("trace rate"),
        default=10_000.0,
        help="samples per second in trace.csv (at most the drive's rate)",
    )
    mv.add_argument(
        "--max-time-s",
        type=positive("max time"),
        help="give up after this long, s (default: 3 times the distance over the speed, plus 2 s)",
    )
    mv.add_argument(
        "--compare",
        action="store_true",
        help="run every method that needs no setting of its own on the same move too",
    )
    mv.add_argument("--out", required=True, type=Path, help="output folder")
    mv.add_argument(
        "--force", action="store_true", help="write into an existing --out (replacing only "
        "this command's files)"
    )  # fmt: skip
    return mv


def _row(res: Any) -> dict[str, Any]:
    return {
        "method": res.method,
        "frequency_hz": res.frequency_hz,
        "time_to_target_s": res.time_to_target_s,
        "coarse_time_s": res.coarse_time_s,
        "coarse_steps": res.coarse_steps,
        "approach_steps": res.approach_steps,
        "fine_moves": res.fine_moves,
        "final_error": res.final_error,
        "max_overshoot": res.max_overshoot,
        "settled": res.settled,
        "status": res.status,
    }


def _csv(rows: list[dict[str, Any]]) -> str:
    keys = list(rows[0])
    lines = [",".join(keys)]
    for r in rows:
        lines.append(",".join("" if r[k] is None else str(r[k]) for k in keys))
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    from .._control.positioning import (
        PositioningSettings,
        PositionSensor,
        move_figure,
        plan_positioning,
        simulate_move,
        trace_csv,
    )
    from .._io import check_output_folder, staged_directory
    from .._optional import skip_figure
    from .._studies.speedsweep import parse_range

    out: Path = args.out
    check_output_folder(out, force=args.force)  # before any work: a refusal costs nothing
    device, drive, model = device_and_drive(args)
    sensor = PositionSensor(
        resolution=args.sensor_resolution,
        noise=args.sensor_noise,
        sample_rate_hz=args.sensor_rate_hz,
        latency_s=args.sensor_latency_s,
    )
    settings = PositioningSettings(approach_steps=args.approach_steps, travel=args.travel)
    grid = tuple(parse_range(args.frequencies_hz, "--frequencies-hz"))
    limits = limits_from(args)
    unit = device.body.position_unit

    def one(method: str) -> Any:
        plan = plan_positioning(
            device,
            model,
            method=method,
            drive=drive,
            frequency_hz=args.frequency_hz,
            frequencies_hz=grid,
            limits=limits,
            fine_stroke_um=args.fine_stroke_um,
        )
        return simulate_move(
            plan,
            args.to,
            tolerance=args.tolerance,
            sensor=sensor,
            settings=settings,
            initial_position=args.start,
            seed=args.seed,
            max_time_s=args.max_time_s,
            trace_rate_hz=min(args.trace_rate_hz, drive.sample_rate_hz),
        )

    res = one(args.method)
    rows = [_row(res)]
    if args.compare:
        for m in _compare_names():
            if m != args.method:
                rows.append(_row(one(m)))
    summary = res.summary()
    if args.compare:
        summary["compare"] = rows
    files = {
        "trace.csv": trace_csv(res).encode("utf-8"),
        "move.json": (json.dumps(summary, indent=2) + "\n").encode("utf-8"),
    }
    if not skip_figure("move.png"):
        png = io.BytesIO()
        move_figure(res, png)
        files["move.png"] = png.getvalue()
    if args.compare:
        files[COMPARE_FILE] = _csv(rows).encode("utf-8")
    with staged_directory(out, force=args.force) as tmp:  # only these files are replaced
        for name, data in files.items():
            (tmp / name).write_bytes(data)
    plan = res.settings["plan"]
    ttt = res.time_to_target_s
    info(
        f"move {res.initial_position:g} -> {res.target:g} {unit} with the {res.method} drive at "
        f"{res.frequency_hz:.4g} Hz ({plan['frequency_choice']['how']}): "
        + (f"within {res.tolerance:g} {unit} at {ttt:.4g} s" if ttt is not None else "not there")
        + f"; final error {res.final_error:.3g} {unit}; {res.coarse_steps} coarse steps "
        f"({res.coarse_time_s:.4g} s), {res.approach_steps} approach, {res.fine_moves} fine, "
        f"{res.recenterings} re-centering; max overshoot {res.max_overshoot:.3g} {unit}"
    )
    if args.compare:
        info(f"{'method':>14} {'Hz':>7} {'to target s':>11} {'coarse s':>9} {'error':>10}")
        for r in rows:
            t = "-" if r["time_to_target_s"] is None else f"{r['time_to_target_s']:.4g}"
            info(
                f"{r['method']:>14} {r['frequency_hz']:7.4g} {t:>11} {r['coarse_time_s']:9.4g} "
                f"{r['final_error']:10.3g}" + ("" if r["settled"] else f"  ({r['status']})")
            )
    info(f"wrote {', '.join(str(out / k) for k in files)}")
    if not res.settled:
        print(f"stickslip move: the move did not settle: {res.status}", file=sys.stderr)
        return 1
    return 0


__all__ = [
    "COMPARE_FILE",
    "OUTPUTS",
    "add_parser",
    "run",
]
