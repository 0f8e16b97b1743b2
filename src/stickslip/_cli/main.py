"""The ``stickslip`` command line.

Every error caused by the user's input is one line on stderr and exit code 2; nothing is written
when a run fails.
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import json
import math
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from .. import __version__
from .._errors import StickslipError
from .._feedforward.core import METHODS
from .._motor.tasks import MOTOR_AXES
from .._studies.compare import COMPARE_METHODS

DEFAULT_FREE_CLI = ("mu_static", "mu_kinetic", "inertia_kg_m2", "contact_radius_m")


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


def _limit_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--input-range",
        type=_range,
        default=(-150.0, 150.0),
        help="amplifier range LOW:HIGH in the input unit (default -150:150), or none",
    )
    p.add_argument(
        "--slew-rate",
        type=_positive("slew rate"),
        help="amplifier slew-rate limit, input unit per s",
    )


def _axis_option(axis: str) -> str:
    """CLI name of a sweep axis (plural where the CLI lists values)."""
    return {"amplitude": "amplitudes", "cutoff_hz": "cutoffs_hz"}.get(axis, axis)


def _device_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--device", type=Path, help="device file (TOML); default: the calibrated paper device"
    )
    p.add_argument("--model", type=Path, help="actuator model file; default: the paper's model")
    _limit_options(p)


def _engine_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://HOST:8786")
    p.add_argument("--workers", type=_cycles, help="local worker processes (default: all cores)")
    p.add_argument("--serial", action="store_true", help="run in this process, one by one")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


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
    inv.add_argument("--method", choices=[*METHODS, "preview", "band-limited"], default="inverse")
    inv.add_argument(
        "--preview-s",
        type=float,
        help="preview: preview time in s (default: what 1e-6 accuracy needs)",
    )
    inv.add_argument("--band-hz", help="band-limited: invert within LOW:HIGH, DC-gain outside")
    inv.add_argument(
        "--hysteresis-inverse",
        choices=["paper"],
        help="put the Prandtl-Ishlinskii inverse of the simulated true actuator in "
        "series with the linear inverse (with --start periodic); 'simulated' is "
        "then the true actuator's noise-free response",
    )
    inv.add_argument(
        "--input-weight",
        type=float,
        default=0.0,
        help="optimal: input weight relative to |G(0)|^2 (0: exact inversion)",
    )
    _limit_options(inv)
    inv.add_argument(
        "--clip",
        action="store_true",
        help="clip an input beyond the limits (with a warning) instead of failing",
    )
    inv.add_argument("-o", "--output", required=True, type=Path, help="OUT.csv (+ OUT.json)")
    inv.add_argument("--force", action="store_true", help="overwrite existing outputs")

    c = sub.add_parser("calibrate", help="fit device parameters to a measured speed curve")
    c.add_argument(
        "speeds", type=Path, help="speed CSV: frequency_hz,method,speed[,weight,relation]"
    )
    c.add_argument("-o", "--output", required=True, type=Path, help="device file to write (TOML)")
    c.add_argument(
        "--device",
        type=Path,
        help="start device file; default: the paper-like disk with Coulomb friction",
    )
    c.add_argument("--model", type=Path, help="actuator model file; default: the paper's model")
    c.add_argument(
        "--friction",
        choices=["coulomb", "lugre"],
        help="friction law of the start device (overrides the start file's)",
    )
    c.add_argument(
        "--free",
        default=",".join(DEFAULT_FREE_CLI),
        help="comma-separated parameters to fit (default %(default)s; also amplitude, "
        "duty, cutoff_hz)",
    )
    c.add_argument(
        "--threshold",
        type=_positive("threshold"),
        help="measurement threshold: |speed| below it was reported as 0 (paper: 0.035)",
    )
    c.add_argument("--max-evaluations", type=_cycles, default=400)
    c.add_argument("--force", action="store_true", help="overwrite an existing output")

    sw = sub.add_parser("sweep", help="mean motor speed against driving frequency (Fig. 8)")
    where = sw.add_mutually_exclusive_group(required=True)
    where.add_argument("--out", type=Path, help="output folder (speed.csv, speed.png, sweep.json)")
    where.add_argument(
        "--resume",
        type=Path,
        metavar="DIR",
        help="carry on an interrupted sweep in DIR (same settings)",
    )
    _device_options(sw)
    sw.add_argument("--frequencies-hz", default="30:200:10", help="START:STOP:STEP or a list")
    sw.add_argument("--methods", default="dc-gain,inverse", help="comma-separated methods")
    sw.add_argument(
        "--threshold",
        type=_positive("threshold"),
        help="report |speed| below this as 0 (the paper's practice: 0.035 rad/s)",
    )
    sw.add_argument(
        "--paper-threshold",
        action="store_true",
        help="the paper's measurement practice: speeds below 0.035 rad/s reported as 0",
    )
    units = {
        "amplitude": "um",
        "cutoff_hz": "Hz",
        "inertia_kg_m2": "kg m^2",
        "contact_radius_m": "m",
    }
    for axis in MOTOR_AXES:
        unit = units.get(axis, "")
        sw.add_argument(
            "--" + _axis_option(axis).replace("_", "-"),
            metavar="LIST",
            help=f"sweep axis {axis}{(' (' + unit + ')') if unit else ''}: a list or "
            "START:STOP:STEP",
        )
    _engine_options(sw)
    sw.add_argument("--force", action="store_true", help="start afresh in an existing --out")

    de = sub.add_parser("design", help="find the drive that makes the motor fastest")
    _device_options(de)
    de.add_argument("--frequencies-hz", default="30:300:10", help="START:STOP:STEP or a list")
    de.add_argument("--methods", default="dc-gain,inverse")
    de.add_argument("--amplitudes", metavar="LIST", help="also search these amplitudes (um)")
    de.add_argument("--cutoffs-hz", metavar="LIST", help="also search these smoothing cutoffs")
    de.add_argument("--out", type=Path, help="folder for design.json and design.csv")
    _engine_options(de)
    de.add_argument("--force", action="store_true", help="replace an existing --out")

    ex = sub.add_parser("excite", help="excitation signals for an analyzer or DAQ (CSV)")
    ex.add_argument(
        "--kind",
        required=True,
        choices=["chirp", "log-chirp", "multisine", "log-multisine", "noise"],
    )
    ex.add_argument("--band-hz", required=True, help="LOW:HIGH excited band in Hz, e.g. 10:2000")
    ex.add_argument(
        "--duration-s",
        type=_positive("duration"),
        default=1.0,
        help="length (chirp, noise) or one period (multisine), s",
    )
    ex.add_argument("--periods", type=_cycles, default=1, help="multisine periods to write")
    ex.add_argument("--lines", type=_cycles, help="multisine: number of lines (log spacing)")
    ex.add_argument(
        "--crest-factor",
        type=_positive("crest factor"),
        help="multisine: target crest factor (reported if it cannot be met)",
    )
    ex.add_argument("--sample-rate-hz", type=_positive("sample rate"), default=20_000.0)
    ex.add_argument(
        "--input-range",
        type=_range,
        default=(-150.0, 150.0),
        help="amplifier range LOW:HIGH the signal fills (default -150:150)",
    )
    ex.add_argument("--margin", type=float, default=0.0, help="stay this far inside the range")
    ex.add_argument("--fade-s", type=float, default=0.0, help="fade in/out (chirp, noise), s")
    ex.add_argument("--seed", type=int, default=0, help="noise: random seed")
    ex.add_argument("-o", "--output", required=True, type=Path, help="CSV: time_s,input")
    ex.add_argument("--force", action="store_true")

    si = sub.add_parser("simulate", help="the model's response to an input CSV (time_s,input)")
    si.add_argument("input", type=Path, help="CSV with time_s,input (e.g. from excite)")
    si.add_argument("--model", type=Path, help="model file; default: the paper's model")
    si.add_argument(
        "--hold",
        choices=["zoh", "foh", "cubic"],
        default="zoh",
        help="input between samples (default zoh: what a DAC plays)",
    )
    si.add_argument(
        "--true-actuator",
        choices=["paper"],
        help="play through the simulated true actuator (hysteresis, creep, shifted resonance, "
        "sensor noise) instead of the model; the input is one period",
    )
    si.add_argument("--periods", type=_cycles, default=4, help="with --true-actuator: periods")
    si.add_argument(
        "--noise",
        type=float,
        default=0.0,
        help="add Gaussian output noise of this rms (output unit)",
    )
    si.add_argument("--seed", type=int, default=0)
    si.add_argument("-o", "--output", required=True, type=Path, help="CSV time_s,input,output")
    si.add_argument("--force", action="store_true")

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
    es.add_argument("--nperseg", type=_cycles, help="Welch segment length (samples)")
    es.add_argument("--window", default="hann", help="Welch window (default hann)")
    es.add_argument(
        "--skip-s",
        type=float,
        default=0.0,
        help="drop the first seconds of the records (start-up transient)",
    )
    es.add_argument("--columns", help="column map, e.g. time_s=t,input=u,output=y")
    es.add_argument("--force", action="store_true")

    fi = sub.add_parser("fit", help="fit a model to a measured frequency response")
    fi.add_argument(
        "data",
        type=Path,
        nargs="+",
        help="frequency-response CSV(s) (analyzer export); several measurements on "
        "one frequency grid are averaged and their spread enters the uncertainty",
    )
    fi.add_argument("--poles", required=True, type=_cycles, help="total poles (with fixed ones)")
    fi.add_argument("--zeros", required=True, type=int, help="total zeros (with fixed ones)")
    fi.add_argument("--band-hz", help="fit only LOW:HIGH")
    fi.add_argument("--fixed-zeros", help="zeros kept fixed, in --s-unit, e.g. -94.248,-94.248")
    fi.add_argument("--fixed-poles", help="poles kept fixed, in --s-unit, e.g. -11.938,-11.938")
    fi.add_argument("--s-unit", choices=["rad/s", "rad/ms", "rad/us"], default="rad/ms")
    fi.add_argument(
        "--method",
        choices=["vf", "sk"],
        default="vf",
        help="vector fitting (default) or Sanathanan-Koerner iterations",
    )
    fi.add_argument("--weight", choices=["coherence", "none"], default="coherence")
    fi.add_argument("--columns", help="column map, e.g. frequency_hz=Freq,magnitude_db=Mag")
    fi.add_argument("--phase-unit", choices=["deg", "rad"], help="unit of a plain phase column")
    fi.add_argument(
        "--order-scan",
        metavar="P1:P2",
        help="also print the residual against orders from P1 to P2 poles",
    )
    fi.add_argument("-o", "--output", required=True, type=Path, help="model file to write")
    fi.add_argument("--report", type=Path, help="folder for fit.json and bode.png")
    fi.add_argument("--force", action="store_true")

    co = sub.add_parser("compare", help="DC-gain, shaping, ZPETC, exact, optimal, iterative")
    _device_options(co)
    co.add_argument("--frequencies-hz", default="50,100,200", help="a list or START:STOP:STEP")
    co.add_argument("--methods", default=",".join(COMPARE_METHODS))
    co.add_argument(
        "--optimal-weight",
        type=_positive("optimal weight"),
        default=1e-2,
        help="input weight of the optimal inverse, relative to |G(0)|^2",
    )
    co.add_argument(
        "--out", required=True, type=Path, help="folder for compare.csv, compare.json, compare.png"
    )
    co.add_argument("--force", action="store_true")

    it = sub.add_parser("iterate", help="one iteration of inversion-based iterative control")
    it.add_argument("--state", required=True, type=Path, help="folder holding the iteration")
    it.add_argument(
        "--measured", type=Path, help="CSV time_s,output: the response measured to the last input"
    )
    it.add_argument(
        "--init", action="store_true", help="start: write input_0.csv for the drive given below"
    )
    it.add_argument("--model", type=Path, help="model file; default: the paper's model")
    it.add_argument(
        "--waveform", default="sawtooth", choices=["sawtooth", "parabolic", "cycloidal", "hybrid"]
    )
    it.add_argument("--frequency-hz", type=_positive("frequency"), default=200.0)
    it.add_argument("--amplitude", type=_positive("amplitude"), default=50.0)
    it.add_argument("--duty", type=_duty, default=0.8)
    it.add_argument("--cutoff-hz", type=_positive("cutoff"), default=500.0)
    it.add_argument("--sample-rate-hz", type=_positive("sample rate"), default=100_000.0)
    it.add_argument("--law", choices=["model", "model-free"], default="model")
    it.add_argument("--gain", type=_positive("gain"), default=1.0, help="learning gain rho")

    mc = sub.add_parser(
        "montecarlo", help="tracking error and speed over a population of perturbed actuators"
    )
    _device_options(mc)
    mc.add_argument("--out", required=True, type=Path, help="folder (journal, montecarlo.json)")
    mc.add_argument("--samples", type=_cycles, default=100)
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
    _engine_options(mc)
    mc.add_argument("--resume", action="store_true", help="carry on an interrupted study in --out")
    mc.add_argument("--force", action="store_true")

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
    from .._model.modelfile import load_model
    from .._model.paper import paper_lower_order_model, paper_model

    if path is None:
        return paper_lower_order_model() if lower else paper_model()
    if lower:
        raise StickslipError("--lower-order applies to the built-in paper model only")
    return load_model(path)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .._report.reproduce import print_progress, reproduce

    metrics = reproduce(args.out, force=args.force, progress=print_progress)
    t = metrics["tracking"]
    print(
        f"200 Hz max tracking error: DC-gain {t['200']['dc_gain']['max_error']:.3g} um, "
        f"inverse {t['200']['inverse']['max_error']:.3g} um; report: {args.out / 'report.html'}"
    )
    return 0


def _invert_method(args: argparse.Namespace, model: Any) -> Any:
    from .._feedforward.stable import (
        BandLimitedInverse,
        OptimalInverse,
        PreviewInverse,
        preview_needed_s,
    )

    if args.method == "preview":
        t = args.preview_s if args.preview_s is not None else preview_needed_s(model, 1e-6)
        if not (math.isfinite(t) and t >= 0):
            raise StickslipError(f"--preview-s must be a non-negative time, got {t}")
        return PreviewInverse(t)
    if args.method == "band-limited":
        band = _band(args.band_hz)
        if band is None:
            raise StickslipError("--method band-limited needs --band-hz LOW:HIGH")
        return BandLimitedInverse(band)
    if args.method == "optimal":
        if not (math.isfinite(args.input_weight) and args.input_weight >= 0):
            raise StickslipError(f"--input-weight must be >= 0, got {args.input_weight}")
        return OptimalInverse(input_weight=args.input_weight * model.dc_gain**2)
    return METHODS[args.method]


#: Methods whose input starts before or goes on after the motion (frequency domain, noncausal,
#: or inverting slow internal dynamics like ZPETC): finite moves get rest for them.
_NONCAUSAL = ("periodic", "noncausal", "preview", "optimal", "band-limited", "zpetc")


def _finite_move_for(method: str, model: Any, waveform: Any, common: dict[str, Any]) -> Any:
    """A finite move with enough rest for the method: post-actuation rest after the motion and,
    for models with right-half-plane zeros, pre-actuation rest before it."""
    from .._feedforward.stable import actuation_times, with_lead_in
    from .._waveform.waveform import finite_move

    if method not in _NONCAUSAL:
        return finite_move(waveform, **common)
    times = actuation_times(model)
    post = max(times.post_s, 14 * model.internal_time_constant_s())
    if method == "band-limited":  # the band edge's taper rings on in time: give it as long again
        post *= 2
    pre = times.pre_s if not model.is_minimum_phase else 0.0
    move = finite_move(waveform, settle_s=post + pre, **common)
    return with_lead_in(move, pre) if pre > 0 else move


def _with_hysteresis_inverse(
    args: argparse.Namespace, model: Any, traj: Any, ff: Any
) -> tuple[Any, Any]:
    """The linear inverse followed by the true actuator's hysteresis inverse, and the true
    actuator's noise-free periodic response to it."""
    from .._actuator.true_actuator import paper_true_actuator

    if not traj.periodic:
        raise StickslipError("--hysteresis-inverse needs --start periodic (a periodic drive)")
    n = round(args.sample_rate_hz / args.frequency_hz)
    if abs(n - args.sample_rate_hz / args.frequency_hz) > 1e-9 * n:
        raise StickslipError("--hysteresis-inverse needs a whole number of samples per period")
    true = paper_true_actuator(model, noise_rms=0.0)
    u_period = true.hysteresis_compensation(np.asarray(ff.input[:n]))
    y_period = true.respond(u_period, args.sample_rate_hz, periods=1, noise=False)
    reps = -(-traj.n_samples // n)
    return (
        np.tile(u_period, reps)[: traj.n_samples],
        np.tile(np.asarray(y_period), reps)[: traj.n_samples],
    )


def _cmd_invert(args: argparse.Namespace) -> int:
    from .._actuator.simulate import simulate
    from .._feedforward.core import feedforward
    from .._io import write_files_atomically
    from .._model.modelfile import model_to_toml
    from .._waveform.waveform import (
        WAVEFORMS,
        Hybrid,
        Samples,
        Smoothing,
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
    method = _invert_method(args, model)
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
        traj = _finite_move_for(args.method, model, wf, common)
    limits = _limits(args, clip=args.clip)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ff = feedforward(model, traj, method, limits=limits)
    for w in caught:
        print(f"stickslip: warning: {w.message}", file=sys.stderr)
    u_out = np.asarray(ff.input)
    if args.hysteresis_inverse:
        u_out, sim_y = _with_hysteresis_inverse(args, model, traj, ff)
    else:
        # "simulated" is the model's response to the input from rest, as the file promises.
        sim_y = simulate(model, ff.input, args.sample_rate_hz, hold=ff.hold).y
    buf = io.StringIO()
    buf.write("time_s,desired,input,simulated\n")
    np.savetxt(buf, np.column_stack([traj.t_s, traj.y, u_out, sim_y]), delimiter=",", fmt="%.10g")
    err = sim_y - traj.y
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
        "hold": ff.hold,
        "hysteresis_inverse": args.hysteresis_inverse,
        "model": {
            "file": None if args.model is None else str(args.model),
            "toml": model_to_toml(model),
        },
        "results": {
            "max_abs_input": float(np.max(np.abs(u_out))),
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
        f"{r['max_abs_input']:.4g} {model.input_unit}, max tracking error ("
        f"{'true actuator, periodic' if args.hysteresis_inverse else 'simulated from rest'}) "
        f"{r['max_tracking_error']:.3g} {model.output_unit}"
    )
    return 0


def _start_device(path: Path | None, friction: str | None) -> tuple[Any, Any]:
    from .._device.friction import Coulomb, LuGre
    from .._device.simulate import RotaryDisk
    from .._motor.devicefile import load_device
    from .._motor.motor import Device, Drive

    if path is None:
        device, drive = Device(RotaryDisk.paper_like(), Coulomb(), name="paper-like disk"), None
    else:
        device, drive = load_device(path)
    if friction is not None:
        fr = device.friction
        law = Coulomb if friction == "coulomb" else LuGre
        if not isinstance(fr, law):
            device = dataclasses.replace(
                device, friction=law(mu_static=fr.mu_static, mu_kinetic=fr.mu_kinetic)
            )
    return device, Drive() if drive is None else drive


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from .._motor.devicefile import save_device
    from .._studies.calibrate import calibrate, read_speeds

    if args.output.exists() and not args.force:
        raise StickslipError(f"{args.output} already exists; pass --force to overwrite it")
    if not args.output.absolute().parent.exists():
        raise StickslipError(f"folder {args.output.parent} does not exist; create it first")
    data = read_speeds(args.speeds)
    model = _load(args.model)
    device, drive = _start_device(args.device, args.friction)
    free = tuple(x.strip() for x in args.free.split(",") if x.strip())
    print(f"fitting {', '.join(free)} to {len(data)} points of {args.speeds}", file=sys.stderr)
    res = calibrate(
        data,
        model,
        device,
        drive,
        free=free,
        threshold=args.threshold,
        max_evaluations=args.max_evaluations,
        progress=lambda msg: print(f"  {msg}", file=sys.stderr, flush=True),
    )
    unit = device.speed_unit
    print(
        f"{'frequency_hz':>12} {'method':>8} {'rel':>3} {'measured':>10} {'fitted':>10} "
        f"{'residual':>10}  ({unit})"
    )
    for p in res.points:
        print(
            f"{p['frequency_hz']:12g} {p['method']:>8} {p['relation']:>3} {p['measured']:10.4f} "
            f"{p['fitted']:10.4f} {p['residual']:10.4f}"
        )
    print(
        f"rms residual {res.rms_residual:.4g} {unit} after {res.evaluations} evaluations "
        f"({res.elapsed_s:.1f} s)"
    )
    for k, v in res.fitted.items():
        print(f"  {k} = {v:.6g} (start {res.initial[k]:.6g})")
    calib = {
        "data": str(args.speeds),
        "threshold": args.threshold,
        "free": list(free),
        "rms_residual": res.rms_residual,
        "evaluations": res.evaluations,
        "frequency_hz": [p["frequency_hz"] for p in res.points],
        "method": [p["method"] for p in res.points],
        "relation": [p["relation"] for p in res.points],
        "measured": [p["measured"] for p in res.points],
        "fitted": [p["fitted_raw"] for p in res.points],
        "residual": [p["residual"] for p in res.points],
    }
    save_device(res.device, args.output, drive=res.drive, calibration=calib, force=args.force)
    print(f"wrote {args.output}")
    return 0


def _limits(args: argparse.Namespace, *, clip: bool = False) -> Any:
    from .._feedforward.core import InputLimits

    if args.input_range is None and args.slew_rate is None:
        return None
    lo, hi = args.input_range if args.input_range is not None else (-math.inf, math.inf)
    return InputLimits(lo, hi, args.slew_rate, clip)


def _engine(args: argparse.Namespace) -> dict[str, Any]:
    if args.serial and args.scheduler:
        raise StickslipError("--serial and --scheduler exclude each other; choose one")
    return {
        "executor": "serial" if args.serial else ("dask" if args.scheduler else "processes"),
        "scheduler": args.scheduler,
        "workers": args.workers,
        "progress": not args.no_progress,
    }


def _device_and_drive(args: argparse.Namespace) -> tuple[Any, Any, Any]:
    from .._motor.devicefile import load_device, paper_device_path
    from .._motor.motor import Drive

    device, drive = load_device(args.device or paper_device_path())
    return device, (Drive() if drive is None else drive), _load(args.model)


def _prepare_out(out: Path, *, force: bool, resume: bool) -> None:
    from .._sweep.engine import JOURNAL_NAME

    if resume:
        if not (out / JOURNAL_NAME).is_file():
            raise StickslipError(f"{out} holds no sweep to resume ({JOURNAL_NAME} is missing)")
        return
    if out.exists() and not out.is_dir():
        raise StickslipError(f"{out} exists and is not a folder; choose another --out")
    if out.exists() and any(out.iterdir()):
        if not force:
            raise StickslipError(
                f"{out} already holds results; pass --force to start afresh or --resume {out}"
            )
        (out / JOURNAL_NAME).unlink(missing_ok=True)
    if not out.absolute().parent.exists():
        raise StickslipError(f"folder {out.absolute().parent} does not exist; create it first")
    out.mkdir(exist_ok=True)


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .._io import atomic_write_text
    from .._studies.calibrate import speeds_csv
    from .._studies.speedsweep import (
        PAPER_THRESHOLD,
        curve_of,
        fig8_findings,
        parse_range,
        plot_speed,
        speed_rows,
        speed_sweep,
    )
    from .._sweep.engine import SweepInterrupted

    resume = args.resume is not None
    out: Path = args.resume if resume else args.out
    device, drive, model = _device_and_drive(args)
    freqs = parse_range(args.frequencies_hz, "--frequencies-hz")
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    threshold = PAPER_THRESHOLD if args.paper_threshold else args.threshold
    axes = {}
    for axis in MOTOR_AXES:
        name = _axis_option(axis)
        text = getattr(args, name)
        if text:
            axes[axis] = parse_range(text, "--" + name.replace("_", "-"))
    _prepare_out(out, force=args.force, resume=resume)
    try:
        res = speed_sweep(
            device,
            model,
            drive,
            frequencies_hz=freqs,
            methods=methods,
            axes=axes,
            threshold=threshold,
            limits=_limits(args),
            out_dir=out,
            resume=resume,
            **_engine(args),
        )
    except SweepInterrupted as exc:
        done = len(exc.result.results)
        print(
            f"stickslip sweep: interrupted; {done} of {exc.n_total} points are kept in "
            f"{out}; carry on with: stickslip sweep --resume {out} (same options)",
            file=sys.stderr,
        )
        return 130
    rows = speed_rows(res)
    atomic_write_text(out / "speed.csv", speeds_csv(rows), force=True)
    curve = curve_of(res, device.speed_unit)
    plot_speed(curve, out / "speed.png")
    summary: dict[str, Any] = {
        "device": device.name,
        "unit": device.speed_unit,
        "threshold": threshold,
        "points": len(rows),
        "resumed": res.n_resumed,
        "elapsed_s": res.elapsed_s,
        "speed": curve.as_dict(),
    }
    unsettled = [
        {"frequency_hz": t.get("frequency_hz"), "method": t.get("method")}
        | {k: t[k] for k in axes if k in t}
        for t, r in zip(res.tasks, res.results, strict=True)
        if r.get("feasible", True) and r.get("settled") is False
    ]
    if drive.steady_state == "periodic":
        summary["unsettled"] = unsettled
    if not axes and {"dc-gain", "inverse"} <= set(methods):
        try:
            summary["fig8_findings"] = fig8_findings(curve)
        except StickslipError:
            pass
    atomic_write_text(out / "sweep.json", json.dumps(summary, indent=2) + "\n", force=True)
    print(
        f"{len(rows)} points ({res.n_resumed} resumed) in {res.elapsed_s:.1f} s; wrote "
        f"{out / 'speed.csv'}, {out / 'speed.png'}, {out / 'sweep.json'}"
    )
    if drive.steady_state == "periodic" and unsettled:
        print(
            f"stickslip sweep: warning: {len(unsettled)} point(s) did not settle on an attracting "
            "periodic orbit (listed in sweep.json 'unsettled'); their speeds depend on the "
            "history of the run",
            file=sys.stderr,
        )
    return 0


def _cmd_design(args: argparse.Namespace) -> int:
    from .._io import staged_directory
    from .._studies.calibrate import speeds_csv
    from .._studies.design import design
    from .._studies.speedsweep import parse_range

    device, drive, model = _device_and_drive(args)
    if args.out is not None and args.out.exists() and not args.force:
        raise StickslipError(f"{args.out} already exists; pass --force to replace it")
    res = design(
        device,
        model,
        drive,
        frequencies_hz=parse_range(args.frequencies_hz, "--frequencies-hz"),
        methods=[m.strip() for m in args.methods.split(",") if m.strip()],
        amplitudes=parse_range(args.amplitudes, "--amplitudes") if args.amplitudes else None,
        cutoffs_hz=parse_range(args.cutoffs_hz, "--cutoffs-hz") if args.cutoffs_hz else None,
        limits=_limits(args),
        **_engine(args),
    )
    unit = res.unit
    for m, b in res.best.items():
        print(
            f"{m:>8}: {b['speed']:.4f} {unit} at {b['frequency_hz']:g} Hz, amplitude "
            f"{b['amplitude']:g} um, cutoff {b['cutoff_hz']:g} Hz, peak input "
            f"{b['peak_input']:.1f} V"
        )
    for m in res.summary()["best"].keys() ^ {m.strip() for m in args.methods.split(",")}:
        print(f"{m:>8}: no feasible setting within the input limits")
    if res.gain_over_dc is not None:
        print(f"inversion is {res.gain_over_dc:.2f} times as fast as the DC-gain drive")
    if args.out is not None:
        with staged_directory(args.out, force=args.force) as tmp:
            (tmp / "design.json").write_text(json.dumps(res.summary(), indent=2) + "\n")
            (tmp / "design.csv").write_text(speeds_csv(list(res.rows)))
        print(f"wrote {args.out / 'design.json'} and {args.out / 'design.csv'}")
    return 0


def _band(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        lo, hi = (float(x) for x in text.split(":"))
    except ValueError:
        raise StickslipError(f"band must be LOW:HIGH in Hz (e.g. 10:1000), got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
        raise StickslipError(f"band needs 0 <= LOW < HIGH, got {text!r}")
    return lo, hi


def _cmd_excite(args: argparse.Namespace) -> int:
    from .._identify.excite import band_limited_noise, chirp, multisine, write_excitation_csv

    band = _band(args.band_hz)
    assert band is not None
    if args.input_range is None:
        raise StickslipError("excite needs an amplifier range (--input-range LOW:HIGH)")
    if args.output.exists() and not args.force:
        raise StickslipError(f"{args.output} already exists; pass --force to overwrite it")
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
    write_excitation_csv(exc, args.output, force=args.force)
    print(
        f"wrote {args.output}: {exc.kind}, {exc.u.size} samples at {fs:g} Hz, band "
        f"{exc.band_hz[0]:g}-{exc.band_hz[1]:g} Hz, range [{exc.u.min():.4g}, "
        f"{exc.u.max():.4g}], crest factor {exc.crest_factor:.3f}"
    )
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .._actuator.simulate import simulate
    from .._identify.measure import read_time_records
    from .._io import atomic_write_text

    if args.output.exists() and not args.force:
        raise StickslipError(f"{args.output} already exists; pass --force to overwrite it")
    if not (math.isfinite(args.noise) and args.noise >= 0):
        raise StickslipError(f"--noise must be a non-negative rms, got {args.noise}")
    model = _load(args.model)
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
    buf = io.StringIO()
    buf.write("time_s,input,output\n")
    np.savetxt(buf, np.column_stack([t, u, y]), delimiter=",", fmt="%.10g")
    atomic_write_text(args.output, buf.getvalue(), force=args.force)
    print(f"wrote {args.output}: {y.size} samples, output in {model.output_unit}")
    return 0


def _cmd_estimate(args: argparse.Namespace) -> int:
    from .._identify.measure import (
        estimate_frequency_response,
        parse_column_map,
        read_time_records,
        write_frequency_response,
    )

    if args.output.exists() and not args.force:
        raise StickslipError(f"{args.output} already exists; pass --force to overwrite it")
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
        band_hz=_band(args.band_hz),
    )
    write_frequency_response(frf, args.output, force=args.force)
    coh = frf.coherence
    print(
        f"wrote {args.output}: {frf.frequency_hz.size} frequencies "
        f"{frf.frequency_hz[0]:g}-{frf.frequency_hz[-1]:g} Hz"
        + ("" if coh is None else f", median coherence {float(np.median(coh)):.3f}")
    )
    return 0


def _cmd_fit(args: argparse.Namespace) -> int:
    from .._identify.fit import order_scan
    from .._identify.measure import parse_column_map, read_frequency_response
    from .._identify.workflow import identify, parse_roots, write_report
    from .._io import staged_directory
    from .._model.modelfile import save_model

    for p in (args.output,):
        if p.exists() and not args.force:
            raise StickslipError(f"{p} already exists; pass --force to overwrite it")
    if args.report is not None and args.report.exists() and not args.force:
        raise StickslipError(f"{args.report} already exists; pass --force to replace it")
    columns = parse_column_map(args.columns) if args.columns else None
    records = [
        read_frequency_response(p, columns=columns, phase_unit=args.phase_unit) for p in args.data
    ]
    data = records[0]
    ident = identify(
        records,
        n_poles=args.poles,
        n_zeros=args.zeros,
        band_hz=_band(args.band_hz),
        fixed_zeros=parse_roots(args.fixed_zeros, "--fixed-zeros"),
        fixed_poles=parse_roots(args.fixed_poles, "--fixed-poles"),
        s_unit=args.s_unit,
        method=args.method,
        weight=args.weight,
        name=f"fit of {args.data[0].name}"
        + (f" (+{len(args.data) - 1})" if len(args.data) > 1 else ""),
    )
    e = ident.errors
    print(
        f"fitted {args.poles} poles, {args.zeros} zeros over {ident.band_hz[0]:g}-"
        f"{ident.band_hz[1]:g} Hz ({ident.fit.n_points} points)"
    )
    print(
        f"  magnitude error max {e['magnitude_db_max']:.3g} dB, rms {e['magnitude_db_rms']:.3g} "
        f"dB; phase error max {e['phase_deg_max']:.3g} deg, rms {e['phase_deg_rms']:.3g} deg"
    )
    if ident.lower_order_errors is not None:
        lo = ident.lower_order_errors
        print(
            f"  lower-order fit (without the fixed pairs): magnitude max "
            f"{lo['magnitude_db_max']:.3g} dB, phase max {lo['phase_deg_max']:.3g} deg"
        )
    for f, zeta in ident.model.resonances():
        print(f"  resonance {f:.1f} Hz, damping ratio {zeta:.4f}")
    u = ident.uncertainty
    print(
        f"  inversion expected to help up to {u.inversion_band_hz[1]:.0f} Hz; "
        f"recommended smoothing cutoff {u.recommended_cutoff_hz:.0f} Hz ({u.reason})"
    )
    if not ident.model.is_minimum_phase:
        print("  note: the fit has right-half-plane zeros; use the periodic inverse")
    if args.order_scan:
        lo_p, hi_p = (int(x) for x in args.order_scan.split(":"))
        scan = order_scan(
            data.frequency_hz,
            data.response,
            poles=range(lo_p, hi_p + 1),
            band_hz=_band(args.band_hz),
            s_unit=args.s_unit,
            method=args.method,
        )
        print(scan.table())
    save_model(ident.model, args.output, force=args.force)
    print(f"wrote {args.output}")
    if args.report is not None:
        with staged_directory(args.report, force=args.force) as tmp:
            write_report(ident, tmp)
        print(f"wrote {args.report / 'fit.json'} and {args.report / 'bode.png'}")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from .._io import staged_directory
    from .._studies.calibrate import speeds_csv
    from .._studies.compare import compare, plot_compare
    from .._studies.speedsweep import parse_range

    if args.out.exists() and not args.force:
        raise StickslipError(f"{args.out} already exists; pass --force to replace it")
    device, drive, model = _device_and_drive(args)
    rows = compare(
        model,
        device,
        drive,
        frequencies_hz=parse_range(args.frequencies_hz, "--frequencies-hz"),
        methods=[m.strip() for m in args.methods.split(",") if m.strip()],
        limits=_limits(args),
        optimal_weight=args.optimal_weight,
    )
    print(
        f"{'method':>14} {'Hz':>6} {'max err':>10} {'rms err':>10} {'peak in':>9} "
        f"{'speed':>8}  ({model.output_unit}, {model.input_unit}, {device.speed_unit})"
    )
    for r in rows:
        sp = "-" if r.speed is None else f"{r.speed:.4f}"
        print(
            f"{r.method:>14} {r.frequency_hz:6g} {r.max_error:10.3g} {r.rms_error:10.3g} "
            f"{r.peak_input:9.2f} {sp:>8}"
        )
    table = [r.as_dict() for r in rows]
    with staged_directory(args.out, force=args.force) as tmp:
        (tmp / "compare.json").write_text(json.dumps(table, indent=2) + "\n")
        (tmp / "compare.csv").write_text(
            speeds_csv(
                [
                    {
                        "frequency_hz": r.frequency_hz,
                        "method": r.method,
                        "speed": r.speed,
                        "max_error": r.max_error,
                        "rms_error": r.rms_error,
                        "peak_input": r.peak_input,
                    }
                    for r in rows
                ]
            )
        )
        plot_compare(rows, str(tmp / "compare.png"))
    print(f"wrote {args.out / 'compare.csv'}, compare.json, compare.png")
    return 0


def _cmd_iterate(args: argparse.Namespace) -> int:
    from .._control.iterative import IterationSettings, IterationSetup, iterate_step
    from .._waveform.waveform import WAVEFORMS, Smoothing, periodic_trajectory

    if args.init == (args.measured is not None):
        raise StickslipError("give either --init (first call) or --measured FILE (each next call)")
    setup = None
    if args.init:
        model = _load(args.model)
        traj = periodic_trajectory(
            WAVEFORMS[args.waveform](args.duty),
            frequency_hz=args.frequency_hz,
            amplitude=args.amplitude,
            sample_rate_hz=args.sample_rate_hz,
            cycles=1,
            smoothing=Smoothing(args.cutoff_hz),
            derivatives=model.relative_degree + 1,
            unit=model.output_unit,
        )
        text = None if args.model is None else args.model.read_text(encoding="utf-8")
        setup = IterationSetup(
            model, traj, IterationSettings(law=args.law, gain=args.gain), model_text=text
        )
    report = iterate_step(args.state, args.measured, init=setup)
    print(report.summary())
    return 0


def _cmd_montecarlo(args: argparse.Namespace) -> int:
    from .._io import atomic_write_text
    from .._studies.montecarlo import monte_carlo
    from .._studies.speedsweep import parse_range
    from .._sweep.engine import SweepInterrupted

    _prepare_out(args.out, force=args.force, resume=args.resume)
    device, drive, model = _device_and_drive(args)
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
            limits=_limits(args),
            out_dir=args.out,
            resume=args.resume,
            **_engine(args),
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


def _cmd_model(args: argparse.Namespace) -> int:
    from .._model.modelfile import save_model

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
    handlers = {
        "reproduce": _cmd_reproduce,
        "invert": _cmd_invert,
        "model": _cmd_model,
        "calibrate": _cmd_calibrate,
        "sweep": _cmd_sweep,
        "design": _cmd_design,
        "excite": _cmd_excite,
        "estimate": _cmd_estimate,
        "simulate": _cmd_simulate,
        "fit": _cmd_fit,
        "compare": _cmd_compare,
        "iterate": _cmd_iterate,
        "montecarlo": _cmd_montecarlo,
    }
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
