"""``stickslip montecarlo``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from .common import (
    cycles,
    device_and_drive,
    device_options,
    engine_from,
    engine_options,
    limits_from,
    prepare_out,
)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    mc = sub.add_parser(
        "montecarlo", help="tracking error and speed over a population of perturbed actuators"
    )
    device_options(mc)
    mc.add_argument("--out", required=True, type=Path, help="folder (journal, montecarlo.json)")
    mc.add_argument("--samples", type=cycles, default=100)
    mc.add_argument("--frequencies-hz", default="200")
    mc.add_argument("--methods", default="dc-gain,inverse")
    mc.add_argument(
        "--frequency-spread",
        type=float,
        default=0.02,
        help="relative std of the resonance shift (default 0.02)",
    )
    mc.add_argument(
        "--damping-spread",
        type=float,
        default=0.2,
        help="log-normal std of the damping scale (default 0.2)",
    )
    mc.add_argument("--gain-spread", type=float, default=0.05, help="relative std of the gain")
    mc.add_argument("--seed", type=int, default=0)
    engine_options(mc)
    mc.add_argument("--resume", action="store_true", help="carry on an interrupted study in --out")
    mc.add_argument("--force", action="store_true")
    return mc


def run(args: argparse.Namespace) -> int:
    from .._io import atomic_write_text
    from .._studies.montecarlo import monte_carlo
    from .._studies.speedsweep import parse_range
    from .._sweep.engine import SweepInterrupted

    prepare_out(args.out, force=args.force, resume=args.resume)
    device, drive, model = device_and_drive(args)
    try:
        res = monte_carlo(
            device,
            model,
            drive,
            samples=args.samples,
            frequencies_hz=parse_range(args.frequencies_hz, "--frequencies-hz"),
            methods=[m.strip() for m in args.methods.split(",") if m.strip()],
            frequency_spread=args.frequency_spread,
            damping_spread=args.damping_spread,
            gain_spread=args.gain_spread,
            seed=args.seed,
            limits=limits_from(args),
            out_dir=args.out,
            resume=args.resume,
            **engine_from(args),
        )
    except SweepInterrupted as exc:
        print(
            f"stickslip montecarlo: interrupted; {len(exc.result.results)} of {exc.n_total} "
            f"points kept; carry on with --resume --out {args.out}",
            file=sys.stderr,
        )
        return 130
    for s in res.summary:
        print(
            f"{s['method']:>8} {s['frequency_hz']:6g} Hz: max error median "
            f"{s['max_error_median']:.3g} um (95 % {s['max_error_p95']:.3g}); speed mean "
            f"{s['speed_mean']:.4f}, 5 % {s['speed_p05']:.4f} {device.speed_unit}"
        )
    atomic_write_text(
        args.out / "montecarlo.json",
        json.dumps(
            {"summary": list(res.summary), "samples": args.samples, "seed": args.seed}, indent=2
        )
        + "\n",
        force=True,
    )
    print(f"wrote {args.out / 'montecarlo.json'}")
    return 0
