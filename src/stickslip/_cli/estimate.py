"""``stickslip estimate``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .._errors import StickslipError
from .._io import check_new
from .common import cycles, parse_band


def add_parser(sub: Any) -> argparse.ArgumentParser:
    es = sub.add_parser("estimate", help="frequency response (H1, Welch) from time records")
    es.add_argument("records", type=Path, help="CSV with time_s,input,output")
    es.add_argument(
        "-o",
        "--output",
        required=True,
        type=Path,
        help="frequency-response CSV (frequency_hz,magnitude_db,phase_deg,coherence)",
    )
    es.add_argument("--band-hz", help="keep LOW:HIGH only")
    es.add_argument("--nperseg", type=cycles, help="Welch segment length (samples)")
    es.add_argument("--window", default="hann", help="Welch window (default hann)")
    es.add_argument(
        "--skip-s",
        type=float,
        default=0.0,
        help="drop the first seconds of the records (start-up transient)",
    )
    es.add_argument("--columns", help="column map, e.g. time_s=t,input=u,output=y")
    es.add_argument("--force", action="store_true")
    return es


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from .._identify.measure import (
        estimate_frequency_response,
        parse_column_map,
        read_time_records,
        write_frequency_response,
    )

    check_new([args.output], force=args.force)
    columns = None
    if args.columns:
        columns = parse_column_map(args.columns, allowed=("time_s", "input", "output"))
    rec = read_time_records(args.records, columns=columns)
    assert rec.output is not None
    skip = round(args.skip_s * rec.sample_rate_hz)
    if not (0 <= skip < len(rec) // 2):
        raise StickslipError(
            f"--skip-s {args.skip_s:g} s must be >= 0 and leave most of the "
            f"{len(rec) / rec.sample_rate_hz:g} s record"
        )
    frf = estimate_frequency_response(
        rec.input[skip:],
        rec.output[skip:],
        rec.sample_rate_hz,
        nperseg=args.nperseg,
        window=args.window,
        band_hz=parse_band(args.band_hz),
    )
    write_frequency_response(frf, args.output, force=args.force)
    coh = frf.coherence
    print(
        f"wrote {args.output}: {frf.frequency_hz.size} frequencies "
        f"{frf.frequency_hz[0]:g}-{frf.frequency_hz[-1]:g} Hz"
        + ("" if coh is None else f", median coherence {float(np.median(coh)):.3f}")
    )
    return 0
