"""``stickslip export``: a drive as DAC codes a looping generator or a DAQ card plays."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from .._errors import StickslipError
from .common import (
    check_outputs,
    info,
    is_stdout,
    limit_options,
    limits_from,
    load_model_arg,
    method_settings,
    output_file,
    positive,
    write_outputs,
    written,
)
from .invert import add_method_options, add_waveform_options, smoothing_from, waveform_from

__all__ = ["DAC_DEFAULTS", "add_dac_options", "add_parser", "dac_from", "format_for", "run"]

_EXTENSIONS = {".csv": "csv", ".npy": "npy", ".wav": "wav", ".bin": "bin"}


def dac_range(text: str) -> tuple[float, float]:
    """``LOW:HIGH`` in volts, LOW < HIGH; the type of ``--dac-range``."""
    try:
        lo, hi = (float(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"DAC range must be LOW:HIGH in volts (e.g. -10:10), got {text!r}"
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise argparse.ArgumentTypeError(f"DAC range needs LOW < HIGH, got {text!r}")
    return lo, hi


def dac_bits(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"DAC bits must be a whole number, got {text!r}") from None
    if not 2 <= v <= 32:
        raise argparse.ArgumentTypeError(f"DAC bits must be 2 to 32, got {text!r}")
    return v


#: The DAC options' defaults (``iterate`` leaves them None to tell what was given).
DAC_DEFAULTS: dict[str, Any] = {
    "dac_range": (-10.0, 10.0),
    "dac_bits": 16,
    "amplifier_gain": 15.0,
}


def add_dac_options(p: argparse.ArgumentParser, *, defaults: bool = True) -> None:
    """The DAC, the amplifier and the file format (shared with ``iterate``, which passes
    ``defaults=False`` and fills them in with :func:`dac_from`)."""
    g = p.add_argument_group("DAC and file")
    g.add_argument(
        "--dac-range",
        type=dac_range,
        default=DAC_DEFAULTS["dac_range"] if defaults else None,
        metavar="LOW:HIGH",
        help="the DAC's output range in volts",
    )
    g.add_argument(
        "--dac-bits",
        type=dac_bits,
        default=DAC_DEFAULTS["dac_bits"] if defaults else None,
        help="the DAC's resolution in bits",
    )
    g.add_argument(
        "--amplifier-gain",
        type=positive("amplifier gain"),
        default=DAC_DEFAULTS["amplifier_gain"] if defaults else None,
        help="amplifier volts per DAC volt",
    )
    g.add_argument(
        "--format",
        choices=["csv", "npy", "wav", "bin"],
        help="csv (time_s,code,input,desired), npy (codes), wav, bin (little-endian codes); "
        "default: from the output's extension (csv for -o -)",
    )
    g.add_argument(
        "--wav-sample",
        choices=["int16", "int32", "float32"],
        help="WAV sample type (default: int16 up to 16 bits, else int32)",
    )


def dac_from(args: argparse.Namespace) -> Any:
    """The DAC of the options (their defaults where not given)."""
    from .._output.dac import DAC

    given = {k: getattr(args, k) for k in DAC_DEFAULTS}
    v = {k: DAC_DEFAULTS[k] if x is None else x for k, x in given.items()}
    lo, hi = v["dac_range"]
    return DAC(lo, hi, v["dac_bits"], v["amplifier_gain"])


def format_for(path: Path, fmt: str | None) -> str:
    """The format asked, or the one of the file's extension; a mismatch is refused."""
    ext = _EXTENSIONS.get(path.suffix.lower())
    if fmt is None:
        if ext is None:
            raise StickslipError(
                f"cannot tell the format of {path.name}; end it in .csv, .npy, .wav or .bin, "
                "or give --format"
            )
        return ext
    if ext is not None and ext != fmt:
        raise StickslipError(
            f"output {path.name} ends in {path.suffix} but --format is {fmt}; make them agree"
        )
    return fmt


