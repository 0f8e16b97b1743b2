"""``stickslip invert``."""

from __future__ import annotations

import argparse
import io
import json
import sys
import warnings
from typing import Any

from .._errors import InputLimitError, MoveRestError, StickslipError
from .._feedforward.registry import DEFAULT_METHOD, METHOD_ENTRIES, NAMES
from .common import (
    check_outputs,
    cycles,
    duty,
    info,
    input_file,
    is_stdout,
    limit_options,
    limits_from,
    load_model_arg,
    method_options,
    method_settings,
    output_file,
    positive,
    write_outputs,
    written,
)


def _invert_method(args: argparse.Namespace, model: Any) -> Any:
    """The method named by ``--method``, built from its settings (the registry's options);
    a setting the method does not take is refused."""
    from .._feedforward.registry import method_for

    return method_for(args.method, model, method_settings(args))


def _finite_move_for(method: Any, model: Any, waveform: Any, common: dict[str, Any]) -> Any:
    """A finite move with the rest the method needs (``method.finite_move_rest``): rest after
    the motion and, before it (moved ahead with ``with_lead_in``), pre-actuation room."""
    from .._feedforward.stable import with_lead_in
    from .._waveform.waveform import finite_move

    rest = method.finite_move_rest(model)
    move = finite_move(waveform, settle_s=rest.after_s + rest.before_s, **common)
    return with_lead_in(move, rest.before_s) if rest.before_s > 0 else move


def _trajectory(args: argparse.Namespace, model: Any, method: Any) -> Any:
    """The desired trajectory of the options: periodic, or a finite move with the rest the
    method needs."""
    from .._waveform.waveform import periodic_trajectory

    common: dict[str, Any] = dict(
        frequency_hz=args.frequency_hz,
        amplitude=args.amplitude,
        sample_rate_hz=args.sample_rate_hz,
        cycles=args.cycles,
        direction=args.direction,
        smoothing=smoothing_from(args),
        derivatives=model.relative_degree + 1,
        unit=model.output_unit,
    )
    wf = waveform_from(args)
    if args.start == "periodic":
        return periodic_trajectory(wf, **common)
    return _finite_move_for(method, model, wf, common)


def _rest_refusal(
    args: argparse.Namespace, model: Any, method: Any, limits: Any, exc: MoveRestError
) -> StickslipError:
    """The refusal of a finite move whose input does not start or end at rest although the
    move has the rest the method asks for (the command sizes it): the smoothed waveform's
    content reaches the sample rate. Smoother settings are tried, and the first that works is
    named (or, if none does, the periodic steady state)."""
    from .._feedforward.core import feedforward

    tries: list[tuple[str, dict[str, Any]]] = []
    if args.filter != "gaussian":
        tries.append(("--filter gaussian", {"filter": "gaussian"}))
    tries.append((f"--cutoff-hz {args.cutoff_hz / 2:g}", {"cutoff_hz": args.cutoff_hz / 2}))
    if args.waveform in ("sawtooth", "parabolic", "cycloidal", "hybrid") and args.duty == 1.0:
        tries.append(("--duty 0.9", {"duty": 0.9}))
    for text, change in tries:
        trial = argparse.Namespace(**{**vars(args), **change})
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                feedforward(model, _trajectory(trial, model, method), method, limits=limits)
        except StickslipError:
            continue
        return StickslipError(
            f"{exc.diagnosis}; the move has the rest the method needs, but the smoothed "
            f"waveform's content reaches the sample rate: smooth it more, {text} works"
        )
    return StickslipError(
        f"{exc.diagnosis}; smoothing more did not help (--filter gaussian, a lower --cutoff-hz): "
        "drive the periodic steady state instead (--start periodic)"
    )


def _with_hysteresis_inverse(
    args: argparse.Namespace, model: Any, traj: Any, ff: Any
) -> tuple[Any, Any]:
    """The linear inverse followed by the true actuator's hysteresis inverse, and the true
    actuator's noise-free periodic response to it."""
    import numpy as np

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


