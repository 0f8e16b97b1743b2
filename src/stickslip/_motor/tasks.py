"""Motor sweep tasks: one point of a motor grid, as a task function for the sweep engine.

:func:`motor_task` runs the motor at one point (frequency, method and any of :data:`MOTOR_AXES`)
with the fixed part of the sweep in a JSON ``context`` (:func:`motor_context`), so the engine
(:mod:`stickslip._sweep.engine`) can journal, resume and distribute it without knowing motors.
:func:`speed_task` is a ready-made shortcut on the paper-like disk and the paper's model.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

from .._errors import StickslipError
from .._sweep.engine import ID_KEY as _ID_KEY

__all__ = ["MOTOR_AXES", "SIMULATOR_VERSION", "motor_context", "motor_task", "speed_task"]

_SPEED_KEYS = frozenset(
    {"frequency_hz", "method", "friction", "cycles", "steady_cycles", "amplitude", _ID_KEY}
)


def speed_task(task: Mapping[str, Any]) -> dict[str, Any]:
    """Motor speed of the paper-like rotary disk driven by the paper's model at one point
    (a shortcut to :func:`motor_task` with that device and model as the context).

    Task keys: ``frequency_hz`` (Hz), ``method`` (``"inverse"``, ``"periodic"``, ``"dc-gain"``),
    and optionally ``friction`` (a key of ``FRICTION_LAWS``: ``"coulomb"``, default, or
    ``"lugre"``), ``cycles``, ``steady_cycles`` and ``amplitude`` (um) of the
    :class:`~stickslip._speed.Drive`.
    Returns the :class:`~stickslip._speed.SpeedPoint` numbers: ``speed`` (rad/s), ``unit``,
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


#: Axes a motor sweep may vary besides frequency_hz and method.
MOTOR_AXES = (
    "amplitude",
    "duty",
    "cutoff_hz",
    "mu_static",
    "mu_kinetic",
    "inertia_kg_m2",
    "contact_radius_m",
    "frequency_scale",
    "damping_scale",
    "gain_scale",
)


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
    if limits is not None:
        lim = {"low": limits.low, "high": limits.high, "slew_per_s": limits.slew_per_s}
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


def motor_task(task: Mapping[str, Any]) -> dict[str, Any]:
    """One point of a motor sweep: task keys ``frequency_hz``, ``method``, ``context`` (from
    :func:`motor_context`) and any of :data:`MOTOR_AXES`. The drive is computed from the
    context's model; ``frequency_scale``/``damping_scale``/``gain_scale`` perturb the actuator
    it drives (model error). An input beyond the limits gives ``feasible = False``.
    """
    from .._errors import InputLimitError
    from .._feedforward.limits import InputLimits
    from .._motor.devicefile import device_from_dict, drive_from_dict
    from .._motor.motor import motor_speed, motor_tips
    from .parameters import apply_threshold, set_parameters

    ctx = task["context"]
    unknown = sorted(
        set(task) - {"frequency_hz", "method", "context", "sample", _ID_KEY, *MOTOR_AXES}
    )
    if unknown:
        raise StickslipError(f"motor_task does not know {unknown}; axes: {list(MOTOR_AXES)}")
    device = device_from_dict(ctx["device"])
    drive = drive_from_dict({"drive": ctx["drive"]})
    if drive is None:
        raise StickslipError("the sweep context has no drive")
    model = _model_from_toml(ctx["model"])
    values = {k: float(task[k]) for k in MOTOR_AXES[:7] if k in task}
    device, drive = set_parameters(device, drive, values)
    actuator = None
    scales = [float(task.get(k, 1.0)) for k in ("frequency_scale", "damping_scale", "gain_scale")]
    if any(v != 1.0 for v in scales):

        def perturb(a: Any) -> Any:
            return a.perturbed(
                frequency_scale=scales[0], damping_scale=scales[1], gain_scale=scales[2]
            )

        if device.actuators is not None:  # each actuator's own model, perturbed alike
            device = replace(device, actuators=tuple(perturb(a) for a in device.actuators))
        else:
            actuator = perturb(model)
    lim = ctx.get("limits")
    limits = None if lim is None else InputLimits(lim["low"], lim["high"], lim["slew_per_s"])
    f, method = float(task["frequency_hz"]), task["method"]
    # the tip motion does not depend on the body or the friction: a grid over those reuses it
    device_key, lim_key = json.dumps(ctx["device"], sort_keys=True), json.dumps(lim)
    key = (ctx["model"], device_key, drive, f, method, lim_key, tuple(scales))
    try:
        tips = _TIPS_MEMO.pop(key, None)
        if tips is None:
            tips = motor_tips(device, model, f, method, drive, limits=limits, actuator=actuator)
        _TIPS_MEMO[key] = tips  # the most recent last
        while len(_TIPS_MEMO) > _TIPS_MEMO_SIZE:
            del _TIPS_MEMO[next(iter(_TIPS_MEMO))]
        p = motor_speed(device, model, f, method, drive, limits=limits, tips=tips)
    except InputLimitError as exc:
        return {"speed": None, "feasible": False, "reason": str(exc)}
    return {
        "speed": apply_threshold(p.speed, ctx.get("threshold")),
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
