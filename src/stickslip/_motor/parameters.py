"""Device, drive and actuator parameters by name: what sweep axes, ``calibrate --free`` and device
files call them.

:data:`PARAMETERS` is the one registry: each :class:`Parameter` names one number, the group it
belongs to (:data:`GROUPS`) and where it lives. Sweep axes (:data:`MOTOR_AXES`), the CLI's axis
options, the fit's free parameters (:data:`FREE_PARAMETERS`) and the motor tasks all read it, so
a new parameter is one entry here.

Groups:

* ``"drive"``: a number of the :class:`~stickslip._motor.motor.Drive` (amplitude, duty, cutoff);
  it changes the tip motion.
* ``"friction"``: a number of the device's friction law.
* ``"body"``: a number of the device's body (disk or slider).
* ``"vertical"``: a term of the device's vertical tip coupling
  (:class:`~stickslip._device.vertical.VerticalCoupling`: ``participation_k`` of the ``k``-th
  lightly damped mode, ``tilt``, ``tracking``); setting one gives a device without a coupling
  an all-zero one first. Signed numbers: a fit searches them linearly within their bounds.
* ``"actuator"``: a relative perturbation of the driven actuator (model error): a keyword of
  :meth:`~stickslip._model.model.ActuatorModel.perturbed`, 1.0 = none; it changes the tip motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Literal

from .._errors import StickslipError

if TYPE_CHECKING:  # light at import: the CLI's parser reads the registry without numerics
    from .motor import Device, Drive

__all__ = [
    "FREE_PARAMETERS",
    "GROUPS",
    "MOTOR_AXES",
    "PARAMETERS",
    "SIGNED_PARAMETERS",
    "TIP_GROUPS",
    "Parameter",
    "apply_threshold",
    "axes_in",
    "disagreement",
    "get_parameter",
    "parameter",
    "set_parameters",
]

Group = Literal["drive", "friction", "body", "actuator", "vertical"]

#: The groups, in the order sweep axes list them (the vertical coupling last: the axes of before
#: keep their places in the CLI and in speed.csv's columns).
GROUPS: tuple[Group, ...] = ("drive", "friction", "body", "actuator", "vertical")
#: Groups whose values change the actuator-tip motion (the others change only the body's
#: response to it, so points that differ only in those share one tip motion).
TIP_GROUPS: frozenset[Group] = frozenset({"drive", "actuator"})


@dataclass(frozen=True)
class Parameter:
    """One number a sweep may vary (and a calibration may fit).

    Attributes
    ----------
    name
        its name on the command line, in sweep tasks and in device files' calibration.
    group
        one of :data:`GROUPS`.
    attr
        where it lives in its group's object: an attribute of the drive, the friction
        law or the body, dotted for a nested one (``"waveform.duty"``); for the
        ``"actuator"`` group, the keyword of ``ActuatorModel.perturbed``.
    unit
        its unit, for help texts (``""`` for a pure number).
    bounds
        (lower, upper) a calibration keeps it in; None = 1/100 to 100 times its start.
    fittable
        whether ``calibrate --free`` may fit it.
    missing
        its value where the object has no such attribute (a waveform without a duty
        counts as duty 1); None = such an object is refused.
    signed
        a number of either sign (``bounds`` required): a fit maps it linearly, not in log
        space.
    """

    name: str
    group: Group
    attr: str
    unit: str = ""
    bounds: tuple[float, float] | None = None
    fittable: bool = True
    missing: float | None = None
    signed: bool = False


#: Every parameter by group, in :data:`GROUPS` order.
PARAMETERS: tuple[Parameter, ...] = (
    Parameter("amplitude", "drive", "amplitude", "um", (1.0, 500.0)),
    Parameter("duty", "drive", "waveform.duty", "", (0.5, 1.0), missing=1.0),
    Parameter("cutoff_hz", "drive", "smoothing.cutoff_hz", "Hz", (50.0, 5000.0)),
    Parameter("mu_static", "friction", "mu_static", "", (0.1, 1.0)),
    Parameter("mu_kinetic", "friction", "mu_kinetic", "", (0.05, 1.0)),
    Parameter("inertia_kg_m2", "body", "inertia_kg_m2", "kg m^2"),
    Parameter("contact_radius_m", "body", "contact_radius_m", "m", (3e-3, 0.06)),
    Parameter("frequency_scale", "actuator", "frequency_scale", fittable=False),
    Parameter("damping_scale", "actuator", "damping_scale", fittable=False),
    Parameter("gain_scale", "actuator", "gain_scale", fittable=False),
    Parameter("participation_1", "vertical", "participations.0", "", (-0.2, 0.2), signed=True),
    Parameter("participation_2", "vertical", "participations.1", "", (-0.2, 0.2), signed=True),
    Parameter("tilt", "vertical", "tilt", "rad", (-0.05, 0.05), signed=True),
    Parameter("tracking", "vertical", "tracking", "", (-0.2, 0.2), signed=True),
)

_BY_NAME = {p.name: p for p in PARAMETERS}
assert len(_BY_NAME) == len(PARAMETERS), "parameter names repeat"
assert [p.group for p in PARAMETERS] == sorted((p.group for p in PARAMETERS), key=GROUPS.index), (
    "PARAMETERS must be listed by group"
)

#: Axes a motor sweep may vary besides frequency_hz and method, by group.
MOTOR_AXES: tuple[str, ...] = tuple(p.name for p in PARAMETERS)

#: Parameters the fit may free, with (lower, upper) bounds; None = relative to the start value.
#: Friction first, then the body, then the drive.
FREE_PARAMETERS: dict[str, tuple[float, float] | None] = {
    p.name: p.bounds
    for g in ("friction", "body", "drive", "vertical")
    for p in PARAMETERS
    if p.group == g and p.fittable
}
#: The free parameters a fit searches linearly (either sign).
SIGNED_PARAMETERS: frozenset[str] = frozenset(p.name for p in PARAMETERS if p.signed)


def parameter(name: str) -> Parameter:
    """The parameter called ``name`` (refused with the known names)."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise StickslipError(
            f"unknown parameter {name!r}; use any of {', '.join(MOTOR_AXES)}"
        ) from None


