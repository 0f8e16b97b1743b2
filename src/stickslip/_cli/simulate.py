"""``stickslip simulate``."""

from __future__ import annotations

import argparse
import io
import math
from typing import Any

from .._errors import StickslipError
from .common import (
    check_outputs,
    cycles,
    info,
    input_file,
    load_model_arg,
    output_file,
    write_output,
    written,
)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    si = sub.add_parser("simulate", help="the model's response to an input CSV (time_s,input)")
    si.add_argument("input", type=input_file, help="CSV with time_s,input (e.g. from excite)")
    si.add_argument("--model", type=input_file, help="model file; default: the paper's model")
    si.add_argument(
        "--hold",
        choices=["zoh", "foh", "cubic"],
        default="zoh",
        help="input between samples (zoh: what a DAC plays)",
    )
    si.add_argument(
        "--true-actuator",
        choices=["paper"],
        help="play through the simulated true actuator (hysteresis, creep, shifted resonance, "
        "sensor noise) instead of the model; the input is one period",
    )
    si.add_argument("--periods", type=cycles, default=4, help="with --true-actuator: periods")
    si.add_argument(
        "--noise",
        type=float,
        default=0.0,
        help="add Gaussian output noise of this rms (output unit)",
    )
    si.add_argument("--seed", type=int, default=0, help="seed of the noise (and the true actuator)")
    si.add_argument(
        "-o", "--output", required=True, type=output_file, help="CSV time_s,input,output"
    )
    si.add_argument("--force", action="store_true", help="overwrite an existing output")
    return si


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from .._actuator.simulate import simulate
    from .._identify.measure import read_time_records

    check_outputs(args.output, force=args.force)
    if not (math.isfinite(args.noise) and args.noise >= 0):
        raise StickslipError(f"--noise must be a non-negative rms, got {args.noise}")
    model = load_model_arg(args.model)
    rec = read_time_records(args.input, output=False)
    t = rec.t_s
    if args.true_actuator:
        from .._actuator.true_actuator import paper_true_actuator

        y = np.array(
            paper_true_actuator(model, seed=args.seed).respond(
                rec.input, rec.sample_rate_hz, periods=args.periods
            )
        )
        t = rec.t_s[0] + np.arange(y.size) / rec.sample_rate_hz
        u = np.tile(rec.input, args.periods)
    else:
        y = np.array(simulate(model, rec.input, rec.sample_rate_hz, hold=args.hold).y)
        u = rec.input
    if args.noise > 0:
        y = y + np.random.default_rng(args.seed).normal(0.0, args.noise, y.size)
    if not np.all(np.isfinite(y)):
        raise StickslipError(
            "the simulated output overflows (not finite)"
            + (f"; lower --noise ({args.noise:g})" if args.noise > 0 else "; check the input")
        )
    buf = io.StringIO()
    buf.write("time_s,input,output\n")
    np.savetxt(buf, np.column_stack([t, u, y]), delimiter=",", fmt="%.10g")
    write_output(args.output, buf.getvalue(), force=args.force)
    info(f"wrote {written([args.output])}: {y.size} samples, output in {model.output_unit}")
    return 0


__all__ = [
    "add_parser",
    "run",
]
