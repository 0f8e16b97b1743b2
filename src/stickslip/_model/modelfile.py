"""Human-editable TOML model files.

Layout::

    [model]
    name = "my actuator"
    s_unit = "rad/ms"        # unit of s in which roots and gain are written
    input_unit = "V"
    output_unit = "um"
    gain = 0.2173            # leading coefficient K (not the DC gain)
    # a root is a real number or [real, imag]; list both members of a conjugate pair
    zeros = [[-0.1184, 2.9233], [-0.1184, -2.9233], -94.248, -94.248]
    poles = [[-0.1209, 2.8495], [-0.1209, -2.8495], -11.938, -11.938]
"""

from __future__ import annotations

import math
import os
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .. import _toml as toml
from .._errors import ModelError, StickslipError
from .._io import atomic_write_text
from .._model.model import ActuatorModel


def _root(value: Any, where: str) -> complex:
    if isinstance(value, bool):
        raise ModelError(f"{where}: a root must be a number or [real, imag], got {value!r}")
    if isinstance(value, int | float):
        return complex(float(value), 0.0)
    if (
        isinstance(value, list)
        and len(value) == 2
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    ):
        return complex(float(value[0]), float(value[1]))
    raise ModelError(f"{where}: a root must be a number or [real, imag], got {value!r}")


def model_from_dict(data: dict[str, Any], *, source: str = "model") -> ActuatorModel:
    """Build a model from the parsed TOML table (the ``[model]`` table's contents)."""
    try:
        table = data["model"]
    except KeyError:
        raise ModelError(f"{source}: no [model] table; see stickslip's model file layout") from None
    if not isinstance(table, dict):
        raise ModelError(f"{source}: [model] must be a table")
    known = {"name", "s_unit", "input_unit", "output_unit", "gain", "zeros", "poles"}
    unknown = sorted(set(table) - known)
    if unknown:
        raise ModelError(
            f"{source}: unknown key(s) {', '.join(unknown)} in [model]; "
            f"allowed: {', '.join(sorted(known))}"
        )
    for key in ("gain", "poles", "s_unit"):
        if key not in table:
            raise ModelError(f"{source}: missing key {key!r} in [model]")
    gain = table["gain"]
    if isinstance(gain, bool) or not isinstance(gain, int | float) or not math.isfinite(gain):
        raise ModelError(f"{source}: gain must be a finite number, got {gain!r}")
    zeros = table.get("zeros", [])
    poles = table["poles"]
    if not isinstance(zeros, list) or not isinstance(poles, list):
        raise ModelError(f"{source}: zeros and poles must be arrays of roots")
    z = np.array([_root(v, f"{source}: zeros[{i}]") for i, v in enumerate(zeros)], dtype=complex)
    p = np.array([_root(v, f"{source}: poles[{i}]") for i, v in enumerate(poles)], dtype=complex)
    try:
        return ActuatorModel.from_zpk(
            z,
            p,
            float(gain),
            s_unit=str(table["s_unit"]),
            input_unit=str(table.get("input_unit", "V")),
            output_unit=str(table.get("output_unit", "um")),
            name=str(table.get("name", "")),
        )
    except ModelError as exc:
        raise ModelError(f"{source}: {exc}") from None


def load_model(path: str | os.PathLike[str]) -> ActuatorModel:
    """Read a model file (TOML); a malformed, unstable or improper model raises ModelError.

    Parameters
    ----------
    path
        The model file (the layout is in this module's docstring and the README).

    Returns
    -------
    ActuatorModel
        The model, in the file's ``s`` unit and input/output units.

    Examples
    --------
    >>> import stickslip as ss
    >>> model = ss.load_model(ss.paper_model_path())
    >>> model.name, model.s_unit, model.unit
    ('paper Table I (phase-compensated)', 'rad/ms', 'um/V')
    """
    p = Path(path)
    if not p.is_file():
        raise StickslipError(f"model file {p} not found; give the path of a .toml model file")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ModelError(f"model file {p} is not valid TOML: {exc}") from None
    return model_from_dict(data, source=f"model file {p}")


def model_to_dict(model: ActuatorModel) -> dict[str, Any]:
    """The ``[model]`` table of a model file as a dict (roots as numbers or ``[real, imag]``)."""

    def root(r: complex) -> float | list[float]:
        return float(r.real) if r.imag == 0 else [float(r.real), float(r.imag)]

    return {
        "name": model.name,
        "s_unit": model.s_unit,
        "input_unit": model.input_unit,
        "output_unit": model.output_unit,
        "gain": float(model.gain),
        "zeros": [root(z) for z in model.zeros],
        "poles": [root(p) for p in model.poles],
    }


def model_to_toml(model: ActuatorModel) -> str:
    """The text of ``model``'s model file (keys and strings escaped by tomli-w)."""
    return toml.dumps(
        [("model", model_to_dict(model), None)],
        header=[
            "stickslip actuator model: G(s) = gain * prod(s - zeros) / prod(s - poles)",
            "a root is a real number or [real, imag]; both members of a conjugate pair are listed",
            f"DC gain {model.dc_gain:.6g} {model.unit}",
        ],
    )


def save_model(model: ActuatorModel, path: str | os.PathLike[str], *, force: bool = False) -> None:
    """Write ``model`` as a TOML model file (atomically; an existing file needs ``force``).

    Parameters
    ----------
    model
        The model; its roots and gain are written in its own ``s`` unit.
    path
        The file to write.
    force
        Replace an existing file.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> import stickslip as ss
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = pathlib.Path(tmp) / "paper.toml"
    ...     ss.save_model(ss.paper_model(), path)
    ...     back = ss.load_model(path)
    >>> back.gain == ss.paper_model().gain, back.order
    (True, 6)
    """
    atomic_write_text(path, model_to_toml(model), force=force)


def paper_model_path() -> Path:
    """Path of the shipped model file of the paper's Table I model."""
    return Path(str(resources.files("stickslip") / "data" / "paper_model.toml"))


__all__ = [
    "load_model",
    "model_from_dict",
    "model_to_dict",
    "model_to_toml",
    "paper_model_path",
    "save_model",
]
