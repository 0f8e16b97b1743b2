"""``stickslip reproduce``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .common import info, quiet


def add_parser(sub: Any) -> argparse.ArgumentParser:
    r = sub.add_parser("reproduce", help="reproduce Sec. II and III-B of the paper into a folder")
    r.add_argument("--out", required=True, type=Path, help="output folder (created)")
    r.add_argument("--force", action="store_true", help="replace an existing output folder")
    return r


def run(args: argparse.Namespace) -> int:
    from .._report.reproduce import print_progress, reproduce

    progress = None if quiet() else print_progress
    metrics = reproduce(args.out, force=args.force, progress=progress)
    t = metrics["tracking"]
    info(
        f"200 Hz max tracking error: DC-gain {t['200']['dc_gain']['max_error']:.3g} um, "
        f"inverse {t['200']['inverse']['max_error']:.3g} um; report: {args.out / 'report.html'}"
    )
    return 0


__all__ = [
    "add_parser",
    "run",
]
