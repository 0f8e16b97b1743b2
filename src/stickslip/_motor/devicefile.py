"""Human-editable TOML device files (body, friction, and the drive it was calibrated with).

Layout::

    [device]
    kind = "disk"                  # a key of BODIES: "disk" (RotaryDisk) or "slider" (LinearSlider)
    name = "paper device"
    inertia_kg_m2 = 2.456e-05      # disk only
    contact_radius_m = 0.02        # disk only
    mass_kg = 0.034
    preload_n = 0.0
    n_actuators = 3
    actuator_gains = [1.0, 1.0, 1.0]   # optional; identical actuators when left out

    [friction]
    model = "coulomb"              # a key of FRICTION_LAWS: "coulomb" or "lugre"
    mu_static = 0.5
    mu_kinetic = 0.3
    viscous_n_s_per_m = 0.0        # coulomb; lugre has sigma0_n_per_m, sigma1_n_s_per_m,
                                   # sigma2_n_s_per_m, stribeck_velocity_m_per_s

    [vertical]                     # optional: the tips' vertical motion (normal-force modulation)
    participations = [-0.04, 0.0]  # per lightly damped mode of the actuator model, lowest first
    tilt = 0.0                     # vertical per tangential tip motion (rad)
    tracking = 0.0                 # vertical per tracking error y_tip - y_d

    [drive]                        # optional: the drive the speeds refer to
    waveform = "sawtooth"
    duty = 0.8
    amplitude = 50.0               # um
    cutoff_hz = 500.0
    filter = "butterworth"
    filter_order = 4
    sample_rate_hz = 100000.0
    steady_state = "periodic"      # the body on its periodic steady state, or "from-rest"
    steady_cycles = 12             # cycles averaged (at least)
    cycles = 24                    # from-rest only: the length of the run
    substeps = 16                  # optional: body integration substeps per tip sample

Actuators that differ from the drive's model may each be given, one ``[[actuator]]`` table per
actuator (in order, as many as ``n_actuators``), either as a model file or with a model file's
``[model]`` keys::

    [[actuator]]
    file = "actuator1.toml"        # relative to the device file
    [[actuator]]
    s_unit = "rad/ms"
    gain = 0.2173
    zeros = [[-0.118, 2.92], [-0.118, -2.92], -94.2, -94.2]
    poles = [[-0.121, 2.85], [-0.121, -2.85], [-0.110, 3.19], [-0.110, -3.19], -11.9, -11.9]

A ``[calibration]`` table written by ``stickslip calibrate`` records the fit; it is not read back.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import asdict, fields
from importlib import resources
from pathlib import Path
from typing import Any

from .. import _toml as toml
from .._device.bodies import Body, RotaryDisk, body_kind
from .._device.friction import Coulomb, friction_law
from .._device.vertical import VerticalCoupling
from .._errors import StickslipError
from .._io import atomic_write_text
from .._model.model import ActuatorModel
from .._model.modelfile import load_model, model_from_dict, model_to_dict
from .._motor.motor import Device, Drive
from .._waveform.waveform import WAVEFORMS, Smoothing


def _body_keys(cls: type) -> tuple[str, ...]:
    """A body's keys in ``[device]``: its fields, in their order."""
    return tuple(fl.name for fl in fields(cls))


def _table(data: dict[str, Any], name: str, source: str, required: bool = True) -> dict[str, Any]:
    t = data.get(name)
    if t is None:
        if required:
            raise StickslipError(f"{source}: no [{name}] table; see the device file layout")
        return {}
    if not isinstance(t, dict):
        raise StickslipError(f"{source}: [{name}] must be a table")
    return t


def _number(t: dict[str, Any], key: str, source: str, table: str) -> float:
    v = t[key]
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise StickslipError(f"{source}: {key} in [{table}] must be a finite number, got {v!r}")
    return float(v)


