"""Device and drive parameters by name: what sweep axes, ``calibrate --free`` and device files
call them.

Each name reads and writes one number of a :class:`~stickslip._motor.motor.Device` or a
:class:`~stickslip._motor.motor.Drive`; :data:`FREE_PARAMETERS` gives the bounds a calibration
keeps each one in.
"""

from __future__ import annotations

from dataclasses import replace

from .._device.bodies import RotaryDisk
from .._device.friction import Coulomb, LuGre
from .._errors import StickslipError
from .._waveform.waveform import Smoothing
from .motor import Device, Drive

__all__ = ["FREE_PARAMETERS", "apply_threshold", "get_parameter", "set_parameters"]

#: Parameters the fit may free, with (lower, upper) bounds; None = relative to the start value.
FREE_PARAMETERS: dict[str, tuple[float, float] | None] = {
    "mu_static": (0.1, 1.0),
    "mu_kinetic": (0.05, 1.0),
    "inertia_kg_m2": None,
    "contact_radius_m": (3e-3, 0.06),
    "amplitude": (1.0, 500.0),
    "duty": (0.5, 1.0),
    "cutoff_hz": (50.0, 5000.0),
}


def apply_threshold(speed: float, threshold: float | None) -> float:
    """The paper's measurement practice: |speed| below the threshold is reported as 0."""
    return 0.0 if threshold is not None and abs(speed) < threshold else speed


def get_parameter(device: Device, drive: Drive, name: str) -> float:
    if name in ("mu_static", "mu_kinetic"):
        return float(getattr(device.friction, name))
    if name in ("inertia_kg_m2", "contact_radius_m"):
        if not isinstance(device.body, RotaryDisk):
            raise StickslipError(f"{name} is a disk parameter; a slider has mass_kg only")
        return float(getattr(device.body, name))
    if name == "amplitude":
        return float(drive.amplitude)
    if name == "duty":
        return float(getattr(drive.waveform, "duty", 1.0))
    if name == "cutoff_hz":
        return float(drive.smoothing.cutoff_hz)
    raise StickslipError(f"unknown parameter {name!r}; free any of {', '.join(FREE_PARAMETERS)}")


def set_parameters(device: Device, drive: Drive, values: dict[str, float]) -> tuple[Device, Drive]:
    fr: Coulomb | LuGre = device.friction  # type: ignore[assignment]
    fkw = {k: values[k] for k in ("mu_static", "mu_kinetic") if k in values}
    if fkw:
        fr = replace(fr, **fkw)  # type: ignore[arg-type]
    body = device.body
    bkw = {k: values[k] for k in ("inertia_kg_m2", "contact_radius_m") if k in values}
    if bkw:
        body = replace(body, **bkw)  # type: ignore[arg-type]
    if "amplitude" in values:
        drive = replace(drive, amplitude=values["amplitude"])
    if "duty" in values:
        drive = replace(drive, waveform=replace(drive.waveform, duty=values["duty"]))  # type: ignore[type-var]
    if "cutoff_hz" in values:
        drive = replace(
            drive,
            smoothing=Smoothing(values["cutoff_hz"], drive.smoothing.kind, drive.smoothing.order),
        )
    return replace(device, body=body, friction=fr), drive