def add_parser(sub: Any) -> argparse.ArgumentParser:
    ex = sub.add_parser(
        "export",
        help="a drive as DAC codes: ramp-in, a loop that closes seamlessly, ramp-out",
        description="Compute the feedforward input of a periodic drive for the DAC's hold "
        "(zero-order by default), as integer DAC codes in three segments a generator plays "
        "in turn: a ramp-in from rest, a loop of whole samples holding whole periods (played "
        "as often as wanted), a ramp-out back to rest; with a JSON sidecar FILE.json.",
    )
    add_waveform_options(ex)
    add_method_options(ex)
    limit_options(ex)
    ex.add_argument(
        "--frequency-tolerance",
        type=float,
        default=1e-3,
        help="largest relative error of the frequency the loop plays",
    )
    ex.add_argument(
        "--ramp-periods",
        type=positive("ramp periods"),
        default=20.0,
        help="periods the ramp-in (ramp-out) takes to rise (fall)",
    )
    ex.add_argument(
        "--dac-lowpass-hz",
        type=positive("low-pass cutoff"),
        help="a known reconstruction low-pass after the DAC (Butterworth, -3 dB here): the "
        "input is computed for it in series with the actuator",
    )
    ex.add_argument(
        "--dac-lowpass-order", type=int, default=2, help="the reconstruction low-pass's order"
    )
    ex.add_argument(
        "--latency-samples",
        type=int,
        default=0,
        help="the DAC's output latency in samples, compensated by advancing the data",
    )
    add_dac_options(ex)
    ex.add_argument(
        "-o", "--output", required=True, type=output_file, help="FILE (+ its sidecar FILE.json)"
    )
    ex.add_argument("--force", action="store_true", help="overwrite existing outputs")
    return ex


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from .._actuator.simulate import periodic_initial_state, simulate
    from .._feedforward.registry import method_for
    from .._model.modelfile import model_to_toml
    from .._output.dac import quantize
    from .._output.formats import encode, sidecar_dict, sidecar_path
    from .._output.segments import looped_drive

    out = args.output
    fmt = (args.format or "csv") if is_stdout(out) else format_for(out, args.format)
    side = sidecar_path(out)
    check_outputs(out, [side], force=args.force)
    if not (math.isfinite(args.frequency_tolerance) and args.frequency_tolerance >= 0):
        raise StickslipError(
            f"--frequency-tolerance must be >= 0, got {args.frequency_tolerance!r}"
        )
    if fmt == "wav" and args.wav_sample == "int16" and args.dac_bits > 16:
        raise StickslipError(
            f"a {args.dac_bits}-bit DAC's codes do not fit int16 WAV samples; use --wav-sample "
            "int32 or float32"
        )
    dac = dac_from(args)
    actuator = load_model_arg(args.model)
    model = actuator
    if args.dac_lowpass_hz is not None:
        from .._output.dac import with_reconstruction_filter

        model = with_reconstruction_filter(actuator, args.dac_lowpass_hz, args.dac_lowpass_order)
    settings = method_settings(args)
    settings.setdefault("hold", "zoh")  # what a DAC plays
    method = method_for(args.method, model, settings)
    fs = args.sample_rate_hz
    drive = looped_drive(
        model,
        waveform_from(args),
        method,
        frequency_hz=args.frequency_hz,
        amplitude=args.amplitude,
        sample_rate_hz=fs,
        direction=args.direction,
        smoothing=smoothing_from(args),
        frequency_tolerance=args.frequency_tolerance,
        ramp_periods=args.ramp_periods,
        limits=limits_from(args),
        latency_samples=args.latency_samples,
    )
    q = quantize(drive.input, dac)
    hold = drive.hold
    loop = drive.segment("loop")
    y_loop = drive.desired[loop]
    # what the quantization costs on the loop's periodic steady state
    u_loop = np.asarray(drive.input[loop])
    exact = simulate(model, u_loop, fs, x0=drive.loop.initial_state, hold=hold).y  # type: ignore[arg-type]
    played = q.played[loop]
    x0q = periodic_initial_state(model, played, fs, hold=hold)  # type: ignore[arg-type]
    quant = simulate(model, played, fs, x0=x0q, hold=hold).y  # type: ignore[arg-type]
    whole = simulate(model, q.played, fs, hold=hold).y  # type: ignore[arg-type]
    err_exact = float(np.max(np.abs(exact - y_loop)))
    err_quant = float(np.max(np.abs(quant - y_loop)))
    err_whole = float(np.max(np.abs(whole - drive.desired)))
    grid = drive.grid
    extra: dict[str, Any] = {
        "command": "export",
        "method": method.name,
        "loop_periods": grid.periods,
        "loop_samples": grid.samples,
        "frequency_relative_error": grid.relative_error,
        "ramp_periods": drive.ramp_periods,
        "latency_samples": drive.latency_samples,
        "settings": {
            "waveform": args.waveform,
            "duty": args.duty,
            "amplitude": args.amplitude,
            "direction": args.direction,
            "smoothing": {
                "kind": args.filter,
                "cutoff_hz": args.cutoff_hz,
                "order": args.filter_order,
            },
            "method_settings": {k: v for k, v in settings.items() if k != "hold"},
        },
        "input_limits": None
        if args.input_range is None and args.slew_rate is None
        else {"range": args.input_range, "slew_per_s": args.slew_rate},
        "model": {
            "file": None if args.model is None else str(args.model),
            "toml": model_to_toml(actuator),
        },
        "reconstruction_lowpass": None
        if args.dac_lowpass_hz is None
        else {
            "kind": "butterworth",
            "cutoff_hz": args.dac_lowpass_hz,
            "order": args.dac_lowpass_order,
        },
        "results": {
            "units": {"input": model.input_unit, "output": model.output_unit},
            "max_abs_input": float(np.max(np.abs(drive.input))),
            "max_abs_code": int(np.max(np.abs(q.codes.astype(np.int64)))),
            "quantization_max_input_error": q.max_error,
            "loop_tracking_error": err_exact,
            "loop_tracking_error_quantized": err_quant,
            "file_tracking_error_quantized": err_whole,
            "join_mismatch": drive.join_mismatch,
        },
    }
    meta = sidecar_dict(
        fmt=fmt,
        dac=dac,
        sample_rate_hz=fs,
        frequency_hz_asked=args.frequency_hz,
        frequency_hz_played=grid.frequency_hz,
        segments=drive.segments,
        hold=hold,
        extra=extra,
        wav_sample=args.wav_sample,
    )
    data = encode(
        fmt,
        codes=q.codes,
        dac=dac,
        sample_rate_hz=fs,
        played=q.played,
        desired=np.asarray(drive.desired),
        wav_sample=args.wav_sample,
    )
    files = write_outputs(out, data, {side: json.dumps(meta, indent=2) + "\n"}, force=args.force)
    s = drive.segments
    rel = grid.relative_error
    played_txt = (
        f"{grid.frequency_hz:.8g} Hz"
        if rel == 0
        else f"{grid.frequency_hz:.8g} Hz (asked {args.frequency_hz:g}, {rel:+.2e})"
    )
    info(
        f"wrote {written(files[:1])} ({q.codes.size} samples: ramp-in {s['ramp_in'][1]}, loop "
        f"{grid.samples} = {grid.periods} period{'s' if grid.periods > 1 else ''} at "
        f"{played_txt}, ramp-out {s['ramp_out'][1] - s['ramp_out'][0]})"
        + ("" if len(files) < 2 else f" and {side}")
        + f"; hold "
        f"{hold}; loop tracking error {err_exact:.3g} {model.output_unit}, "
        f"{err_quant:.3g} {model.output_unit} with {dac.bits}-bit codes"
    )
    return 0
