"""``stickslip iterate``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .._errors import StickslipError
from .common import duty, info, input_file, limit_options, limits_from, load_model_arg, positive
from .export import DAC_DEFAULTS, add_dac_options, dac_from


def add_parser(sub: Any) -> argparse.ArgumentParser:
    it = sub.add_parser("iterate", help="one iteration of inversion-based iterative control")
    it.add_argument("--state", required=True, type=Path, help="folder holding the iteration")
    it.add_argument(
        "--measured",
        type=Path,
        help="CSV time_s,output: the response measured to the last input (a file: the state "
        "records its path)",
    )
    it.add_argument(
        "--init", action="store_true", help="start: write input_0.csv for the drive given below"
    )
    it.add_argument(
        "--model", type=input_file, help="with --init: model file; default: the paper's model"
    )
    it.add_argument(
        "--waveform",
        default="sawtooth",
        choices=["sawtooth", "parabolic", "cycloidal", "hybrid"],
        help="with --init: the driving waveform",
    )
    it.add_argument(
        "--frequency-hz",
        type=positive("frequency"),
        default=200.0,
        help="with --init: driving frequency, Hz",
    )
    it.add_argument(
        "--amplitude",
        type=positive("amplitude"),
        default=50.0,
        help="with --init: peak-to-peak of the ramp (model output unit)",
    )
    it.add_argument(
        "--duty", type=duty, default=0.8, help="with --init: ramp fraction of the period"
    )
    it.add_argument(
        "--cutoff-hz", type=positive("cutoff"), default=500.0, help="with --init: smoothing cutoff"
    )
    it.add_argument(
        "--sample-rate-hz",
        type=positive("sample rate"),
        default=100_000.0,
        help="with --init: samples per second",
    )
    it.add_argument(
        "--law",
        choices=["model", "model-free"],
        default="model",
        help="with --init: the update law (model-based inversion, or model-free)",
    )
    it.add_argument("--gain", type=positive("gain"), default=1.0, help="learning gain rho")
    it.add_argument(
        "--hold",
        choices=["zoh", "foh", "cubic"],
        help="the reconstruction the input is played with, recorded in the state: zoh (a DAC's "
        "staircase: the held model's response is inverted and updated with), foh, or cubic "
        "(smooth; the default: cubic)",
    )
    limit_options(it)
    add_dac_options(it, defaults=False)
    it.add_argument(
        "--force", action="store_true", help="with --init: overwrite an input_0.csv in --state"
    )
    return it


def run(args: argparse.Namespace) -> int:
    from .._control.iterative import IterationSettings, IterationSetup, iterate_step
    from .._waveform.waveform import WAVEFORMS, Smoothing, periodic_trajectory

    if args.init == (args.measured is not None):
        raise StickslipError("give either --init (first call) or --measured FILE (each next call)")
    dac_given = [k for k in (*DAC_DEFAULTS, "wav_sample") if getattr(args, k) is not None]
    if not args.init:
        fixed = [*dac_given, *(["format"] if args.format else []), *(["hold"] if args.hold else [])]
        if fixed:
            flags = ", ".join("--" + k.replace("_", "-") for k in fixed)
            raise StickslipError(
                f"{flags}: set once, with --init (kept in state.json); leave out with --measured"
            )
    elif dac_given and args.format is None:
        flags = ", ".join("--" + k.replace("_", "-") for k in dac_given)
        raise StickslipError(f"{flags} describe the code files: give --format too")
    setup = None
    if args.init:
        model = load_model_arg(args.model)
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
        settings = IterationSettings(
            law=args.law, gain=args.gain, limits=limits_from(args), hold=args.hold or "cubic"
        )
        code_file = None
        if args.format is not None:
            from .._output.formats import CodeFile

            code_file = CodeFile(args.format, dac_from(args), args.wav_sample)
        setup = IterationSetup(model, traj, settings, model_text=text, code_file=code_file)
    report = iterate_step(args.state, args.measured, init=setup, force=args.force)
    info(report.summary())
    return 0


__all__ = [
    "add_parser",
    "run",
]