def _check_keys(t: dict[str, Any], allowed: set[str], source: str, table: str) -> None:
    unknown = sorted(set(t) - allowed)
    if unknown:
        raise StickslipError(
            f"{source}: unknown key(s) {', '.join(unknown)} in [{table}]; "
            f"allowed: {', '.join(sorted(allowed))}"
        )


def _actuators(
    data: dict[str, Any], source: str, base_dir: Path | None
) -> tuple[ActuatorModel, ...] | None:
    """The ``[[actuator]]`` tables: each a model file (``file = ...``) or a model's keys."""
    acts = data.get("actuator")
    if acts is None:
        return None
    if not isinstance(acts, list) or not all(isinstance(a, dict) for a in acts):
        raise StickslipError(
            f"{source}: [[actuator]] must be tables (one per actuator), each with file = "
            "'model.toml' or a model's keys"
        )
    models = []
    for i, a in enumerate(acts, start=1):
        where = f"{source}: [[actuator]] {i}"
        if "file" in a:
            if len(a) != 1 or not isinstance(a["file"], str):
                raise StickslipError(
                    f"{where}: give either file = 'model.toml' or the model's keys, not both"
                )
            path = Path(a["file"])
            if not path.is_absolute() and base_dir is not None:
                path = base_dir / path
            try:
                models.append(load_model(path))
            except StickslipError as exc:
                raise StickslipError(f"{where}: {exc}") from None
        else:
            models.append(model_from_dict({"model": a}, source=where))
    return tuple(models)


def _vertical(data: dict[str, Any], source: str) -> VerticalCoupling | None:
    """The optional ``[vertical]`` table: the tips' vertical coupling."""
    t = _table(data, "vertical", source, required=False)
    if not t:
        return None
    _check_keys(t, {"participations", "tilt", "tracking"}, source, "vertical")
    parts = t.get("participations", [])
    if not isinstance(parts, list) or not all(
        isinstance(x, (int, float)) and not isinstance(x, bool) for x in parts
    ):
        raise StickslipError(
            f"{source}: [vertical] participations must be an array of numbers, one per lightly "
            "damped mode of the actuator model (lowest frequency first)"
        )
    try:
        return VerticalCoupling(
            tuple(float(x) for x in parts),
            _number(t, "tilt", source, "vertical") if "tilt" in t else 0.0,
            _number(t, "tracking", source, "vertical") if "tracking" in t else 0.0,
        )
    except StickslipError as exc:
        raise StickslipError(f"{source}: [vertical] {exc}") from None


def device_from_dict(
    data: dict[str, Any], *, source: str = "device", base_dir: Path | None = None
) -> Device:
    """The device of a parsed device file; ``base_dir`` resolves ``[[actuator]]`` file paths."""
    d = _table(data, "device", source)
    kind = d.get("kind", RotaryDisk.kind)
    try:
        body_cls = body_kind(kind)
    except StickslipError as exc:
        raise StickslipError(f"{source}: {exc}") from None
    keys = _body_keys(body_cls)
    _check_keys(d, {"kind", "name", "actuator_gains", *keys}, source, "device")
    kw: dict[str, Any] = {}
    for key in keys:
        if key in d:
            # n_actuators as written (2.5 is refused by the body, not truncated to 2)
            kw[key] = d[key] if key == "n_actuators" else _number(d, key, source, "device")
    try:
        body: Body = body_cls(**kw)
    except TypeError as exc:
        raise StickslipError(f"{source}: [device] is missing a key ({exc})") from None
    except ValueError as exc:
        raise StickslipError(f"{source}: {exc}") from None
    f = _table(data, "friction", source)
    try:
        cls = friction_law(f.get("model", Coulomb.name), what="friction model")
    except StickslipError as exc:
        raise StickslipError(f"{source}: {exc}") from None
    allowed = {fl.name for fl in fields(cls)} - {"name"}
    _check_keys(f, {"model", *allowed}, source, "friction")
    try:
        friction = cls(**{k: _number(f, k, source, "friction") for k in f if k != "model"})
    except ValueError as exc:
        raise StickslipError(f"{source}: {exc}") from None
    gains = d.get("actuator_gains")
    if gains is not None and not isinstance(gains, list):
        raise StickslipError(f"{source}: actuator_gains must be an array of numbers")
    actuators = _actuators(data, source, base_dir)
    vertical = _vertical(data, source)
    try:
        return Device(
            body,
            friction,
            None if gains is None else tuple(gains),
            str(d.get("name", "")),
            actuators,
            vertical,
        )
    except StickslipError as exc:
        raise StickslipError(f"{source}: {exc}") from None


