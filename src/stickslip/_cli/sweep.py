"""``stickslip sweep``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from .._errors import StickslipError
from .._motor.parameters import MOTOR_AXES, parameter
from .common import (
    NOT_GIVEN,
    axis_option,
    device_options,
    engine_from,
    engine_options,
    info,
    load_model_arg,
    positive,
    prepare_out,
    resumable_limits,
)

#: The files the command writes into its folder (besides the engine's journal and record).
OUTPUTS = ("speed.csv", "speed.png", "sweep.json")
DEFAULT_FREQUENCIES = "30:200:10"
DEFAULT_METHODS = "dc-gain,inverse"
DEFAULT_INPUT_RANGE = (-150.0, 150.0)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    sw = sub.add_parser("sweep", help="mean motor speed against driving frequency (Fig. 8)")
    where = sw.add_mutually_exclusive_group(required=True)
    where.add_argument("--out", type=Path, help="output folder (speed.csv, speed.png, sweep.json)")
    where.add_argument(
        "--resume",
        type=Path,
        metavar="DIR",
        help="carry on an interrupted sweep in DIR, with the options it was started with "
        "(recorded there; an option given again must be the same)",
    )
    device_options(sw)
    sw.add_argument(
        "--frequencies-hz",
        help=f"START:STOP:STEP or a list (default {DEFAULT_FREQUENCIES})",
    )
    sw.add_argument("--methods", help=f"comma-separated methods (default {DEFAULT_METHODS})")
    threshold = sw.add_mutually_exclusive_group()  # one threshold, not one ignored
    threshold.add_argument(
        "--threshold",
        type=positive("threshold"),
        help="report |speed| below this as 0 (the paper's practice: 0.035 rad/s; default: none)",
    )
    threshold.add_argument(
        "--paper-threshold",
        action="store_true",
        help="the paper's measurement practice: speeds below 0.035 rad/s reported as 0",
    )
    for axis in MOTOR_AXES:
        p = parameter(axis)
        sw.add_argument(
            "--" + axis_option(axis).replace("_", "-"),
            metavar="LIST",
            help=f"sweep axis {axis} ({p.group}{', ' + p.unit if p.unit else ''}): a list or "
            "START:STOP:STEP",
        )
    engine_options(sw)
    sw.add_argument("--force", action="store_true", help="start afresh in an existing --out")
    resumable_limits(sw, DEFAULT_INPUT_RANGE)  # to tell a resume's options from the defaults
    return sw


def _arguments(args: argparse.Namespace, out: Path, resume: bool) -> dict[str, Any]:
    """The sweep's arguments: the options given, the rest from the folder's request record on
    a resume (or the defaults)."""
    from .._motor.devicefile import load_device, paper_device_path
    from .._motor.motor import Drive
    from .._studies.speedsweep import PAPER_THRESHOLD, parse_range, sweep_arguments
    from .._sweep.engine import REQUEST_NAME, read_request

    stored = read_request(out) if resume else None
    base = None if stored is None else sweep_arguments(stored, source=str(out / REQUEST_NAME))
    a: dict[str, Any] = {}
    if args.device is not None or base is None:
        device, drive = load_device(args.device or paper_device_path())
        a["device"], a["drive"] = device, Drive() if drive is None else drive
    else:
        a["device"], a["drive"] = base["device"], base["drive"]
    a["model"] = (
        load_model_arg(args.model) if args.model is not None or base is None else base["model"]
    )

    def listed(text: str | None, key: str, default: str, what: str) -> list[Any]:
        if text is not None:
            return parse_range(text, what) if key == "frequencies_hz" else _names(text)
        if base is not None:
            return list(base[key])
        return parse_range(default, what) if key == "frequencies_hz" else _names(default)

    a["frequencies_hz"] = listed(
        args.frequencies_hz, "frequencies_hz", DEFAULT_FREQUENCIES, "--frequencies-hz"
    )
    a["methods"] = listed(args.methods, "methods", DEFAULT_METHODS, "--methods")
    if args.paper_threshold or args.threshold is not None:
        a["threshold"] = PAPER_THRESHOLD if args.paper_threshold else args.threshold
    else:
        a["threshold"] = None if base is None else base["threshold"]
    axes = {} if base is None else dict(base["axes"])
    for axis in MOTOR_AXES:
        name = axis_option(axis)
        text = getattr(args, name)
        if text:
            axes[axis] = parse_range(text, "--" + name.replace("_", "-"))
    a["axes"] = axes
    a["limits"] = limits_given(args, None if base is None else base["limits"])
    return a


def _names(text: str) -> list[str]:
    return [m.strip() for m in text.split(",") if m.strip()]


def limits_given(args: argparse.Namespace, recorded: Any) -> Any:
    """The input limits: ``--input-range``/``--slew-rate`` where given, else as recorded (on a
    resume) or the defaults."""
    import math

    from .._feedforward.limits import InputLimits

    if args.input_range is NOT_GIVEN and args.slew_rate is None and recorded is not None:
        return recorded
    if args.input_range is not NOT_GIVEN:
        rng = args.input_range
    elif recorded is not None:
        rng = (recorded.low, recorded.high)
    else:
        rng = DEFAULT_INPUT_RANGE
    slew = args.slew_rate
    if slew is None and recorded is not None:
        slew = recorded.slew_per_s
    if rng is None and slew is None:
        return None
    lo, hi = rng if rng is not None else (-math.inf, math.inf)
    return InputLimits(lo, hi, slew)


def refuse_other_request(exc: Any, out: Path, resume_command: str) -> StickslipError:
    """The one-line refusal of a resume whose options change the recorded request
    (``exc``: the engine's :class:`~stickslip._sweep.engine.RequestMismatch`)."""
    shown = "; ".join(exc.differences[:3])
    more = f"; and {len(exc.differences) - 3} more" if len(exc.differences) > 3 else ""
    return StickslipError(
        f"{out} was started with another request, it differs in {shown}{more}; to carry on as "
        f"started, run `{resume_command}` without those options, or choose another --out"
    )


def run(args: argparse.Namespace) -> int:
    from .._io import atomic_write_text
    from .._optional import skip_figure
    from .._studies.calibrate import speeds_csv
    from .._studies.speedsweep import (
        curve_of,
        fig8_findings,
        plan_speed_sweep,
        plot_speed,
        run_plan,
        speed_rows,
    )
    from .._sweep.engine import RequestMismatch, SweepInterrupted, check_request

    resume = args.resume is not None
    out: Path = args.resume if resume else args.out
    if resume and args.force:
        raise StickslipError("--force starts afresh and --resume carries on; give one")
    a = _arguments(args, out, resume)
    device, drive = a["device"], a["drive"]
    plan = plan_speed_sweep(
        device,
        a["model"],
        drive,
        frequencies_hz=a["frequencies_hz"],
        methods=a["methods"],
        axes=a["axes"],
        threshold=a["threshold"],
        limits=a["limits"],
    )
    engine = engine_from(args)
    if resume:
        try:
            check_request(out, plan.request)
        except RequestMismatch as exc:
            raise refuse_other_request(exc, out, f"stickslip sweep --resume {out}") from None
    axes, threshold, methods = a["axes"], a["threshold"], a["methods"]
    with prepare_out(out, force=args.force, resume=resume, outputs=OUTPUTS):
        try:
            res = run_plan(plan, engine=engine, out_dir=out, resume=resume)
        except SweepInterrupted as exc:
            done = len(exc.result.results)
            print(
                f"stickslip sweep: interrupted; {done} of {exc.n_total} points are kept in "
                f"{out}; carry on with: stickslip sweep --resume {out}",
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
    info(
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


__all__ = [
    "DEFAULT_FREQUENCIES",
    "DEFAULT_INPUT_RANGE",
    "DEFAULT_METHODS",
    "OUTPUTS",
    "add_parser",
    "limits_given",
    "refuse_other_request",
    "run",
]
