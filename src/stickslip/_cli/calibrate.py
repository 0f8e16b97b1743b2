"""``stickslip calibrate``."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import Any

from .._device.friction import FRICTION_LAWS
from .._errors import StickslipError
from .._io import check_new
from .common import cycles, load_model_arg, positive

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
        "speeds", type=Path, help="speed CSV: frequency_hz,method,speed[,weight,relation]"
    )
    c.add_argument("-o", "--output", required=True, type=Path, help="device file to write (TOML)")
    c.add_argument(
        "--device",
        type=Path,
        help="start device file; default: the paper-like disk with Coulomb friction",
    )
    c.add_argument("--model", type=Path, help="actuator model file; default: the paper's model")
    c.add_argument(
        "--friction",
        choices=list(FRICTION_LAWS),
        help="friction law of the start device (overrides the start file's)",
    )
    c.add_argument(
        "--free",
        default=",".join(DEFAULT_FREE_CLI),
        help="comma-separated parameters to fit (default %(default)s; also amplitude, "
        "duty, cutoff_hz, and the vertical coupling's participation_1, participation_2, tilt, "
        "tracking)",
    )
    c.add_argument(
        "--threshold",
        type=positive("threshold"),
        help="measurement threshold: |speed| below it was reported as 0 (paper: 0.035)",
    )
    c.add_argument("--max-evaluations", type=cycles, default=400)
    c.add_argument(
        "--bound",
        action="append",
        default=[],
        metavar="NAME=LO,HI",
        help="search a free parameter within LO..HI instead of its default bounds "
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
        except ValueError:
            raise StickslipError(
                f"--bound {item!r} is not NAME=LO,HI; give e.g. --bound inertia_kg_m2=4e-7,6e-5"
            ) from None
        out[name.strip()] = (lo, hi)
    return out


def run(args: argparse.Namespace) -> int:
    from .._motor.devicefile import save_device
    from .._studies.calibrate import calibrate, read_speeds

    check_new([args.output], force=args.force)
    if not args.output.absolute().parent.exists():
        raise StickslipError(f"folder {args.output.parent} does not exist; create it first")
    data = read_speeds(args.speeds)
    model = load_model_arg(args.model)
    device, drive = _start_device(args.device, args.friction)
    free = tuple(x.strip() for x in args.free.split(",") if x.strip())
    bounds = _bounds(args.bound)
    res = calibrate(
        data,
        model,
        device,
        drive,
        free=free,
        threshold=args.threshold,
        max_evaluations=args.max_evaluations,
        progress=lambda msg: print(f"  {msg}", file=sys.stderr, flush=True),
        bounds=bounds,
    )
    unit = device.speed_unit
    print(
        f"{'frequency_hz':>12} {'method':>8} {'rel':>3} {'measured':>10} {'fitted':>10} "
        f"{'residual':>10}  ({unit})"
    )
    for p in res.points:
        print(
            f"{p['frequency_hz']:12g} {p['method']:>8} {p['relation']:>3} {p['measured']:10.4f} "
            f"{p['fitted']:10.4f} {p['residual']:10.4f}"
        )
    print(
        f"rms residual {res.rms_residual:.4g} {unit} after {res.evaluations} evaluations "
        f"({res.elapsed_s:.1f} s)"
    )
    for k, v in res.fitted.items():
        print(f"  {k} = {v:.6g} (start {res.initial[k]:.6g})")
    calib = {
        "data": str(args.speeds),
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
    save_device(res.device, args.output, drive=res.drive, calibration=calib, force=args.force)
    print(f"wrote {args.output}")
    return 0