def drive_from_dict(data: dict[str, Any], *, source: str = "device") -> Drive | None:
    t = _table(data, "drive", source, required=False)
    if not t:
        return None
    allowed = {
        "waveform",
        "duty",
        "blend",
        "amplitude",
        "cutoff_hz",
        "filter",
        "filter_order",
        "sample_rate_hz",
        "cycles",
        "steady_cycles",
        "direction",
        "steady_state",
        "substeps",
    }
    _check_keys(t, allowed, source, "drive")
    wname = t.get("waveform", "sawtooth")
    if wname not in WAVEFORMS:
        raise StickslipError(
            f"{source}: waveform must be one of {', '.join(WAVEFORMS)}, got {wname!r}"
        )

    def num(key: str, default: float) -> float:
        return default if key not in t else _number(t, key, source, "drive")

    def whole(key: str, default: int) -> Any:
        v = t.get(key, default)
        if isinstance(v, bool):  # TOML true is not 1 cycle
            raise StickslipError(f"{source}: {key} in [drive] must be a whole number, got {v!r}")
        return v

    wargs = [num("duty", 0.8)]
    if wname == "hybrid":
        wargs.append(num("blend", 0.5))
    numbers = {k: num(k, d) for k, d in (("amplitude", 50.0), ("cutoff_hz", 500.0),
                                        ("sample_rate_hz", 100_000.0))}  # fmt: skip
    counts = {k: whole(k, d) for k, d in (("filter_order", 4), ("cycles", 24),
                                          ("steady_cycles", 12))}  # fmt: skip
    try:
        return Drive(
            waveform=WAVEFORMS[wname](*wargs),
            amplitude=numbers["amplitude"],
            smoothing=Smoothing(
                numbers["cutoff_hz"],
                t.get("filter", "butterworth"),
                counts["filter_order"],
            ),
            sample_rate_hz=numbers["sample_rate_hz"],
            cycles=counts["cycles"],
            steady_cycles=counts["steady_cycles"],
            direction=str(t.get("direction", "forward")),
            steady_state=str(t.get("steady_state", "periodic")),
            substeps=t.get("substeps"),
        )
    except (TypeError, ValueError, StickslipError) as exc:
        raise StickslipError(f"{source}: [drive]: {exc}") from None


def load_device(path: str | os.PathLike[str]) -> tuple[Device, Drive | None]:
    """Read a device file: the device and, if the file has a [drive] table, its drive.

    Parameters
    ----------
    path
        The device file (TOML; the layout is in this module's docstring and the README).

    Returns
    -------
    tuple of (Device, Drive or None)
        The device (body, friction, actuators) and the drive it was calibrated with, if any.

    Examples
    --------
    >>> import stickslip as ss
    >>> device, drive = ss.load_device(ss.paper_device_path())
    >>> device.name, device.speed_unit, drive.waveform.name, round(drive.amplitude, 2)
    ('paper-like disk', 'rad/s', 'sawtooth', 45.25)
    """
    p = Path(path)
    if not p.is_file():
        raise StickslipError(f"device file {p} not found; give the path of a .toml device file")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise StickslipError(f"device file {p} is not valid TOML: {exc}") from None
    src = f"device file {p}"
    return device_from_dict(data, source=src, base_dir=p.parent), drive_from_dict(data, source=src)