def axes_in(*groups: Group) -> tuple[str, ...]:
    """The names of the parameters in these groups, in registry order."""
    for g in groups:
        if g not in GROUPS:
            raise StickslipError(f"unknown parameter group {g!r}; use any of {', '.join(GROUPS)}")
    return tuple(p.name for p in PARAMETERS if p.group in groups)


def apply_threshold(speed: float, threshold: float | None) -> float:
    """The paper's measurement practice: |speed| below the threshold is reported as 0."""
    return 0.0 if threshold is not None and abs(speed) < threshold else speed


def disagreement(a: float, b: float, relative: float, absolute: float) -> float:
    """How far two speeds are apart beyond agreeing: ``|a - b|`` less the tolerance
    ``max(relative * max(|a|, |b|), absolute)``, and 0 when they agree within it.

    "Within 25 % (or 0.035 rad/s) of each other" is ``relative=0.25, absolute=0.035``: the
    relative part is of the larger speed (symmetric in ``a`` and ``b``), the absolute part lets
    two speeds near zero agree (the paper's speeds below 0.035 rad/s were reported as 0).
    """
    tol = max(relative * max(abs(a), abs(b)), absolute)
    return max(abs(a - b) - tol, 0.0)


def _root(device: Device, drive: Drive, group: Group) -> Any:
    if group == "vertical":
        from .._device.vertical import VerticalCoupling

        return device.vertical if device.vertical is not None else VerticalCoupling()
    return {"drive": drive, "friction": device.friction, "body": device.body}[group]


def _mode(part: str) -> int | None:
    """The index of a ``participations.<k>`` path part, else None."""
    return int(part) if part.isdigit() else None


def get_parameter(device: Device, drive: Drive, name: str) -> float:
    """The value of parameter ``name`` in this device and drive."""
    p = _BY_NAME.get(name)
    if p is None or not p.fittable:
        raise StickslipError(
            f"unknown parameter {name!r}; free any of {', '.join(FREE_PARAMETERS)}"
        )
    obj = _root(device, drive, p.group)
    for part in p.attr.split("."):
        k = _mode(part)
        if k is not None:  # a participation: 0 beyond those given
            return float(obj[k]) if k < len(obj) else 0.0
        if not hasattr(obj, part):
            if p.missing is not None:
                return p.missing
            raise StickslipError(_lacks(p, device))
        obj = getattr(obj, part)
    return float(obj)


def _lacks(p: Parameter, device: Device) -> str:
    if p.group == "body":
        kind = type(device.body).__name__
        return f"{p.name} is not a parameter of a {kind} body; vary another body parameter"
    return f"{p.name} does not apply to this {p.group}"


def _replaced(obj: Any, path: list[str], value: float, p: Parameter, device: Device) -> Any:
    head = path[0]
    if len(path) == 2 and _mode(path[1]) is not None:  # participations.<k>
        k = _mode(path[1])
        assert k is not None
        parts = list(getattr(obj, head))
        parts += [0.0] * (k + 1 - len(parts))
        parts[k] = value
        return replace(obj, **{head: tuple(parts)})
    if not hasattr(obj, head):
        raise StickslipError(_lacks(p, device))
    if len(path) > 1:
        value = _replaced(getattr(obj, head), path[1:], value, p, device)
    return replace(obj, **{head: value})


def set_parameters(device: Device, drive: Drive, values: dict[str, float]) -> tuple[Device, Drive]:
    """The device and drive with the named drive, friction and body parameters set (actuator
    perturbations are not set here: see :func:`stickslip._motor.tasks.motor_task`)."""
    roots: dict[Group, Any] = {}
    # the plain attributes of a group are set together: a law checks its numbers against each
    # other (mu_static >= mu_kinetic), which one at a time could refuse on the way
    flat: dict[Group, dict[str, float]] = {}
    for name, value in values.items():
        p = parameter(name)
        if p.group == "actuator":
            raise StickslipError(f"{name} perturbs the actuator; it is not a device parameter")
        if not math.isfinite(value):
            raise StickslipError(f"{name} must be a finite number, got {value!r}")
        if "." not in p.attr:
            if not hasattr(_root(device, drive, p.group), p.attr):
                raise StickslipError(_lacks(p, device))
            flat.setdefault(p.group, {})[p.attr] = value
            continue
        obj = roots.get(p.group, _root(device, drive, p.group))
        roots[p.group] = _replaced(obj, p.attr.split("."), value, p, device)
    for group, attrs in flat.items():
        roots[group] = replace(roots.get(group, _root(device, drive, group)), **attrs)
    if "friction" in roots or "body" in roots or "vertical" in roots:
        device = replace(
            device,
            friction=roots.get("friction", device.friction),
            body=roots.get("body", device.body),
            vertical=roots.get("vertical", device.vertical),
        )
    return device, roots.get("drive", drive)
