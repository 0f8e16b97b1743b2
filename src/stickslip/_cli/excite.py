"""``stickslip excite``."""

from __future__ import annotations

import argparse
import json
from typing import Any

from .._errors import StickslipError
from .common import (
    check_outputs,
    cycles,
    info,
    input_range,
    is_stdout,
    output_file,
    parse_band,
    positive,
    write_outputs,
    written,
)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    ex = sub.add_parser("excite", help="excitation signals for an analyzer or DAQ (CSV)")
    ex.add_argument(
        "--kind",
        required=True,
        choices=["chirp", "log-chirp", "multisine", "log-multisine", "noise"],
        help="the signal: a (logarithmic) sweep, a (log-spaced) multisine, or band-limited noise",
    )
    ex.add_argument("--band-hz", required=True, help="LOW:HIGH excited band in Hz, e.g. 10:2000")
    ex.add_argument(
        "--duration-s",
        type=positive("duration"),
        default=1.0,
        help="length (chirp, noise) or one period (multisine), s",
    )
    ex.add_argument("--periods", type=cycles, default=1, help="multisine periods to write")
    ex.add_argument("--lines", type=cycles, help="multisine: number of lines (log spacing)")
    ex.add_argument(
        "--crest-factor",
        type=positive("crest factor"),
        help="multisine: target crest factor (reported if it cannot be met)",
    )
    ex.add_argument(
        "--sample-rate-hz",
        type=positive("sample rate"),
        default=20_000.0,
        help="samples per second the DAQ plays",
    )
    ex.add_argument(
        "--input-range",
        type=input_range,
        default=(-150.0, 150.0),
        help="amplifier range LOW:HIGH the signal fills",
    )
    ex.add_argument("--margin", type=float, default=0.0, help="stay this far inside the range")
    ex.add_argument("--fade-s", type=float, default=0.0, help="fade in/out (chirp, noise), s")
    ex.add_argument("--seed", type=int, default=0, help="noise: random seed")
    ex.add_argument(
        "-o",
        "--output",
        required=True,
        type=output_file,
        help="EXC.csv (time_s,input) and its sidecar EXC.json (kind, band, period, sample "
        "rate, amplitude, seed), which estimate reads",
    )
    ex.add_argument("--force", action="store_true", help="overwrite existing outputs")
    return ex


def run(args: argparse.Namespace) -> int:
    from .._identify.excite import (
        band_limited_noise,
        chirp,
        excitation_csv,
        excitation_sidecar,
        multisine,
    )

    band = parse_band(args.band_hz)
    assert band is not None
    if args.input_range is None:
        raise StickslipError("excite needs an amplifier range (--input-range LOW:HIGH)")
    if args.output.suffix.lower() != ".csv" and not is_stdout(args.output):
        raise StickslipError(
            f"output {args.output} should end in .csv (the sidecar gets .json), or be - for stdout"
        )
    check_outputs(args.output, [args.output.with_suffix(".json")], force=args.force)
    common = dict(input_range=args.input_range, margin=args.margin)
    fs = args.sample_rate_hz
    if args.kind in ("chirp", "log-chirp"):
        exc = chirp(
            *band,
            args.duration_s,
            fs,
            fade_s=args.fade_s,
            method="logarithmic" if args.kind == "log-chirp" else "linear",
            **common,
        )
    elif args.kind in ("multisine", "log-multisine"):
        exc = multisine(
            *band,
            args.duration_s,
            fs,
            periods=args.periods,
            spacing="log" if args.kind == "log-multisine" else "linear",
            n_lines=args.lines,
            crest_factor=args.crest_factor,
            **common,
        )
    else:
        exc = band_limited_noise(
            *band, args.duration_s, fs, seed=args.seed, fade_s=args.fade_s, **common
        )
    side = args.output.with_suffix(".json")
    meta = json.dumps(excitation_sidecar(exc, args.output.name), indent=2) + "\n"
    files = write_outputs(args.output, excitation_csv(exc), {side: meta}, force=args.force)
    info(
        f"wrote {written(files)}: {exc.kind}, {exc.u.size} samples at {fs:g} Hz, band "
        f"{exc.band_hz[0]:g}-{exc.band_hz[1]:g} Hz, range [{exc.u.min():.4g}, "
        f"{exc.u.max():.4g}], crest factor {exc.crest_factor:.3f}"
    )
    return 0


__all__ = [
    "add_parser",
    "run",
]