def drive_to_dict(drive: Drive) -> dict[str, Any]:
    w = drive.waveform
    out: dict[str, Any] = {"waveform": w.name, "duty": getattr(w, "duty", None)}
    if w.name == "hybrid":
        out["blend"] = getattr(w, "blend", None)
    out.update(
        amplitude=float(drive.amplitude),
        cutoff_hz=float(drive.smoothing.cutoff_hz),
        filter=drive.smoothing.kind,
        filter_order=int(drive.smoothing.order),
        sample_rate_hz=float(drive.sample_rate_hz),
        cycles=int(drive.cycles),
        steady_cycles=int(drive.steady_cycles),
        direction=drive.direction,
        steady_state=drive.steady_state,
    )
    if drive.substeps is not None:
        out["substeps"] = int(drive.substeps)
    return out


def device_to_dict(device: Device) -> dict[str, Any]:
    body = device.body
    d: dict[str, Any] = {"kind": body.kind, "name": device.name}
    for key in _body_keys(type(body)):
        d[key] = getattr(body, key)
    if device.actuator_gains is not None:
        d["actuator_gains"] = list(device.actuator_gains)
    fr = {k: v for k, v in asdict(device.friction).items() if k != "name"}  # type: ignore[call-overload]
    out: dict[str, Any] = {"device": d, "friction": {"model": device.friction.name, **fr}}
    if device.actuators is not None:
        out["actuator"] = [model_to_dict(m) for m in device.actuators]
    if device.vertical is not None:
        v = device.vertical
        out["vertical"] = {
            "participations": list(v.participations),
            "tilt": v.tilt,
            "tracking": v.tracking,
        }
    return out


def device_to_toml(
    device: Device, drive: Drive | None = None, calibration: dict[str, Any] | None = None
) -> str:
    """The text of a device file (keys and strings escaped by tomli-w)."""
    data = device_to_dict(device)
    tables: list[tuple[str, Any, str | None]] = [
        ("device", data["device"], None),
        ("friction", data["friction"], None),
    ]
    if data.get("actuator"):
        tables.append(("actuator", data["actuator"], None))
    if "vertical" in data:
        tables.append(("vertical", data["vertical"], None))
    if drive is not None:
        tables.append(("drive", drive_to_dict(drive), None))
    if calibration:
        comment = "written by `stickslip calibrate`; informational, not read back"
        tables.append(("calibration", calibration, comment))
    header = ["stickslip device file (SI units: kg, m, N, kg m^2; drive amplitude in um)", ""]
    return toml.dumps(tables, header=header)


def save_device(
    device: Device,
    path: str | os.PathLike[str],
    *,
    drive: Drive | None = None,
    calibration: dict[str, Any] | None = None,
    force: bool = False,
) -> None:
    """Write a device file atomically (an existing file needs ``force``).

    Parameters
    ----------
    device
        The device.
    path
        The file to write.
    drive
        A drive to write as the file's ``[drive]`` table.
    calibration
        Informational values written as ``[calibration]`` (not read back).
    force
        Replace an existing file.
    """
    atomic_write_text(path, device_to_toml(device, drive, calibration), force=force)


def paper_device_path() -> Path:
    """The shipped device file calibrated to the paper's reported speeds."""
    return Path(str(resources.files("stickslip") / "data" / "paper_device.toml"))


def paper_speeds_path() -> Path:
    """The paper's reported speeds (Sec. III-C, Fig. 8) as a speed CSV."""
    return Path(str(resources.files("stickslip") / "data" / "paper_speeds.csv"))


__all__ = [
    "device_from_dict",
    "device_to_dict",
    "device_to_toml",
    "drive_from_dict",
    "drive_to_dict",
    "load_device",
    "paper_device_path",
    "paper_speeds_path",
    "save_device",
]
