"""Monte Carlo robustness study: tracking error and device speed over perturbed actuators.

The drive is computed from the nominal model; each sample drives an actuator whose resonances
(all poles and zeros) are moved by a random relative frequency shift, whose damping ratios and
DC gain are scaled at random (normal distributions with the given relative standard deviations,
seeded). The points run through the sweep engine (local processes, a Dask cluster, serial;
journaled and resumable).
"""

from __future__ import annotations

import numbers
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .._budget import TASK_BYTES, check_size
from .._errors import StickslipError
from .._feedforward.limits import InputLimits
from .._model.model import ActuatorModel
from .._motor.motor import Device, Drive
from .._motor.tasks import motor_context
from .._summary import summary_repr
from .._sweep.engine import EngineSettings, SweepResult, engine_settings
from .speedsweep import SweepPlan, _check_methods, check_frequencies, context_arguments, run_plan

__all__ = [
    "MonteCarloResult",
    "monte_carlo",
    "monte_carlo_arguments",
    "plan_monte_carlo",
    "summarize",
]


@dataclass(frozen=True)
class MonteCarloResult:
    """The sweep result and, per (method, frequency), statistics over the population."""

    sweep: SweepResult
    summary: tuple[dict[str, Any], ...]

    def __repr__(self) -> str:
        return summary_repr(self)


def plan_monte_carlo(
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
) -> SweepPlan:
    """The tasks of :func:`monte_carlo`, every argument checked (nothing is run or written).

    Parameters
    ----------
    device, model, drive, samples, frequencies_hz, methods, frequency_spread, damping_spread,
    gain_spread, seed, limits
        As for :func:`monte_carlo`.

    Returns
    -------
    SweepPlan
        The tasks (method x frequency x sample) and the request.
    """
    if isinstance(samples, bool) or not isinstance(samples, numbers.Integral) or samples < 1:
        raise StickslipError(f"samples must be a whole number of at least 1, got {samples!r}")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise StickslipError(f"seed must be a whole number >= 0, got {seed!r}")
    for name, v in (
        ("frequency_spread", frequency_spread),
        ("damping_spread", damping_spread),
        ("gain_spread", gain_spread),
    ):
        if not (np.isfinite(v) and 0 <= v < 0.5):
            raise StickslipError(f"{name} must be a relative spread in [0, 0.5), got {v!r}")
    _check_methods(methods)
    check_frequencies(frequencies_hz, drive)
    if len({float(f) for f in frequencies_hz}) != len(frequencies_hz):
        raise StickslipError(f"frequencies repeat in {list(frequencies_hz)}; give each once")
    check_size(
        float(samples) * len(frequencies_hz) * len(methods),
        TASK_BYTES,
        what="this study needs",
        unit="tasks",
        fix="lower --samples, or give fewer frequencies or methods",
    )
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
    tasks = tuple(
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
    )
    request = {
        "study": "montecarlo",
        "samples": int(samples),
        "frequencies_hz": [float(f) for f in frequencies_hz],
        "methods": list(methods),
        "frequency_spread": float(frequency_spread),
        "damping_spread": float(damping_spread),
        "gain_spread": float(gain_spread),
        "seed": int(seed),
        **ctx,
    }
    return SweepPlan(tasks, request)


def monte_carlo_arguments(request: Mapping[str, Any], *, source: str) -> dict[str, Any]:
    """The arguments of :func:`plan_monte_carlo` a recorded request was made with.

    Parameters
    ----------
    request
        A Monte Carlo study's request (from :func:`~stickslip._sweep.engine.read_request`).
    source
        Where it came from (a file name), for messages.

    Returns
    -------
    dict
        ``device``, ``model``, ``drive``, ``limits``, ``samples``, ``frequencies_hz``,
        ``methods``, the three spreads and ``seed``.
    """
    args = context_arguments(request, source=source, study="montecarlo")
    del args["threshold"]
    try:
        args.update(
            samples=int(request["samples"]),
            frequencies_hz=[float(f) for f in request["frequencies_hz"]],
            methods=[str(m) for m in request["methods"]],
            frequency_spread=float(request["frequency_spread"]),
            damping_spread=float(request["damping_spread"]),
            gain_spread=float(request["gain_spread"]),
            seed=int(request["seed"]),
        )
    except (KeyError, TypeError, ValueError):
        raise StickslipError(
            f"{source} is not a complete Monte Carlo request; resume with the options the study "
            "was started with (all of them), or choose another folder"
        ) from None
    return args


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
    engine: EngineSettings | None = None,
    out_dir: str | os.PathLike[str] | None = None,
    resume: bool = False,
    executor: Literal["serial", "processes", "dask"] | None = None,
    scheduler: Any = None,
    workers: int | None = None,
    progress: bool | None = None,
) -> MonteCarloResult:
    """Run the population (the same actuators for every method and frequency).

    Parameters
    ----------
    device, model, drive
        The motor; the drive is computed from the nominal ``model``.
    samples
        Population size.
    frequencies_hz, methods
        Driving frequencies (Hz) and feedforward methods.
    frequency_spread, damping_spread, gain_spread
        Relative standard deviations of the resonance shift, the (log-normal) damping scale and
        the gain, each in [0, 0.5).
    seed
        Seed of the population.
    limits
        Amplifier limits; a sample whose input leaves them is infeasible.
    engine
        How to run (:class:`~stickslip._sweep.engine.EngineSettings`; default: local processes).
    out_dir, resume
        Journal folder (the request is recorded there) and whether to carry on from it.
    executor, scheduler, workers, progress
        Shortcuts for the fields of ``engine`` (give one or the other).

    Returns
    -------
    MonteCarloResult
    """
    settings = engine_settings(
        engine, executor=executor, scheduler=scheduler, workers=workers, progress=progress
    )
    plan = plan_monte_carlo(
        device,
        model,
        drive,
        samples=samples,
        frequencies_hz=frequencies_hz,
        methods=methods,
        frequency_spread=frequency_spread,
        damping_spread=damping_spread,
        gain_spread=gain_spread,
        seed=seed,
        limits=limits,
    )
    res = run_plan(plan, engine=settings, out_dir=out_dir, resume=resume)
    return summarize(res, plan)


def summarize(res: SweepResult, plan: SweepPlan) -> MonteCarloResult:
    """Per (method, frequency): statistics of the tracking error and the speed over the
    population's feasible samples.

    Parameters
    ----------
    res
        The run of ``plan``.
    plan
        From :func:`plan_monte_carlo`.

    Returns
    -------
    MonteCarloResult
    """
    req = plan.request
    samples = req["samples"]
    summary = []
    for m in req["methods"]:
        for f in req["frequencies_hz"]:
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
