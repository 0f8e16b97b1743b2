"""The ``stickslip`` command line.

Every error caused by the user's input is one line on stderr and exit code 2; nothing is written
when a run fails.
"""

from __future__ import annotations

import argparse
import io
import json
import math
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from . import __version__
from ._errors import StickslipError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _positive(name: str) -> Any:
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not math.isfinite(v) or v <= 0:
            raise argparse.ArgumentTypeError(f"{name} must be positive and finite, got {text!r}")
        return v

    return parse


def _duty(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"duty must be a number, got {text!r}") from None
    if not (math.isfinite(v) and 0 < v <= 1):
        raise argparse.ArgumentTypeError(f"duty must be in (0, 1], got {text!r}")
    return v


def _cycles(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"cycles must be a whole number, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"cycles must be at least 1, got {text!r}")
    return v


def _range(text: str) -> tuple[float, float] | None:
    if text.lower() == "none":
        return None
    try:
        lo, hi = (float(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"input range must be LOW:HIGH (e.g. -150:150) or none, got {text!r}"
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise argparse.ArgumentTypeError(f"input range needs LOW < HIGH, got {text!r}")
    return lo, hi


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="stickslip",
        description="Drive piezo stick-slip positioners: models, waveforms, inversion-based "
        "feedforward and simulation (units: input V, output um, frequency Hz, time s).",
    )
    p.add_argument("--version", action="version", version=f"stickslip {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = sub.add_parser("reproduce", help="reproduce Sec. II and III-B of the paper into a folder")
    r.add_argument("--out", required=True, type=Path, help="output folder (created)")
    r.add_argument("--force", action="store_true", help="replace an existing output folder")

    inv = sub.add_parser("invert", help="compute a feedforward input for a driving waveform")
    inv.add_argument("--model", type=Path, help="model file (TOML); default: the paper's model")
    inv.add_argument(
        "--waveform", required=True, choices=["sawtooth", "parabolic", "cycloidal", "hybrid", "csv"]
    )
    inv.add_argument(
        "--waveform-file",
        type=Path,
        help="with --waveform csv: one period of positions (header row)",
    )
    inv.add_argument("--frequency-hz", required=True, type=_positive("frequency"))
    inv.add_argument(
        "--amplitude",
        required=True,
        type=_positive("amplitude"),
        help="peak-to-peak of the ramp, in the model's output unit (um)",
    )
    inv.add_argument(
        "--duty",
        type=_duty,
        default=1.0,
        help="ramp fraction of the period, in (0, 1]; 1.0 = instant retrace",
    )
    inv.add_argument("--blend", type=float, default=0.5, help="hybrid: parabolic share in [0, 1]")
    inv.add_argument("--direction", choices=["forward", "backward"], default="forward")
    inv.add_argument(
        "--cutoff-hz",
        type=_positive("cutoff"),
        default=500.0,
        help="smoothing cutoff (Remark 2), default 500 Hz",
    )
    inv.add_argument(
        "--filter",
        choices=["butterworth", "bessel", "gaussian", "none"],
        default="butterworth",
        help="zero-phase smoothing filter",
    )
    inv.add_argument("--filter-order", type=int, default=4)
    inv.add_argument("--sample-rate-hz", type=_positive("sample rate"), default=100_000.0)
    inv.add_argument("--cycles", type=_cycles, default=10)
    inv.add_argument(
        "--start",
        choices=["rest", "periodic"],
        default="rest",
        help="rest: a finite move from and to rest (default); periodic: periodic steady state",
    )
    inv.add_argument("--method", choices=["inverse", "periodic", "dc-gain"], default="inverse")
    inv.add_argument(
        "--input-range",
        type=_range,
        default=(-150.0, 150.0),
        help="amplifier range LOW:HIGH in the input unit (default -150:150), or none",
    )
    inv.add_argument(
        "--slew-rate",
        type=_positive("slew rate"),
        help="amplifier slew-rate limit, input unit per s",
    )
    inv.add_argument(
        "--clip",
        action="store_true",
        help="clip an input beyond the limits (with a warning) instead of failing",
    )
    inv.add_argument("-o", "--output", required=True, type=Path, help="OUT.csv (+ OUT.json)")
    inv.add_argument("--force", action="store_true", help="overwrite existing outputs")

    m = sub.add_parser("model", help="show a model's facts, or write it as a model file")
    m.add_argument("file", nargs="?", type=Path, help="model file; default: the paper's model")
    m.add_argument(
        "--lower-order",
        action="store_true",
        help="with the paper's model: the lower-order model (no z3,4, p5,6)",
    )
    m.add_argument(
        "--sample-rate-hz",
        type=_positive("sample rate"),
        default=100_000.0,
        help="rate for the zero-order-hold zeros shown",
    )
    m.add_argument("--export", type=Path, help="write the model to this TOML file")
    m.add_argument("--force", action="store_true", help="overwrite an existing --export file")
    return p


def _load(path: Path | None, lower: bool = False) -> Any:
    from ._modelfile import load_model
    from ._paper import paper_lower_order_model, paper_model

    if path is None:
        return paper_lower_order_model() if lower else paper_model()
    if lower:
        raise StickslipError("--lower-order applies to the built-in paper model only")
    return load_model(path)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from ._reproduce import print_progress, reproduce

    metrics = reproduce(args.out, force=args.force, progress=print_progress)
    t = metrics["tracking"]
    print(
        f"200 Hz max tracking error: DC-gain {t['200']['dc_gain']['max_error']:.3g} um, "
        f"inverse {t['200']['inverse']['max_error']:.3g} um; report: {args.out / 'report.html'}"
    )
    return 0


def _cmd_invert(args: argparse.Namespace) -> int:
    from ._actuator import simulate
    from ._feedforward import METHODS, InputLimits, feedforward
    from ._io import write_files_atomically
    from ._modelfile import model_to_toml
    from ._waveform import (
        WAVEFORMS,
        Hybrid,
        Samples,
        Smoothing,
        finite_move,
        periodic_trajectory,
    )

    out_csv = args.output
    out_json = out_csv.with_suffix(".json")
    if out_csv.suffix.lower() != ".csv":
        raise StickslipError(f"output {out_csv} should end in .csv")
    for p in (out_csv, out_json):
        if p.exists() and not args.force:
            raise StickslipError(f"{p} already exists; pass --force to overwrite it")
    model = _load(args.model)
    if args.waveform == "csv":
        if args.waveform_file is None:
            raise StickslipError("--waveform csv needs --waveform-file FILE.csv")
        wf: Any = Samples.from_csv(args.waveform_file)
    elif args.waveform == "hybrid":
        wf = Hybrid(args.duty, args.blend)
    else:
        wf = WAVEFORMS[args.waveform](args.duty)
    smoothing = Smoothing(args.cutoff_hz, args.filter, args.filter_order)
    method = METHODS[args.method]
    common: dict[str, Any] = dict(
        frequency_hz=args.frequency_hz,
        amplitude=args.amplitude,
        sample_rate_hz=args.sample_rate_hz,
        cycles=args.cycles,
        direction=args.direction,
        smoothing=smoothing,
        derivatives=model.relative_degree + 1,
        unit=model.output_unit,
    )
    if args.start == "periodic":
        traj = periodic_trajectory(wf, **common)
    else:
        settle = 14 * model.internal_time_constant_s() if args.method == "periodic" else 0.0
        traj = finite_move(wf, settle_s=settle, **common)
    limits = None
    if args.input_range is not None or args.slew_rate is not None:
        lo, hi = args.input_range if args.input_range is not None else (-math.inf, math.inf)
        limits = InputLimits(lo, hi, args.slew_rate, args.clip)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ff = feedforward(model, traj, method, limits=limits)
    for w in caught:
        print(f"stickslip: warning: {w.message}", file=sys.stderr)
    # "simulated" is the model's response to the input from rest, as the file promises.
    sim = simulate(model, ff.input, args.sample_rate_hz)
    buf = io.StringIO()
    buf.write("time_s,desired,input,simulated\n")
    np.savetxt(
        buf, np.column_stack([traj.t_s, traj.y, ff.input, sim.y]), delimiter=",", fmt="%.10g"
    )
    err = sim.y - traj.y
    sidecar: dict[str, Any] = {
        "command": "invert",
        "columns": {
            "time_s": "s",
            "desired": model.output_unit,
            "input": model.input_unit,
            "simulated": model.output_unit,
        },
        "method": ff.method,
        "settings": traj.settings,
        "input_limits": None
        if limits is None
        else {
            "low": limits.low,
            "high": limits.high,
            "slew_per_s": limits.slew_per_s,
            "clip": limits.clip,
        },
        "clipped": ff.clipped,
        "model": {
            "file": None if args.model is None else str(args.model),
            "toml": model_to_toml(model),
        },
        "results": {
            "max_abs_input": float(np.max(np.abs(ff.input))),
            "max_tracking_error": float(np.max(np.abs(err))),
            "rms_tracking_error": float(np.sqrt(np.mean(err**2))),
        },
    }
    write_files_atomically(
        {
            out_csv: buf.getvalue().encode(),
            out_json: (json.dumps(sidecar, indent=2) + "\n").encode(),
        },
        force=args.force,
    )
    r = sidecar["results"]
    print(
        f"wrote {out_csv} ({traj.n_samples} samples) and {out_json}; max |input| "
        f"{r['max_abs_input']:.4g} {model.input_unit}, max tracking error (simulated from rest) "
        f"{r['max_tracking_error']:.3g} {model.output_unit}"
    )
    return 0


def _cmd_model(args: argparse.Namespace) -> int:
    from ._modelfile import save_model

    model = _load(args.file, args.lower_order)
    d = model.discretize(args.sample_rate_hz)
    print(f"name: {model.name}")
    print(f"s unit: {model.s_unit}; unit: {model.unit}; gain K: {model.gain:.6g}")
    print(f"DC gain: {model.dc_gain:.6g} {model.unit}")
    print(f"poles ({model.s_unit}): " + ", ".join(f"{p:.6g}" for p in model.poles))
    print(f"zeros ({model.s_unit}): " + ", ".join(f"{z:.6g}" for z in model.zeros))
    for f, zeta in model.resonances():
        print(f"resonance: {f:.1f} Hz, damping ratio {zeta:.4f}")
    print(
        f"relative degree: {model.relative_degree}; minimum phase: {model.is_minimum_phase}; "
        f"stable: {model.is_stable}"
    )
    print(
        f"ZOH zeros at {args.sample_rate_hz:g} Hz: "
        + ", ".join(f"{z:.4g}" for z in d.zeros)
        + ("" if d.is_minimum_phase else "  (outside the unit circle: do not invert G(z))")
    )
    if args.export is not None:
        save_model(model, args.export, force=args.force)
        print(f"wrote {args.export}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # usage errors (code 2), --help and --version (code 0)
        return int(exc.code) if isinstance(exc.code, int) else 2
    handlers = {"reproduce": _cmd_reproduce, "invert": _cmd_invert, "model": _cmd_model}
    try:
        return handlers[args.command](args)
    except StickslipError as exc:
        print(f"stickslip {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("stickslip: interrupted; nothing was written", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
