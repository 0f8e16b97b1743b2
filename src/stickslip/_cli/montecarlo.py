"""``stickslip montecarlo``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from .._errors import StickslipError
from .common import (
    cycles,
    device_options,
    engine_from,
    engine_options,
    info,
    load_model_arg,
    prepare_out,
    resumable_limits,
)

#: The files the command writes into its folder (besides the engine's journal and record).
OUTPUTS = ("montecarlo.json",)
#: Request options and their defaults (None: left out, so that a resume can restore them).
DEFAULTS: dict[str, Any] = {
    "samples": 100,
    "frequencies_hz": "200",
    "methods": "dc-gain,inverse",
    "frequency_spread": 0.02,
    "damping_spread": 0.2,
    "gain_spread": 0.05,
    "seed": 0,
}


def add_parser(sub: Any) -> argparse.ArgumentParser:
    mc = sub.add_parser(
        "montecarlo", help="tracking error and speed over a population of perturbed actuators"
    )
    device_options(mc)
    mc.add_argument("--out", required=True, type=Path, help="folder (journal, montecarlo.json)")
    mc.add_argument(
        "--samples", type=cycles, help=f"population size (default {DEFAULTS['samples']})"
    )
    mc.add_argument("--frequencies-hz", help=f"default {DEFAULTS['frequencies_hz']}")
    mc.add_argument("--methods", help=f"default {DEFAULTS['methods']}")
    mc.add_argument(
        "--frequency-spread",
        type=float,
        help=f"relative std of the resonance shift (default {DEFAULTS['frequency_spread']})",
    )
    mc.add_argument(
        "--damping-spread",
        type=float,
        help=f"log-normal std of the damping scale (default {DEFAULTS['damping_spread']})",
    )
    mc.add_argument(
        "--gain-spread",
        type=float,
        help=f"relative std of the gain (default {DEFAULTS['gain_spread']})",
    )
    mc.add_argument("--seed", type=int, help=f"seed of the population (default {DEFAULTS['seed']})")
    engine_options(mc)
    mc.add_argument(
        "--resume",
        action="store_true",
        help="carry on an interrupted study in --out, with the options it was started with "
        "(recorded there; an option given again must be the same)",
    )
    mc.add_argument("--force", action="store_true", help="start afresh in an existing --out")
    resumable_limits(mc, (-150.0, 150.0))  # to tell a resume's options from the defaults
    return mc


def _arguments(args: argparse.Namespace) -> dict[str, Any]:
    """The study's arguments: the options given, the rest from the folder's request record on a
    resume (or the defaults)."""
    from .._motor.devicefile import load_device, paper_device_path
    from .._motor.motor import Drive
    from .._studies.montecarlo import monte_carlo_arguments
    from .._studies.speedsweep import parse_range
    from .._sweep.engine import REQUEST_NAME, read_request
    from .sweep import limits_given

    stored = read_request(args.out) if args.resume else None
    base = (
        None
        if stored is None
        else monte_carlo_arguments(stored, source=str(args.out / REQUEST_NAME))
    )
    a: dict[str, Any] = {}
    if args.device is not None or base is None:
        device, drive = load_device(args.device or paper_device_path())
        a["device"], a["drive"] = device, Drive() if drive is None else drive
    else:
        a["device"], a["drive"] = base["device"], base["drive"]
    a["model"] = (
        load_model_arg(args.model) if args.model is not None or base is None else base["model"]
    )
    for key, default in DEFAULTS.items():
        given = getattr(args, key)
        if given is None and base is not None:
            a[key] = base[key]
            continue
        value = default if given is None else given
        if key == "frequencies_hz":
            value = parse_range(str(value), "--frequencies-hz")
        elif key == "methods":
            value = [m.strip() for m in str(value).split(",") if m.strip()]
        a[key] = value
    a["limits"] = limits_given(args, None if base is None else base["limits"])
    return a


def run(args: argparse.Namespace) -> int:
    from .._io import atomic_write_text
    from .._studies.montecarlo import plan_monte_carlo, summarize
    from .._studies.speedsweep import run_plan
    from .._sweep.engine import RequestMismatch, SweepInterrupted, check_request
    from .sweep import refuse_other_request

    if args.resume and args.force:
        raise StickslipError("--force starts afresh and --resume carries on; give one")
    a = _arguments(args)
    device = a.pop("device")
    plan = plan_monte_carlo(device, a.pop("model"), a.pop("drive"), **a)
    engine = engine_from(args)
    if args.resume:
        try:
            check_request(args.out, plan.request)
        except RequestMismatch as exc:
            command = f"stickslip montecarlo --out {args.out} --resume"
            raise refuse_other_request(exc, args.out, command) from None
    with prepare_out(
        args.out,
        force=args.force,
        resume=args.resume,
        outputs=OUTPUTS,
        resume_hint=f"--resume --out {args.out}",
    ):
        try:
            res = summarize(
                run_plan(plan, engine=engine, out_dir=args.out, resume=args.resume), plan
            )
        except SweepInterrupted as exc:
            print(
                f"stickslip montecarlo: interrupted; {len(exc.result.results)} of {exc.n_total} "
                f"points kept; carry on with --resume --out {args.out}",
                file=sys.stderr,
            )
            return 130
        for s in res.summary:
            if s["feasible"] == 0:
                info(f"{s['method']:>8} {s['frequency_hz']:6g} Hz: no feasible sample")
                continue
            info(
                f"{s['method']:>8} {s['frequency_hz']:6g} Hz: max error median "
                f"{s['max_error_median']:.3g} um (95 % {s['max_error_p95']:.3g}); speed mean "
                f"{s['speed_mean']:.4f}, 5 % {s['speed_p05']:.4f} {device.speed_unit}"
            )
        atomic_write_text(
            args.out / "montecarlo.json",
            json.dumps(
                {"summary": list(res.summary), "samples": a["samples"], "seed": a["seed"]},
                indent=2,
            )
            + "\n",
            force=True,
        )
    info(f"wrote {args.out / 'montecarlo.json'}")
    return 0


__all__ = [
    "DEFAULTS",
    "OUTPUTS",
    "add_parser",
    "run",
]
