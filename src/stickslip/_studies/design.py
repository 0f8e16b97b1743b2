"""Drive design (``stickslip design``): the driving settings that make the motor fastest.

For each feedforward method, the mean speed is evaluated over a grid of driving frequencies (and,
if asked, amplitudes and smoothing cutoffs) through the sweep engine; settings whose input leaves
the amplifier range (or slew-rate limit) are infeasible. The best feasible setting per method is
reported, with the speed gained by inversion over the DC-gain drive.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

from .._errors import StickslipError
from .._feedforward.limits import InputLimits
from .._model.model import ActuatorModel
from .._motor.motor import Device, Drive
from .._studies.speedsweep import speed_sweep
from .._summary import summary_repr
from .._sweep.engine import EngineSettings, engine_settings

__all__ = ["DesignResult", "design"]


@dataclass(frozen=True)
class DesignResult:
    """All evaluated settings (``rows``) and the best feasible one per method."""

    rows: tuple[dict[str, Any], ...]
    best: dict[str, dict[str, Any]]
    gain_over_dc: float | None
    unit: str

    def summary(self) -> dict[str, Any]:
        return {
            "best": self.best,
            "inverse_over_dc_gain": self.gain_over_dc,
            "unit": self.unit,
            "evaluated": len(self.rows),
            "infeasible": sum(1 for r in self.rows if not r["feasible"]),
        }

    def __repr__(self) -> str:
        return summary_repr(self)


def design(
    device: Device,
    model: ActuatorModel,
    drive: Drive,
    *,
    frequencies_hz: Sequence[float],
    methods: Sequence[str] = ("dc-gain", "inverse"),
    amplitudes: Sequence[float] | None = None,
    cutoffs_hz: Sequence[float] | None = None,
    limits: InputLimits | None = None,
    engine: EngineSettings | None = None,
    executor: Literal["serial", "processes", "dask"] | None = None,
    scheduler: Any = None,
    workers: int | None = None,
    progress: bool | None = None,
) -> DesignResult:
    """Search frequency (x amplitude x cutoff) for the fastest feasible drive per method.

    Parameters
    ----------
    device, model, drive
        The motor and its base drive.
    frequencies_hz
        Driving frequencies to search (Hz).
    methods
        Feedforward methods.
    amplitudes, cutoffs_hz
        Also search these amplitudes (um) and smoothing cutoffs (Hz).
    limits
        Amplifier limits: a setting whose input leaves them is infeasible.
    engine
        How to run (:class:`~stickslip._sweep.engine.EngineSettings`; default: local processes).
    executor, scheduler, workers, progress
        Shortcuts for the fields of ``engine`` (give one or the other).

    Returns
    -------
    DesignResult
    """
    settings = engine_settings(
        engine, executor=executor, scheduler=scheduler, workers=workers, progress=progress
    )
    if not frequencies_hz:
        raise StickslipError("give at least one driving frequency")
    axes: dict[str, list[float]] = {}
    if amplitudes:
        axes["amplitude"] = [float(a) for a in amplitudes]
    if cutoffs_hz:
        axes["cutoff_hz"] = [float(c) for c in cutoffs_hz]
    res = speed_sweep(
        device,
        model,
        drive,
        frequencies_hz=frequencies_hz,
        methods=methods,
        axes=axes,
        limits=limits,
        engine=settings,
    )
    rows = []
    for t, r in zip(res.tasks, res.results, strict=True):
        rows.append(
            {
                "frequency_hz": float(t["frequency_hz"]),
                "method": t["method"],
                "amplitude": float(t.get("amplitude", drive.amplitude)),
                "cutoff_hz": float(t.get("cutoff_hz", drive.smoothing.cutoff_hz)),
                "feasible": bool(r["feasible"]),
                "speed": r["speed"],
                "peak_input": r.get("peak_input"),
                "reason": r.get("reason", ""),
            }
        )
    best: dict[str, dict[str, Any]] = {}
    for m in methods:
        ok = [r for r in rows if r["method"] == m and r["feasible"]]
        if ok:
            best[m] = max(ok, key=lambda r: r["speed"])
    gain = None
    if "inverse" in best and "dc-gain" in best and best["dc-gain"]["speed"] > 0:
        gain = best["inverse"]["speed"] / best["dc-gain"]["speed"]
    return DesignResult(tuple(rows), best, gain, device.speed_unit)
