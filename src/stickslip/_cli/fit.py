"""``stickslip fit``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .._errors import StickslipError
from .._io import check_output_folder
from .common import (
    check_outputs,
    cycles,
    display_name,
    info,
    input_file,
    output_file,
    parse_band,
    whole,
    write_output,
    written,
)


def order_range(text: str) -> tuple[int, int]:
    """``P1:P2`` whole numbers of poles, 1 <= P1 <= P2; the type of ``--order-scan``."""
    try:
        lo, hi = (int(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"order scan must be P1:P2 whole numbers of poles (e.g. 2:8), got {text!r}"
        ) from None
    if not 1 <= lo <= hi:
        raise argparse.ArgumentTypeError(f"order scan needs 1 <= P1 <= P2, got {text!r}")
    return lo, hi


def add_parser(sub: Any) -> argparse.ArgumentParser:
    fi = sub.add_parser("fit", help="fit a model to a measured frequency response")
    fi.add_argument(
        "data",
        type=input_file,
        nargs="+",
        help="frequency-response CSV(s) (analyzer export); several measurements on "
        "one frequency grid are averaged and their spread enters the uncertainty",
    )
    fi.add_argument("--poles", required=True, type=cycles, help="total poles (with fixed ones)")
    fi.add_argument("--zeros", required=True, type=whole, help="total zeros (with fixed ones)")
    fi.add_argument("--band-hz", help="fit only LOW:HIGH Hz (default: the whole record)")
    fi.add_argument("--fixed-zeros", help="zeros kept fixed, in --s-unit, e.g. -94.248,-94.248")
    fi.add_argument("--fixed-poles", help="poles kept fixed, in --s-unit, e.g. -11.938,-11.938")
    fi.add_argument(
        "--s-unit",
        choices=["rad/s", "rad/ms", "rad/us"],
        default="rad/ms",
        help="unit of s for the model file and the fixed roots",
    )
    fi.add_argument(
        "--method",
        choices=["vf", "sk"],
        default="vf",
        help="vector fitting or Sanathanan-Koerner iterations",
    )
    fi.add_argument(
        "--minimum-phase",
        action="store_true",
        help="constrain the zeros to the left half plane (a model that inverts exactly); the "
        "fit says when the data call for a non-minimum-phase model",
    )
    fi.add_argument(
        "--weight",
        choices=["auto", "noise", "coherence", "none"],
        default="auto",
        help="point weights: the measured relative noise (from estimate's periodic average), "
        "the coherence, or none; auto takes the first the data have",
    )
    fi.add_argument("--columns", help="column map, e.g. frequency_hz=Freq,magnitude_db=Mag")
    fi.add_argument(
        "--phase-unit",
        choices=["deg", "rad"],
        help="unit of a plain phase column (default: from its name, else deg)",
    )
    fi.add_argument(
        "--skip-rows", type=int, help="lines before the header (analyzer preamble; default: found)"
    )
    fi.add_argument("--delimiter", help="CSV delimiter: , ; or tab (default: found)")
    fi.add_argument(
        "--order-scan",
        metavar="P1:P2",
        type=order_range,
        help="also print the residual against orders from P1 to P2 poles",
    )
    fi.add_argument(
        "--input-unit",
        default="V",
        help="unit of the measured input (the model's input unit)",
    )
    fi.add_argument(
        "--output-unit",
        default="um",
        help="unit of the measured output, e.g. nm if the sensor gives nm",
    )
    fi.add_argument("-o", "--output", required=True, type=output_file, help="model file to write")
    fi.add_argument("--report", type=Path, help="folder for fit.json and bode.png")
    fi.add_argument("--force", action="store_true", help="overwrite an existing output")
    return fi


#: A fit whose relative RMS residual reaches this explains (almost) none of the data: it is
#: refused rather than written. Measured on 2000 points of the paper's model with 1 % noise:
#: 6 poles, 4 zeros 0.010; 4, 2 0.073; 2, 0 (one mode for two) 0.49; 40, 0 0.999.
_USELESS_RESIDUAL = 0.9


def run(args: argparse.Namespace) -> int:
    from .._identify.fit import order_scan
    from .._identify.measure import parse_column_map, read_frequency_response
    from .._identify.workflow import identify, parse_roots, write_report
    from .._io import staged_directory
    from .._model.modelfile import model_to_toml

    check_outputs(args.output, force=args.force)
    scan_poles = range(args.order_scan[0], args.order_scan[1] + 1) if args.order_scan else None
    if args.report is not None:
        check_output_folder(args.report, force=args.force, option="--report")
    columns = parse_column_map(args.columns) if args.columns else None
    records = [
        read_frequency_response(
            p,
            columns=columns,
            phase_unit=args.phase_unit,
            input_unit=args.input_unit,
            output_unit=args.output_unit,
            skip_rows=args.skip_rows,
            delimiter=args.delimiter,
        )
        for p in args.data
    ]
    data = records[0]
    ident = identify(
        records,
        n_poles=args.poles,
        n_zeros=args.zeros,
        band_hz=parse_band(args.band_hz),
        fixed_zeros=parse_roots(args.fixed_zeros, "--fixed-zeros"),
        fixed_poles=parse_roots(args.fixed_poles, "--fixed-poles"),
        s_unit=args.s_unit,
        method=args.method,
        weight=args.weight,
        minimum_phase=args.minimum_phase,
        name=f"fit of {display_name(args.data[0])}"
        + (f" (+{len(args.data) - 1})" if len(args.data) > 1 else ""),
    )
    if ident.fit.residual >= _USELESS_RESIDUAL:
        raise StickslipError(
            f"the fit misses the data (relative RMS residual {ident.fit.residual:.3g}, "
            f"magnitude error up to {ident.errors['magnitude_db_max']:.3g} dB): "
            f"{args.poles} poles and {args.zeros} zeros cannot describe it; compare orders "
            "with --order-scan 2:12, or check the data's columns and units"
        )
    scan = None
    if scan_poles is not None:
        scan = order_scan(
            data.frequency_hz,
            data.response,
            poles=scan_poles,
            band_hz=parse_band(args.band_hz),
            s_unit=args.s_unit,
            method=args.method,
        )
    # the files first: the summary is printed once they are written; with --report the model
    # is written last inside the staged report, so an error or Ctrl-C while the report is drawn
    # leaves neither (the report folder lands just after the model)
    report = None
    if args.report is not None:
        with staged_directory(args.report, force=args.force) as tmp:
            report = write_report(ident, tmp)
            write_output(args.output, model_to_toml(ident.model), force=args.force)
    else:
        write_output(args.output, model_to_toml(ident.model), force=args.force)
    e = ident.errors
    m = ident.model
    info(
        f"fitted {m.order} poles, {m.zeros.size} zeros over {ident.band_hz[0]:g}-"
        f"{ident.band_hz[1]:g} Hz ({ident.fit.n_points} points); residual "
        f"{ident.fit.residual:.3g}, DC gain {m.dc_gain:.5g} {m.unit}"
    )
    info(
        f"  magnitude error max {e['magnitude_db_max']:.3g} dB, rms {e['magnitude_db_rms']:.3g} "
        f"dB; phase error max {e['phase_deg_max']:.3g} deg, rms {e['phase_deg_rms']:.3g} deg"
    )
    if ident.lower_order_errors is not None:
        lo = ident.lower_order_errors
        info(
            f"  lower-order fit (without the fixed pairs): magnitude max "
            f"{lo['magnitude_db_max']:.3g} dB, phase max {lo['phase_deg_max']:.3g} deg"
        )
    for f, zeta in ident.model.resonances():
        info(f"  resonance {f:.1f} Hz, damping ratio {zeta:.4f}")
    u = ident.uncertainty
    info(
        f"  inversion expected to help up to {u.inversion_band_hz[1]:.0f} Hz; "
        f"recommended smoothing cutoff {u.recommended_cutoff_hz:.0f} Hz ({u.reason})"
    )
    for note in ident.fit.notes:
        info(f"  note: {note}")
    if not ident.model.is_minimum_phase and not any(
        "right-half-plane" in n for n in ident.fit.notes
    ):
        info(
            "  note: the fit has right-half-plane zeros; invert it with --method periodic, "
            "noncausal or preview"
        )
    if scan is not None:
        info(scan.table())
    info(f"wrote {written([args.output])}")
    if report is not None:
        info(f"wrote {' and '.join(str(args.report / name) for name in report)}")
    return 0


__all__ = [
    "add_parser",
    "run",
]
