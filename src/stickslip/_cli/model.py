"""``stickslip model``."""

from __future__ import annotations

import argparse
from typing import Any

from .common import (
    check_outputs,
    info,
    input_file,
    load_model_arg,
    output_file,
    positive,
    write_output,
    written,
)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    m = sub.add_parser("model", help="show a model's facts, or write it as a model file")
    m.add_argument(
        "file", nargs="?", type=input_file, help="model file; default: the paper's model"
    )
    m.add_argument(
        "--lower-order",
        action="store_true",
        help="with the paper's model: the lower-order model (no z3,4, p5,6)",
    )
    m.add_argument(
        "--sample-rate-hz",
        type=positive("sample rate"),
        default=100_000.0,
        help="rate for the zero-order-hold zeros shown",
    )
    m.add_argument("--export", type=output_file, help="write the model to this TOML file")
    m.add_argument("--force", action="store_true", help="overwrite an existing --export file")
    return m


def run(args: argparse.Namespace) -> int:
    from .._model.modelfile import model_to_toml

    if args.export is not None:
        check_outputs(args.export, force=args.force)
    model = load_model_arg(args.file, args.lower_order)
    d = model.discretize(args.sample_rate_hz)
    if args.export is not None:  # the file first: the facts are printed once it is written
        write_output(args.export, model_to_toml(model), force=args.force)
    info(f"name: {model.name}")
    info(f"s unit: {model.s_unit}; unit: {model.unit}; gain K: {model.gain:.6g}")
    info(f"DC gain: {model.dc_gain:.6g} {model.unit}")
    info(f"poles ({model.s_unit}): " + ", ".join(f"{p:.6g}" for p in model.poles))
    info(f"zeros ({model.s_unit}): " + ", ".join(f"{z:.6g}" for z in model.zeros))
    for f, zeta in model.resonances():
        info(f"resonance: {f:.1f} Hz, damping ratio {zeta:.4f}")
    info(
        f"relative degree: {model.relative_degree}; minimum phase: {model.is_minimum_phase}; "
        f"stable: {model.is_stable}"
    )
    info(
        f"ZOH zeros at {args.sample_rate_hz:g} Hz: "
        + ", ".join(f"{z:.4g}" for z in d.zeros)
        + ("" if d.is_minimum_phase else "  (outside the unit circle: do not invert G(z))")
    )
    if args.export is not None:
        info(f"wrote {written([args.export])}")
    return 0


__all__ = [
    "add_parser",
    "run",
]
