"""Speed against driving frequency (the paper's Fig. 8), and sweeps over design grids.

:func:`speed_sweep` runs the motor at every point of a grid (frequency x method x optional axes
such as amplitude, friction coefficients or actuator perturbations) through the sweep engine
(:mod:`stickslip._sweep.engine`: local processes, a Dask cluster, or serially; journaled so an
interrupted sweep resumes). :func:`fig8_findings` checks a speed curve against the findings of
the paper's Sec. III-C.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from .._budget import TASK_BYTES, check_size
from .._errors import StickslipError
from .._feedforward.core import METHODS, InputLimits
from .._figure import fixed_layout
from .._model.model import ActuatorModel
from .._motor.motor import Device, Drive
from .._motor.parameters import MOTOR_AXES, disagreement
from .._motor.tasks import check_motor_result, motor_context, motor_group, motor_task
from .._summary import summary_repr
from .._sweep.engine import EngineSettings, SweepResult, engine_settings, grid, run_tasks
from .calibrate import AGREEMENT_TOLERANCE

__all__ = [
    "PAPER_FREQUENCIES_HZ",
    "PAPER_THRESHOLD",
    "SpeedCurve",
    "SweepPlan",
    "check_frequencies",
    "context_arguments",
    "curve_of",
    "fig8_findings",
    "parse_range",
    "plan_speed_sweep",
    "plot_speed",
    "run_plan",
    "speed_rows",
    "speed_sweep",
    "sweep_arguments",
]

PAPER_FREQUENCIES_HZ = tuple(float(f) for f in range(30, 210, 10))
PAPER_THRESHOLD = 0.035  # rad/s: the paper reported slower speeds as zero


def parse_range(text: str, what: str = "frequencies") -> list[float]:
    """``START:STOP:STEP`` (inclusive) or a comma-separated list of numbers."""
    try:
        if ":" in text:
            start, stop, step = (float(x) for x in text.split(":"))
            if not (np.isfinite([start, stop, step]).all() and step > 0 and stop >= start):
                raise ValueError
            span = (stop - start) / step
            count = math.floor(span + 1e-9) + 1 if math.isfinite(span) else math.inf
        else:
            count = None
            values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise StickslipError(
            f"{what} must be START:STOP:STEP (e.g. 30:200:10) or a list like 50,100,200; "
            f"got {text!r}"
        ) from None
    if count is not None:
        check_size(
            count,
            TASK_BYTES,
            what=f"{what} {text} is",
            unit="values",
            fix="choose a larger STEP or a shorter range",
        )
        values = [round(start + i * step, 12) for i in range(int(count))]
    if not values or not all(np.isfinite(values)):
        raise StickslipError(f"{what} must be finite numbers, got {text!r}")
    return values


def check_frequencies(frequencies_hz: Sequence[float], drive: Drive) -> None:
    """Refuse frequencies the sample rate cannot resolve (fewer than 20 samples a period)."""
    for f in frequencies_hz:
        if f <= 0:
            raise StickslipError(f"driving frequency {f:g} Hz is not positive")
        if drive.sample_rate_hz < 20 * f:
            raise StickslipError(
                f"{f:g} Hz needs a sample rate of at least {20 * f:g} Hz (20 samples a period); "
                f"the drive samples at {drive.sample_rate_hz:g} Hz"
            )


@dataclass(frozen=True)
class SpeedCurve:
    """Mean speed per (frequency, method) for the default axes (other axes at their base)."""

    frequency_hz: tuple[float, ...]
    speed: dict[str, tuple[float | None, ...]]  # method -> speeds (None where infeasible)
    unit: str

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"frequency_hz": list(self.frequency_hz)}
        for m, v in self.speed.items():
            out[m.replace("-", "_")] = list(v)
        return out

    def __repr__(self) -> str:
        return summary_repr(self)


@dataclass(frozen=True)
class SweepPlan:
    """A checked study, not yet run: its tasks and the request they answer (what an output
    folder records, so that a resume asks the same)."""

    tasks: tuple[dict[str, Any], ...]
    request: dict[str, Any]


def _check_methods(methods: Sequence[str]) -> None:
    if not methods:
        raise StickslipError(f"give at least one method; use any of {', '.join(METHODS)}")
    for m in methods:
        if m not in METHODS:
            raise StickslipError(f"unknown method {m!r}; use one of {', '.join(METHODS)}")


def plan_speed_sweep(
    device: Device,
    model: ActuatorModel,
    drive: Drive,
    *,
    frequencies_hz: Sequence[float] = PAPER_FREQUENCIES_HZ,
    methods: Sequence[str] = ("dc-gain", "inverse"),
    axes: Mapping[str, Sequence[float]] | None = None,
    threshold: float | None = None,
    limits: InputLimits | None = None,
) -> SweepPlan:
    """The tasks of :func:`speed_sweep`, every argument checked (nothing is run or written).

    Parameters
    ----------
    device, model, drive, frequencies_hz, methods, axes, threshold, limits
        As for :func:`speed_sweep`.

    Returns
    -------
    SweepPlan
        The tasks (method x axes x frequency, the frequency fastest) and the request.
    """
    check_frequencies(frequencies_hz, drive)
    _check_methods(methods)
    extra = {k: list(vals) for k, vals in (axes or {}).items()}
    for k in extra:
        if k not in MOTOR_AXES:
            raise StickslipError(f"unknown sweep axis {k!r}; use any of {', '.join(MOTOR_AXES)}")
    freqs = [float(f) for f in frequencies_hz]
    ctx = motor_context(device, model, drive, threshold=threshold, limits=limits)
    tasks = tuple(
        {**t, "context": ctx} for t in grid(method=list(methods), **extra, frequency_hz=freqs)
    )
    request = {
        "study": "sweep",
        "frequencies_hz": freqs,
        "methods": list(methods),
        "axes": extra,
        **{k: v for k, v in ctx.items()},
    }
    return SweepPlan(tasks, request)


def run_plan(
    plan: SweepPlan,
    *,
    engine: EngineSettings | None = None,
    out_dir: str | os.PathLike[str] | None = None,
    resume: bool = False,
) -> SweepResult:
    """Run the motor tasks of a plan through the sweep engine (the request is recorded in
    ``out_dir``; points that share a tip motion run together).

    Parameters
    ----------
    plan
        From :func:`plan_speed_sweep` (or the Monte Carlo study's plan).
    engine
        How to run (:class:`~stickslip._sweep.engine.EngineSettings`).
    out_dir, resume
        The journal folder and whether to carry on from it.

    Returns
    -------
    SweepResult
    """
    return run_tasks(
        motor_task,
        plan.tasks,
        engine=engine,
        out_dir=out_dir,
        resume=resume,
        request=plan.request,
        group_by=motor_group,
        check_result=check_motor_result,
    )


def speed_sweep(
    device: Device,
    model: ActuatorModel,
    drive: Drive,
    *,
    frequencies_hz: Sequence[float] = PAPER_FREQUENCIES_HZ,
    methods: Sequence[str] = ("dc-gain", "inverse"),
    axes: Mapping[str, Sequence[float]] | None = None,
    threshold: float | None = None,
    limits: InputLimits | None = None,
    engine: EngineSettings | None = None,
    out_dir: str | os.PathLike[str] | None = None,
    resume: bool = False,
    executor: Literal["serial", "processes", "dask"] | None = None,
    scheduler: Any = None,
    workers: int | None = None,
    progress: bool | None = None,
) -> SweepResult:
    """Mean speed at every point of frequency x method x ``axes``.

    Parameters
    ----------
    device, model, drive
        The motor: the device, the model the feedforward inverts, the driving waveform.
    frequencies_hz
        Driving frequencies (Hz).
    methods
        Feedforward methods (``"dc-gain"``, ``"inverse"``, ...).
    axes
        Further axes: any of :data:`~stickslip._motor.parameters.MOTOR_AXES` (drive, friction,
        body and actuator-perturbation parameters) -> its values.
    threshold
        Report |speed| below it as 0 (the paper's practice: 0.035 rad/s).
    limits
        Amplifier limits; a point whose input leaves them is infeasible (speed None).
    engine
        How to run (:class:`~stickslip._sweep.engine.EngineSettings`; default: local processes).
    out_dir, resume
        Journal folder (the request is recorded there; see
        :func:`~stickslip._sweep.engine.run_tasks`) and whether to carry on from it.
    executor, scheduler, workers, progress
        Shortcuts for the fields of ``engine`` (give one or the other).

    Returns
    -------
    SweepResult
        Per task (in grid order) the motor task's result: ``speed``, ``raw_speed``,
        ``feasible``, ``unit``, the cycle metrics.
    """
    settings = engine_settings(
        engine, executor=executor, scheduler=scheduler, workers=workers, progress=progress
    )
    plan = plan_speed_sweep(
        device,
        model,
        drive,
        frequencies_hz=frequencies_hz,
        methods=methods,
        axes=axes,
        threshold=threshold,
        limits=limits,
    )
    return run_plan(plan, engine=settings, out_dir=out_dir, resume=resume)


def sweep_arguments(request: Mapping[str, Any], *, source: str) -> dict[str, Any]:
    """The arguments of :func:`plan_speed_sweep` (and the device, model and drive) that a
    recorded request was made with; ``source`` names the record in error messages.

    Parameters
    ----------
    request
        A sweep's request (from :func:`~stickslip._sweep.engine.read_request`).
    source
        Where it came from (a file name), for messages.

    Returns
    -------
    dict
        ``device``, ``model``, ``drive``, ``frequencies_hz``, ``methods``, ``axes``,
        ``threshold``, ``limits``.
    """
    args = context_arguments(request, source=source, study="sweep")
    try:
        args.update(
            frequencies_hz=[float(f) for f in request["frequencies_hz"]],
            methods=[str(m) for m in request["methods"]],
            axes={str(k): [float(v) for v in vals] for k, vals in request["axes"].items()},
        )
    except (KeyError, TypeError, ValueError, AttributeError):
        raise StickslipError(
            f"{source} is not a complete sweep request; resume with the options the sweep was "
            "started with (all of them), or choose another folder"
        ) from None
    return args


def context_arguments(request: Mapping[str, Any], *, source: str, study: str) -> dict[str, Any]:
    """The device, model, drive, threshold and limits of a recorded request (a sweep's or a
    Monte Carlo study's): the inverse of :func:`~stickslip._motor.tasks.motor_context`."""
    import math
    import tomllib

    from .._model.modelfile import model_from_dict
    from .._motor.devicefile import device_from_dict, drive_from_dict

    fix = "resume with the options it was started with (all of them), or choose another folder"
    if request.get("study") != study:
        raise StickslipError(
            f"{source} records a {request.get('study')!r} study, not a {study}; use the "
            f"command that started it, or choose another folder"
        )
    try:
        device = device_from_dict(dict(request["device"]), source=source)
        drive = drive_from_dict({"drive": dict(request["drive"])}, source=source)
        model = model_from_dict(tomllib.loads(request["model"]))
        lim = request["limits"]
        limits = None
        if lim is not None:
            low = -math.inf if lim["low"] is None else float(lim["low"])
            high = math.inf if lim["high"] is None else float(lim["high"])
            slew = None if lim["slew_per_s"] is None else float(lim["slew_per_s"])
            limits = InputLimits(low, high, slew)
        threshold = request["threshold"]
        threshold = None if threshold is None else float(threshold)
    except StickslipError as exc:
        raise StickslipError(f"{source}: {exc}; {fix}") from None
    except (KeyError, TypeError, ValueError, AttributeError, tomllib.TOMLDecodeError):
        raise StickslipError(f"{source} is not a complete request; {fix}") from None
    if drive is None:
        raise StickslipError(f"{source} records no drive; {fix}")
    return {
        "device": device,
        "model": model,
        "drive": drive,
        "threshold": threshold,
        "limits": limits,
    }


def curve_of(result: SweepResult, unit: str) -> SpeedCurve:
    """The speed curve of a sweep without extra axes (or at the first value of each)."""
    freqs = sorted({float(t["frequency_hz"]) for t in result.tasks})
    methods = list(dict.fromkeys(t["method"] for t in result.tasks))
    first = {k: result.tasks[0][k] for k in MOTOR_AXES if k in result.tasks[0]}
    table: dict[str, dict[float, Any]] = {m: {} for m in methods}
    for t, r in zip(result.tasks, result.results, strict=True):
        if all(t[k] == v for k, v in first.items()):
            table[t["method"]][float(t["frequency_hz"])] = r["speed"]
    return SpeedCurve(
        tuple(freqs), {m: tuple(table[m].get(f) for f in freqs) for m in methods}, unit
    )


def speed_rows(result: SweepResult) -> list[dict[str, Any]]:
    """Rows for speed.csv: frequency_hz, method, speed, then any extra axes."""
    rows = []
    for t, r in zip(result.tasks, result.results, strict=True):
        row: dict[str, Any] = {
            "frequency_hz": float(t["frequency_hz"]),
            "method": t["method"],
            "speed": "" if r["speed"] is None else float(r["speed"]),
        }
        for k in MOTOR_AXES:
            if k in t:
                row[k] = float(t[k])
        rows.append(row)
    return rows


def plot_speed(
    curve: SpeedCurve, path: str | os.PathLike[str], *, title: str = "", paper: bool = False
) -> None:
    """A Fig. 8-style plot: speed against driving frequency per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    styles = {
        "dc-gain": ("d--", "DC-gain"),
        "inverse": ("o-", "inversion"),
        "periodic": ("s-.", "periodic inverse"),
    }
    for m, v in curve.speed.items():
        style, label = styles.get(m, ("x-", m))
        y = np.array([np.nan if x is None else x for x in v], dtype=float)
        ax.plot(curve.frequency_hz, y, style, label=label)
    if paper:
        ax.plot([80], [0.18], "kd", mfc="none", ms=10, label="paper: DC-gain max 0.18 @ 80 Hz")
        ax.plot([180], [0.42], "ko", mfc="none", ms=10, label="paper: inversion max 0.42 @ 180 Hz")
    ax.axhline(0, color="0.6", lw=0.8)
    ax.set_xlabel("driving frequency (Hz)")
    ax.set_ylabel(f"mean speed ({curve.unit})")
    ax.set_title(title or "Speed against driving frequency (Fig. 8 style)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fixed_layout(fig)
    fig.savefig(Path(path), dpi=110)
    plt.close(fig)


def fig8_findings(curve: SpeedCurve, threshold: float | None = PAPER_THRESHOLD) -> dict[str, Any]:
    """The findings of Sec. III-C / Fig. 8, evaluated on a speed curve (values and pass/fail).

    Speeds below ``threshold`` count as zero (the paper's measurement practice).
    """
    f = list(curve.frequency_hz)

    def at(method: str, hz: float) -> float:
        v = curve.speed[method][f.index(hz)]
        v = float("nan") if v is None else float(v)
        return 0.0 if threshold is not None and abs(v) < threshold else v

    inv = np.array([at("inverse", x) for x in f])
    dc = np.array([at("dc-gain", x) for x in f])
    need = [30.0, 60.0, 130.0, 160.0, 200.0, 180.0]
    if not all(x in f for x in need):
        raise StickslipError("the Fig. 8 findings need the 30:200:10 Hz grid")
    rng = [x for x in f if 30 <= x <= 200]
    inv_r = np.array([at("inverse", x) for x in rng])
    drops = -np.diff(inv_r)
    low = {x: (at("dc-gain", x), at("inverse", x)) for x in (30.0, 40.0, 50.0, 60.0) if x in f}

    def agree(a: float, b: float) -> bool:  # within 25 % (or the threshold) of each other
        return disagreement(a, b, AGREEMENT_TOLERANCE, threshold or 0.0) == 0.0

    high = [x for x in (160.0, 170.0, 180.0, 190.0, 200.0) if x in f]
    negatives = [x for x in high if at("dc-gain", x) < 0]
    peak_i = int(np.nanargmax(dc))
    res = {
        "inverse_rises": {"max_drop": float(np.max(drops)), "pass": bool(np.max(drops) <= 0.02)},
        "inverse_at_180hz": {
            "value": at("inverse", 180.0),
            "target": "0.42 +- 0.08",
            "pass": bool(abs(at("inverse", 180.0) - 0.42) <= 0.08),
        },
        "dc_below_half_of_inverse_max": {
            "dc_max": float(np.nanmax(dc)),
            "inverse_max": float(np.nanmax(inv)),
            "pass": bool(np.nanmax(dc) < 0.5 * np.nanmax(inv)),
        },
        "dc_negative_at_130hz": {
            "value": at("dc-gain", 130.0),
            "pass": bool(at("dc-gain", 130.0) < 0),
        },
        "dc_negative_at_3_of_160_200hz": {"negative_at": negatives, "pass": len(negatives) >= 3},
        "agree_30_60hz_within_25pct": {
            "pairs": {f"{k:g}": list(v) for k, v in low.items()},
            "pass": all(agree(a, b) for a, b in low.values()),
        },
        "stretch_dc_peak_70_100hz_near_0.18": {
            "peak_hz": f[peak_i],
            "peak": float(dc[peak_i]),
            "pass": bool(70 <= f[peak_i] <= 100 and abs(dc[peak_i] - 0.18) <= 0.04),
        },
        "stretch_dc_near_zero_110_120hz": {
            "values": [at("dc-gain", x) for x in (110.0, 120.0) if x in f],
            "pass": all(abs(at("dc-gain", x)) <= 0.035 for x in (110.0, 120.0) if x in f),
        },
    }
    return res
