"""``stickslip estimate``."""

from __future__ import annotations

import argparse
import math
from typing import Any

from .._errors import StickslipError
from .common import (
    check_outputs,
    cycles,
    from_stdin,
    info,
    input_file,
    output_file,
    parse_band,
    write_output,
    written,
)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    es = sub.add_parser(
        "estimate",
        help="frequency response from time records (periodic average or H1, Welch)",
        description="Estimate the frequency response from time records. With the excitation's "
        "sidecar (--excitation EXC.json, or found beside the records) the analysis follows the "
        "excitation: a multisine is averaged over whole periods (rectangular window, the first "
        "period(s) dropped as the transient, the noise from the period-to-period spread); a "
        "chirp or noise gets Welch segments sized from the band's lower edge. --nperseg or "
        "--window choose a Welch analysis yourself.",
    )
    es.add_argument("records", type=input_file, help="CSV with time_s,input,output")
    es.add_argument(
        "-o",
        "--output",
        required=True,
        type=output_file,
        help="frequency-response CSV (frequency_hz,magnitude_db,phase_deg,coherence"
        "[,relative_noise])",
    )
    es.add_argument(
        "--excitation",
        type=input_file,
        help="the excitation's JSON sidecar (from excite); default: RECORDS.json or the only "
        "excitation sidecar in the records' folder (none for records read from stdin)",
    )
    es.add_argument(
        "--band-hz", help="keep LOW:HIGH only (default: the excitation's band, else all)"
    )
    es.add_argument("--nperseg", type=cycles, help="Welch segment length (samples)")
    es.add_argument("--window", help="Welch window, e.g. hann, hamming (default: hann)")
    es.add_argument(
        "--transient-periods",
        type=int,
        help="multisine: periods to drop at the start (default: 1, more while they differ)",
    )
    es.add_argument(
        "--skip-s",
        type=float,
        default=0.0,
        help="drop the first seconds of the records (start-up transient)",
    )
    es.add_argument(
        "--layout",
        choices=["magnitude-db", "magnitude", "real-imag"],
        default="magnitude-db",
        help="the response's columns: magnitude_db,phase_deg; magnitude,phase_deg; real,imag "
        "(a response of exactly 0 needs magnitude or real-imag)",
    )
    es.add_argument("--columns", help="column map, e.g. time_s=t,input=u,output=y")
    es.add_argument("--skip-rows", type=int, help="lines before the header (default: found)")
    es.add_argument("--delimiter", help="CSV delimiter: , ; or tab (default: found)")
    es.add_argument("--force", action="store_true", help="overwrite an existing output")
    return es


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from .._identify.excite import find_excitation_sidecar, read_excitation_sidecar
    from .._identify.measure import (
        estimate_frequency_response,
        estimate_periodic_response,
        frequency_response_csv,
        parse_column_map,
        read_time_records,
        welch_segment_for_band,
    )

    check_outputs(args.output, force=args.force)
    columns = None
    if args.columns:
        columns = parse_column_map(args.columns, allowed=("time_s", "input", "output"))
    rec = read_time_records(
        args.records, columns=columns, skip_rows=args.skip_rows, delimiter=args.delimiter
    )
    assert rec.output is not None
    if not (math.isfinite(args.skip_s) and 0 <= args.skip_s):
        raise StickslipError(f"--skip-s must be a time >= 0 s, got {args.skip_s:g}")
    skip_samples = float(args.skip_s) * float(rec.sample_rate_hz)
    skip = round(skip_samples) if skip_samples < len(rec) else len(rec)
    if not skip < len(rec) // 2:
        raise StickslipError(
            f"--skip-s {args.skip_s:g} s must leave most of the "
            f"{len(rec) / rec.sample_rate_hz:g} s record"
        )
    sidecar = args.excitation
    found = False
    if sidecar is None and not from_stdin(args.records):
        sidecar = find_excitation_sidecar(args.records)
        found = sidecar is not None
    exc_info = None if sidecar is None else read_excitation_sidecar(sidecar)
    if exc_info is not None and abs(rec.sample_rate_hz / exc_info.sample_rate_hz - 1) > 1e-6:
        raise StickslipError(
            f"the records are sampled at {rec.sample_rate_hz:.9g} Hz but the excitation "
            f"{sidecar} at {exc_info.sample_rate_hz:.9g} Hz; record at the excitation's rate or "
            "leave out --excitation"
        )
    band = parse_band(args.band_hz)
    if band is None and exc_info is not None:
        band = exc_info.band_hz
    u, y = rec.input[skip:], rec.output[skip:]
    welch_asked = args.nperseg is not None or args.window is not None
    if exc_info is not None and exc_info.periodic and not welch_asked:
        assert exc_info.period_samples is not None
        frf = estimate_periodic_response(
            u,
            y,
            rec.sample_rate_hz,
            period_samples=exc_info.period_samples,
            lines_hz=exc_info.lines_hz,
            band_hz=band,
            transient_periods=args.transient_periods,
        )
    else:
        if args.transient_periods is not None:
            raise StickslipError("--transient-periods is for a multisine excitation's sidecar")
        nperseg = args.nperseg
        if nperseg is None and exc_info is not None:
            nperseg = welch_segment_for_band(exc_info.band_hz[0], rec.sample_rate_hz, u.size)
        frf = estimate_frequency_response(
            u,
            y,
            rec.sample_rate_hz,
            nperseg=nperseg,
            window=args.window or "hann",
            band_hz=band,
        )
    layout = args.layout.replace("-", "_")
    text = frequency_response_csv(frf, layout=layout)
    write_output(args.output, text, force=args.force)
    if exc_info is not None:
        how = "found beside the records" if found else "given"
        info(f"excitation {sidecar} ({how}): {exc_info.kind}, band {band_text(exc_info.band_hz)}")
    info(f"  {frf.source}")
    coh, noise = frf.coherence, frf.relative_noise
    info(
        f"wrote {written([args.output])}: {frf.frequency_hz.size} frequencies "
        f"{frf.frequency_hz[0]:g}-{frf.frequency_hz[-1]:g} Hz"
        + ("" if coh is None else f", median coherence {float(np.median(coh)):.4f}")
        + ("" if noise is None else f", median relative noise {float(np.median(noise)):.2%}")
    )
    return 0


def band_text(band: tuple[float, float]) -> str:
    return f"{band[0]:g}-{band[1]:g} Hz"


__all__ = [
    "add_parser",
    "band_text",
    "run",
]
