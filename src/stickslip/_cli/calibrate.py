"""``stickslip calibrate``."""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path
from typing import Any

from .._device.friction import FRICTION_LAWS
from .._errors import StickslipError
from .common import (
    check_outputs,
    cycles,
    from_stdin,
    info,
    input_file,
    load_model_arg,
    output_file,
    positive,
    progress_printer,
    write_output,
    written,
)

DEFAULT_FREE_CLI = ("mu_static", "mu_kinetic", "inertia_kg_m2", "contact_radius_m")


def _start_device(path: Path | None, friction: str | None) -> tuple[Any, Any]:
    from .._device.bodies import RotaryDisk
    from .._device.friction import Coulomb, friction_law
    from .._motor.devicefile import load_device
    from .._motor.motor import Device, Drive

    if path is None:
        device, drive = Device(RotaryDisk.paper_like(), Coulomb(), name="paper-like disk"), None
    else:
        device, drive = load_device(path)
    if friction is not None:
        fr = device.friction
        law = friction_law(friction, what="--friction")
        if not isinstance(fr, law):
            device = dataclasses.replace(
                device, friction=law(mu_static=fr.mu_static, mu_kinetic=fr.mu_kinetic)
            )
    return device, Drive() if drive is None else drive


def add_parser(sub: Any) -> argparse.ArgumentParser:
    c = sub.add_parser("calibrate", help="fit device parameters to a measured speed curve")
    c.add_argument(
        "speeds",
        type=input_file,
        help="speed CSV: frequency_hz,method,speed[,weight,relation,tolerance]; relation =, < "
        "or > (a bound), or ~METHOD with the speed empty: agrees with METHOD's speed at that "
        "frequency within the tolerance (default 0.25: 25 %% of the larger) or the threshold",
    )
    c.add_argument(
        "-o", "--output", required=True, type=output_file, help="device file to write (TOML)"
    )
    c.add_argument(
        "--device",
        type=input_file,
        help="start device file; default: the paper-like disk with Coulomb friction",
    )
    c.add_argument(
        "--model", type=input_file, help="actuator model file; default: the paper's model"
    )
    c.add_argument(
        "--friction",
        choices=list(FRICTION_LAWS),
        help="friction law of the start device (overrides the start file's)",
    )
    c.add_argument(
        "--free",
        default=",".join(DEFAULT_FREE_CLI),
        help="comma-separated parameters to fit (also amplitude, duty, cutoff_hz, and the "
        "vertical coupling's participation_1, participation_2, tilt, tracking)",
    )
    c.add_argument(
        "--threshold",
        type=positive("threshold"),
        help="measurement threshold: |speed| below it was reported as 0 (paper: 0.035; "
        "default: none)",
    )
    c.add_argument(
        "--max-evaluations", type=cycles, default=400, help="most simulations the fit may run"
    )
    c.add_argument(
        "--bound",
        action="append",
        metavar="NAME=LO,HI",
        help="search a free parameter within LO..HI instead of its built-in bounds "
        "(repeatable), e.g. inertia_kg_m2=4e-7,6e-5",
    )
    c.add_argument("--force", action="store_true", help="overwrite an existing output")
    return c


def _bounds(items: list[str]) -> dict[str, tuple[float, float]]:
    """``--bound NAME=LO,HI`` options as a dict (refused with the expected form)."""
    out = {}
    for item in items:
        name, _, rest = item.partition("=")
        parts = rest.split(",")
        try:
            lo, hi = (float(x) for x in parts)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError
        except ValueError:
            raise StickslipError(
                f"--bound {item!r} is not NAME=LO,HI with finite LO < HI; "
                "give e.g. --bound inertia_kg_m2=4e-7,6e-5"
            ) from None
        out[name.strip()] = (lo, hi)
    return out


def run(args: argparse.Namespace) -> int:
    from .._motor.devicefile import device_to_toml
    from .._studies.calibrate import calibrate, read_speeds

    check_outputs(args.output, force=args.force)
    data = read_speeds(args.speeds)
    model = load_model_arg(args.model)
    device, drive = _start_device(args.device, args.friction)
    free = tuple(x.strip() for x in args.free.split(",") if x.strip())
    bounds = _bounds(args.bound or [])
    res = calibrate(
        data,
        model,
        device,
        drive,
        free=free,
        threshold=args.threshold,
        max_evaluations=args.max_evaluations,
        progress=progress_printer(),
        bounds=bounds,
    )
    unit = device.speed_unit
    info(
        f"{'frequency_hz':>12} {'method':>8} {'rel':>3} {'measured':>10} {'fitted':>10} "
        f"{'residual':>10}  ({unit})"
    )
    for p in res.points:
        info(
            f"{p['frequency_hz']:12g} {p['method']:>8} {p['relation']:>3} {p['measured']:10.4f} "
            f"{p['fitted']:10.4f} {p['residual']:10.4f}"
        )
    info(
        f"rms residual {res.rms_residual:.4g} {unit} after {res.evaluations} evaluations "
        f"({res.elapsed_s:.1f} s)"
    )
    for k, v in res.fitted.items():
        info(f"  {k} = {v:.6g} (start {res.initial[k]:.6g})")
    calib = {
        "data": "<stdin>" if from_stdin(args.speeds) else str(args.speeds),
        "threshold": args.threshold,
        "free": list(free),
        **({"bounds": {k: list(v) for k, v in bounds.items()}} if bounds else {}),
        "rms_residual": res.rms_residual,
        "evaluations": res.evaluations,
        "frequency_hz": [p["frequency_hz"] for p in res.points],
        "method": [p["method"] for p in res.points],
        "relation": [p["relation"] for p in res.points],
        "measured": [p["measured"] for p in res.points],
        "fitted": [p["fitted_raw"] for p in res.points],
        "residual": [p["residual"] for p in res.points],
    }
    text = device_to_toml(res.device, drive=res.drive, calibration=calib)
    write_output(args.output, text, force=args.force)
    info(f"wrote {written([args.output])}")
    return 0


__all__ = [
    "DEFAULT_FREE_CLI",
    "add_parser",
    "run",
]
