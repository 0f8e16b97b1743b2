"""Motor sweep tasks: one point of a motor grid, as a task function for the sweep engine.

:func:`motor_task` runs the motor at one point (frequency, method and any of :data:`MOTOR_AXES`,
the parameters of :mod:`stickslip._motor.parameters`) with the fixed part of the sweep in a JSON
``context`` (:func:`motor_context`), so the engine (:mod:`stickslip._sweep.engine`) can journal,
resume and distribute it without knowing motors. :func:`motor_group` tells the engine which
points share a tip motion (the task keeps the last few per process), :func:`check_motor_result`
what a valid result is. :func:`speed_task` is a ready-made shortcut on the paper-like disk and
the paper's model.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

from .._errors import StickslipError
from .._sweep.engine import ID_KEY as _ID_KEY
from .parameters import MOTOR_AXES, TIP_GROUPS, axes_in

__all__ = [
    "MOTOR_AXES",
    "SIMULATOR_VERSION",
    "check_motor_result",
    "motor_context",
    "motor_group",
    "motor_task",
    "speed_task",
]

#: Axes that set a number of the device or the drive (the actuator group perturbs the model).
_SETTABLE_AXES = axes_in("drive", "friction", "body", "vertical")
_ACTUATOR_AXES = axes_in("actuator")
_TIP_AXES = axes_in(*sorted(TIP_GROUPS))
_TASK_KEYS = frozenset({"frequency_hz", "method", "context", "sample", _ID_KEY, *MOTOR_AXES})

_SPEED_KEYS = frozenset(
    {"frequency_hz", "method", "friction", "cycles", "steady_cycles", "amplitude", _ID_KEY}
)


def speed_task(task: Mapping[str, Any]) -> dict[str, Any]:
    """Motor speed of the paper-like rotary disk driven by the paper's model at one point
    (a shortcut to :func:`motor_task` with that device and model as the context).

    Task keys: ``frequency_hz`` (Hz), ``method`` (``"inverse"``, ``"periodic"``, ``"dc-gain"``),
    and optionally ``friction`` (a key of ``FRICTION_LAWS``: ``"coulomb"``, default, or
    ``"lugre"``), ``cycles``, ``steady_cycles`` and ``amplitude`` (um) of the
    :class:`~stickslip._motor.motor.Drive`.
    Returns the :class:`~stickslip._motor.motor.SpeedPoint` numbers: ``speed`` (rad/s), ``unit``,
    ``step_per_cycle``, ``back_slip_per_cycle``, ``stick_fraction``, ``peak_input``,
    ``max_tracking_error``.
    """
    from .._device.bodies import RotaryDisk
    from .._device.friction import Coulomb, friction_law
    from .._model.paper import paper_model
    from .._motor.motor import Device, Drive

    unknown = sorted(set(task) - _SPEED_KEYS)
    if unknown:
        raise StickslipError(f"speed_task does not know {unknown}; use {sorted(_SPEED_KEYS)}")
    law = friction_law(task.get("friction", Coulomb.name))
    defaults = Drive()
    drive = Drive(
        amplitude=float(task.get("amplitude", defaults.amplitude)),
        cycles=task.get("cycles", defaults.cycles),
        steady_cycles=task.get("steady_cycles", defaults.steady_cycles),
    )
    ctx = motor_context(Device(RotaryDisk.paper_like(), law()), paper_model(), drive)
    result = motor_task(
        {"frequency_hz": task["frequency_hz"], "method": task["method"], "context": ctx}
    )
    keys = (
        "speed",
        "unit",
        "step_per_cycle",
        "back_slip_per_cycle",
        "stick_fraction",
        "peak_input",
        "max_tracking_error",
    )
    return {k: result[k] for k in keys}


SIMULATOR_VERSION = 2
"""Part of every motor task: raised when a default of the simulation changes its results, so that
``--resume`` does not mix results of an older version into a sweep (2: the ``"timestep"``
scheme's default substeps went from 4 to 16)."""


def motor_context(
    device: Any, model: Any, drive: Any, *, threshold: float | None = None, limits: Any = None
) -> dict[str, Any]:
    """The fixed part of a motor sweep, as JSON (goes into every task, so a resumed sweep only
    reuses results computed for the same device, model, drive and limits)."""
    from .._model.modelfile import model_to_toml
    from .._motor.devicefile import device_to_dict, drive_to_dict

    lim = None
    if limits is not None:  # an open side (an infinite bound) as null: JSON has no infinity
        lim = {
            "low": limits.low if math.isfinite(limits.low) else None,
            "high": limits.high if math.isfinite(limits.high) else None,
            "slew_per_s": limits.slew_per_s,
        }
    return {
        "simulator": SIMULATOR_VERSION,
        "device": device_to_dict(device),
        "drive": drive_to_dict(drive),
        "model": model_to_toml(model),
        "threshold": threshold,
        "limits": lim,
    }


_TIPS_MEMO: dict[tuple[Any, ...], Any] = {}  # this process's recent motor tips, oldest first
_TIPS_MEMO_SIZE = 32  # default drive, one actuator row: 2.7 MB at 10 Hz, 1.0 at 30, 0.14 at 200


@functools.lru_cache(maxsize=8)
def _model_from_toml(text: str) -> Any:
    """The context's model, built once per process (every task of a sweep shares it; the
    model is immutable)."""
    import tomllib

    from .._model.modelfile import model_from_dict

    return model_from_dict(tomllib.loads(text))


@dataclass(frozen=True)
class _Context:
    """A sweep context, parsed: the device, drive, model, limits and the tips memo's key."""

    device: Any
    drive: Any
    model: Any
    limits: Any
    threshold: float | None
    key: tuple[str, str, str]  # the model, device and limits as JSON


# The context last parsed in this process and its parsed form. Every task of a sweep carries
# the same context; tasks of one chunk (and of a serial run) share the very same dict, so it is
# parsed once per chunk. The dict is kept (so its id is not reused) and must not be mutated.
_LAST_CONTEXT: tuple[Any, _Context] | None = None


def _parse_context(ctx: Mapping[str, Any]) -> _Context:
    global _LAST_CONTEXT
    if _LAST_CONTEXT is not None and _LAST_CONTEXT[0] is ctx:
        return _LAST_CONTEXT[1]
    from .._feedforward.limits import InputLimits
    from .._motor.devicefile import device_from_dict, drive_from_dict

    device = device_from_dict(ctx["device"])
    drive = drive_from_dict({"drive": ctx["drive"]})
    if drive is None:
        raise StickslipError("the sweep context has no drive")
    lim = ctx.get("limits")
    limits = None
    if lim is not None:
        low = -math.inf if lim["low"] is None else lim["low"]
        high = math.inf if lim["high"] is None else lim["high"]
        limits = InputLimits(low, high, lim["slew_per_s"])
    key = (ctx["model"], json.dumps(ctx["device"], sort_keys=True), json.dumps(lim))
    parsed = _Context(
        device, drive, _model_from_toml(ctx["model"]), limits, ctx.get("threshold"), key
    )
    _LAST_CONTEXT = (ctx, parsed)
    return parsed


def motor_group(task: Mapping[str, Any]) -> tuple[Any, ...]:
    """The points that share a tip motion have equal groups: the same frequency, method and
    values of the drive and actuator axes (the tip motion does not depend on the body or the
    friction). For the engine's ``group_by``."""
    return (task["frequency_hz"], task["method"], *(task.get(k) for k in _TIP_AXES))


def motor_task(task: Mapping[str, Any]) -> dict[str, Any]:
    """One point of a motor sweep: task keys ``frequency_hz``, ``method``, ``context`` (from
    :func:`motor_context`) and any of :data:`MOTOR_AXES`. The drive is computed from the
    context's model; ``frequency_scale``/``damping_scale``/``gain_scale`` perturb the actuator
    it drives (model error). An input beyond the limits gives ``feasible = False``.
    """
    from .._errors import InputLimitError
    from .._motor.motor import motor_speed, motor_tips
    from .parameters import apply_threshold, set_parameters

    unknown = sorted(set(task) - _TASK_KEYS)
    if unknown:
        raise StickslipError(f"motor_task does not know {unknown}; axes: {list(MOTOR_AXES)}")
    ctx = _parse_context(task["context"])
    values = {k: float(task[k]) for k in _SETTABLE_AXES if k in task}
    device, drive = set_parameters(ctx.device, ctx.drive, values)
    model = ctx.model
    actuator = None
    scales = {k: float(task.get(k, 1.0)) for k in _ACTUATOR_AXES}
    if any(v != 1.0 for v in scales.values()):

        def perturb(a: Any) -> Any:
            return a.perturbed(**scales)

        if device.actuators is not None:  # each actuator's own model, perturbed alike
            device = replace(device, actuators=tuple(perturb(a) for a in device.actuators))
        else:
            actuator = perturb(model)
    f, method = float(task["frequency_hz"]), task["method"]
    # the tip motion does not depend on the body or the friction: a grid over those reuses it
    key = (*ctx.key, drive, f, method, tuple(scales.values()), device.vertical is not None)
    try:
        tips = _TIPS_MEMO.pop(key, None)
        if tips is None:
            tips = motor_tips(device, model, f, method, drive, limits=ctx.limits, actuator=actuator)
        _TIPS_MEMO[key] = tips  # the most recent last
        while len(_TIPS_MEMO) > _TIPS_MEMO_SIZE:
            del _TIPS_MEMO[next(iter(_TIPS_MEMO))]
        p = motor_speed(device, model, f, method, drive, limits=ctx.limits, tips=tips)
    except InputLimitError as exc:
        return {"speed": None, "feasible": False, "reason": str(exc)}
    return {
        "speed": apply_threshold(p.speed, ctx.threshold),
        "raw_speed": p.speed,
        "feasible": True,
        "unit": p.unit,
        "step_per_cycle": p.step_per_cycle,
        "back_slip_per_cycle": p.back_slip_per_cycle,
        "stick_fraction": p.stick_fraction,
        "peak_input": p.peak_input,
        "max_tracking_error": p.max_tracking_error,
        "velocity_drift": p.velocity_drift,
        "settled": p.settled,
    }


_NUMBER_KEYS = (
    "speed",
    "raw_speed",
    "step_per_cycle",
    "back_slip_per_cycle",
    "stick_fraction",
    "peak_input",
    "max_tracking_error",
    "velocity_drift",
)
_RESULT_KEYS = frozenset({*_NUMBER_KEYS, "feasible", "unit", "settled", "reason"})


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def check_motor_result(result: Mapping[str, Any]) -> None:
    """Raise ``ValueError`` naming the first problem of a motor task's result (unknown keys,
    a number that is not a finite number, a wrong type); for the engine's ``check_result``.
    A feasible point has every number; an infeasible one has ``speed`` None and a reason."""
    unknown = sorted(set(result) - _RESULT_KEYS)
    if unknown:
        raise ValueError(f"unknown keys {unknown}")
    feasible = result.get("feasible")
    if not isinstance(feasible, bool):
        raise ValueError(f"feasible must be true or false, got {feasible!r}")
    if not feasible:
        if result.get("speed") is not None:
            raise ValueError(f"an infeasible point has speed null, got {result.get('speed')!r}")
        if not isinstance(result.get("reason", ""), str):
            raise ValueError("reason must be a text")
        return
    for k in _NUMBER_KEYS:
        if k not in result:
            raise ValueError(f"{k} is missing")
        if not _is_number(result[k]):
            raise ValueError(f"{k} must be a finite number, got {result[k]!r}")
    if not isinstance(result.get("unit"), str):
        raise ValueError(f"unit must be a text, got {result.get('unit')!r}")
    if not isinstance(result.get("settled"), bool):
        raise ValueError(f"settled must be true or false, got {result.get('settled')!r}")
