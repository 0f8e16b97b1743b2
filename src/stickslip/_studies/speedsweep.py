"""Speed against driving frequency (the paper's Fig. 8), and sweeps over design grids.

:func:`speed_sweep` runs the motor at every point of a grid (frequency x method x optional axes
such as amplitude, friction coefficients or actuator perturbations) through the sweep engine
(:mod:`stickslip._sweep.engine`: local processes, a Dask cluster, or serially; journaled so an
interrupted sweep resumes). :func:`fig8_findings` checks a speed curve against the findings of
the paper's Sec. III-C.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from .._errors import StickslipError
from .._feedforward.core import METHODS, InputLimits
from .._model.model import ActuatorModel
from .._motor.motor import Device, Drive
from .._motor.tasks import MOTOR_AXES, motor_context, motor_task
from .._summary import summary_repr
from .._sweep.engine import SweepResult, grid, run_tasks

PAPER_FREQUENCIES_HZ = tuple(float(f) for f in range(30, 210, 10))
PAPER_THRESHOLD = 0.035  # rad/s: the paper reported slower speeds as zero


def parse_range(text: str, what: str = "frequencies") -> list[float]:
    """``START:STOP:STEP`` (inclusive) or a comma-separated list of numbers."""
    try:
        if ":" in text:
            start, stop, step = (float(x) for x in text.split(":"))
            if step <= 0 or stop < start:
                raise ValueError
            n = int(np.floor((stop - start) / step + 1e-9)) + 1
            values = [round(start + i * step, 12) for i in range(n)]
        else:
            values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise StickslipError(
            f"{what} must be START:STOP:STEP (e.g. 30:200:10) or a list like 50,100,200; "
            f"got {text!r}"
        ) from None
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
    executor: Literal["serial", "processes", "dask"] = "processes",
    scheduler: Any = None,
    workers: int | None = None,
    out_dir: str | os.PathLike[str] | None = None,
    resume: bool = False,
    progress: bool = True,
) -> SweepResult:
    """Mean speed at every point of frequency x method x ``axes`` (see :data:`MOTOR_AXES`)."""
    check_frequencies(frequencies_hz, drive)
    for m in methods:
        if m not in METHODS:
            raise StickslipError(f"unknown method {m!r}; use one of {', '.join(METHODS)}")
    extra = dict(axes or {})
    for k in extra:
        if k not in MOTOR_AXES:
            raise StickslipError(f"unknown sweep axis {k!r}; use any of {', '.join(MOTOR_AXES)}")
    ctx = motor_context(device, model, drive, threshold=threshold, limits=limits)
    tasks = [
        {**t, "context": ctx}
        for t in grid(
            method=list(methods), **extra, frequency_hz=[float(f) for f in frequencies_hz]
        )
    ]
    return run_tasks(
        motor_task,
        tasks,
        executor=executor,
        scheduler=scheduler,
        workers=workers,
        out_dir=out_dir,
        resume=resume,
        progress=progress,
    )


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
    fig.tight_layout()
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

    def agree(a: float, b: float) -> bool:
        scale = max(abs(a), abs(b))
        return scale == 0.0 or abs(a - b) <= 0.25 * scale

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