def add_waveform_options(p: argparse.ArgumentParser) -> None:
    """The model and the driving waveform (shared with ``export``)."""
    p.add_argument("--model", type=input_file, help="model file (TOML); default: the paper's model")
    p.add_argument(
        "--waveform",
        required=True,
        choices=["sawtooth", "parabolic", "cycloidal", "hybrid", "csv"],
        help="the driving waveform's shape; csv: one period read from --waveform-file",
    )
    p.add_argument(
        "--waveform-file",
        type=input_file,
        help="with --waveform csv: one period of positions (header row)",
    )
    p.add_argument(
        "--frequency-hz", required=True, type=positive("frequency"), help="driving frequency, Hz"
    )
    p.add_argument(
        "--amplitude",
        required=True,
        type=positive("amplitude"),
        help="peak-to-peak of the ramp, in the model's output unit (um)",
    )
    p.add_argument(
        "--duty",
        type=duty,
        default=1.0,
        help="ramp fraction of the period, in (0, 1]; 1.0 = instant retrace",
    )
    p.add_argument("--blend", type=float, default=0.5, help="hybrid: parabolic share in [0, 1]")
    p.add_argument(
        "--direction",
        choices=["forward", "backward"],
        default="forward",
        help="the way the ramp moves the body",
    )
    p.add_argument(
        "--cutoff-hz",
        type=positive("cutoff"),
        default=500.0,
        help="smoothing cutoff (Remark 2), Hz",
    )
    p.add_argument(
        "--filter",
        choices=["butterworth", "bessel", "gaussian", "none"],
        default="butterworth",
        help="zero-phase smoothing filter",
    )
    p.add_argument("--filter-order", type=int, default=4, help="order of the smoothing filter")
    p.add_argument(
        "--sample-rate-hz",
        type=positive("sample rate"),
        default=100_000.0,
        help="samples per second of the trajectory and the input",
    )


def add_method_options(p: argparse.ArgumentParser) -> None:
    """``--method`` and the methods' settings (``--hold`` among them; shared with ``export``)."""
    p.add_argument(
        "--method",
        choices=NAMES,
        default=DEFAULT_METHOD,
        metavar="METHOD",
        help="feedforward method: " + "; ".join(f"{e.name}: {e.summary}" for e in METHOD_ENTRIES),
    )
    method_options(p)


def waveform_from(args: argparse.Namespace) -> Any:
    """The waveform named by ``--waveform`` (and ``--duty``, ``--blend``, ``--waveform-file``)."""
    from .._waveform.waveform import WAVEFORMS, Hybrid, Samples

    if args.waveform == "csv":
        if args.waveform_file is None:
            raise StickslipError("--waveform csv needs --waveform-file FILE.csv")
        return Samples.from_csv(args.waveform_file)
    if args.waveform == "hybrid":
        return Hybrid(args.duty, args.blend)
    return WAVEFORMS[args.waveform](args.duty)


def smoothing_from(args: argparse.Namespace) -> Any:
    """The smoothing of ``--cutoff-hz``, ``--filter``, ``--filter-order``."""
    from .._waveform.waveform import Smoothing

    return Smoothing(args.cutoff_hz, args.filter, args.filter_order)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    inv = sub.add_parser("invert", help="compute a feedforward input for a driving waveform")
    add_waveform_options(inv)
    inv.add_argument("--cycles", type=cycles, default=10, help="driving periods")
    inv.add_argument(
        "--start",
        choices=["rest", "periodic"],
        default="rest",
        help="rest: a finite move from and to rest; periodic: the periodic steady state",
    )
    add_method_options(inv)
    inv.add_argument(
        "--hysteresis-inverse",
        choices=["paper"],
        help="put the Prandtl-Ishlinskii inverse of the simulated true actuator in "
        "series with the linear inverse (with --start periodic); 'simulated' is "
        "then the true actuator's noise-free response",
    )
    limit_options(inv)
    inv.add_argument(
        "--clip",
        action="store_true",
        help="clip an input beyond the limits (with a warning) instead of failing",
    )
    inv.add_argument(
        "-o", "--output", required=True, type=output_file, help="OUT.csv (+ its sidecar OUT.json)"
    )
    inv.add_argument("--force", action="store_true", help="overwrite existing outputs")
    return inv


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from .._actuator.simulate import simulate
    from .._feedforward.core import feedforward
    from .._model.modelfile import model_to_toml

    out_csv = args.output
    if out_csv.suffix.lower() != ".csv" and not is_stdout(out_csv):
        raise StickslipError(f"output {str(out_csv)!r} should end in .csv (or be - for stdout)")
    out_json = out_csv.with_suffix(".json")
    check_outputs(out_csv, [out_json], force=args.force)
    model = load_model_arg(args.model)
    method = _invert_method(args, model)
    traj = _trajectory(args, model, method)
    limits = limits_from(args, clip=args.clip)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            ff = feedforward(model, traj, method, limits=limits)
        except InputLimitError as exc:
            raise StickslipError(f"{exc}, or clip the input to the limits (--clip)") from None
        except MoveRestError as exc:
            raise _rest_refusal(args, model, method, limits, exc) from None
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
    files = write_outputs(
        out_csv,
        buf.getvalue(),
        {out_json: json.dumps(sidecar, indent=2) + "\n"},
        force=args.force,
    )
    r = sidecar["results"]
    info(
        f"wrote {written(files)} ({traj.n_samples} samples); max |input| "
        f"{r['max_abs_input']:.4g} {model.input_unit}, max tracking error ("
        f"{'true actuator, periodic' if args.hysteresis_inverse else 'simulated from rest'}) "
        f"{r['max_tracking_error']:.3g} {model.output_unit}"
    )
    return 0


__all__ = [
    "add_method_options",
    "add_parser",
    "add_waveform_options",
    "run",
    "smoothing_from",
    "waveform_from",
]
