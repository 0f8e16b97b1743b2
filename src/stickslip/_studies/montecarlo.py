"""Monte Carlo robustness study: tracking error and device speed over perturbed actuators.

The drive is computed from the nominal model; each sample drives an actuator whose resonances
(all poles and zeros) are moved by a random relative frequency shift, whose damping ratios and
DC gain are scaled at random (normal distributions with the given relative standard deviations,
seeded). The points run through the sweep engine (local processes, a Dask cluster, serial;
journaled and resumable).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .._errors import StickslipError
from .._feedforward.core import METHODS, InputLimits
from .._model.model import ActuatorModel
from .._motor.motor import Device, Drive
from .._motor.tasks import motor_context, motor_task
from .._summary import summary_repr
from .._sweep.engine import SweepResult, run_tasks


@dataclass(frozen=True)
class MonteCarloResult:
    """The sweep result and, per (method, frequency), statistics over the population."""

    sweep: SweepResult
    summary: tuple[dict[str, Any], ...]

    def __repr__(self) -> str:
        return summary_repr(self)


def monte_carlo(
    device: Device,
    model: ActuatorModel,
    drive: Drive,
    *,
    samples: int,
    frequencies_hz: Sequence[float] = (200.0,),
    methods: Sequence[str] = ("dc-gain", "inverse"),
    frequency_spread: float = 0.02,
    damping_spread: float = 0.2,
    gain_spread: float = 0.05,
    seed: int = 0,
    limits: InputLimits | None = None,
    executor: Literal["serial", "processes", "dask"] = "processes",
    scheduler: Any = None,
    workers: int | None = None,
    out_dir: str | os.PathLike[str] | None = None,
    resume: bool = False,
    progress: bool = True,
) -> MonteCarloResult:
    """Run the population (the same actuators for every method and frequency)."""
    if samples < 1:
        raise StickslipError(f"samples must be at least 1, got {samples}")
    for name, v in (
        ("frequency_spread", frequency_spread),
        ("damping_spread", damping_spread),
        ("gain_spread", gain_spread),
    ):
        if not (np.isfinite(v) and 0 <= v < 0.5):
            raise StickslipError(f"{name} must be a relative spread in [0, 0.5), got {v!r}")
    for m in methods:
        if m not in METHODS:
            raise StickslipError(f"unknown method {m!r}; use one of {', '.join(METHODS)}")
    rng = np.random.default_rng(seed)
    draws = np.column_stack(
        [
            1 + frequency_spread * rng.standard_normal(samples),
            np.exp(damping_spread * rng.standard_normal(samples)),
            1 + gain_spread * rng.standard_normal(samples),
        ]
    )
    draws = np.clip(draws, 0.5, 2.0)
    ctx = motor_context(device, model, drive, limits=limits)
    tasks = [
        {
            "method": m,
            "frequency_hz": float(f),
            "sample": i,
            "frequency_scale": float(d[0]),
            "damping_scale": float(d[1]),
            "gain_scale": float(d[2]),
            "context": ctx,
        }
        for m in methods
        for f in frequencies_hz
        for i, d in enumerate(draws)
    ]
    res = run_tasks(
        motor_task,
        tasks,
        executor=executor,
        scheduler=scheduler,
        workers=workers,
        out_dir=out_dir,
        resume=resume,
        progress=progress,
    )
    summary = []
    for m in methods:
        for f in frequencies_hz:
            rs = [
                r
                for t, r in zip(res.tasks, res.results, strict=True)
                if t["method"] == m and t["frequency_hz"] == float(f) and r["feasible"]
            ]
            err = np.array([r["max_tracking_error"] for r in rs])
            spd = np.array([r["raw_speed"] for r in rs])
            summary.append(
                {
                    "method": m,
                    "frequency_hz": float(f),
                    "feasible": len(rs),
                    "samples": samples,
                    "max_error_median": float(np.median(err)) if rs else None,
                    "max_error_p95": float(np.percentile(err, 95)) if rs else None,
                    "speed_mean": float(np.mean(spd)) if rs else None,
                    "speed_p05": float(np.percentile(spd, 5)) if rs else None,
                    "speed_min": float(np.min(spd)) if rs else None,
                }
            )
    return MonteCarloResult(res, tuple(summary))
