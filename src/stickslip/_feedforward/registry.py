"""The feedforward methods by name: the one table the command line, ``compare``, sweeps,
calibration and the motor read.

Each :class:`MethodEntry` gives a method's name (as the command line and the sweep journals spell
it), where its class lives (``"module:Class"`` inside ``stickslip._feedforward``, imported only
when the method is used) and the settings the command line can give it. Reading the names and
the settings imports nothing but the standard library, so ``stickslip --help`` and an argument
refusal do not pay for numpy, scipy or numba.

Adding a method: one module with a frozen dataclass subclassing
:class:`~stickslip._feedforward.base.FeedforwardMethod` (its ``name`` field defaulting to its
registry name), and one entry in :data:`METHOD_ENTRIES`.
"""

from __future__ import annotations

import argparse
import importlib
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .._errors import StickslipError

if TYPE_CHECKING:
    from .._model.model import ActuatorModel
    from .base import FeedforwardMethod

__all__ = [
    "COMPARE_METHODS",
    "DEFAULT_METHOD",
    "HOLD_OPTION",
    "METHOD_ENTRIES",
    "NAMES",
    "MethodEntry",
    "MethodOption",
    "method_class",
    "method_entry",
    "method_for",
    "parse_band_hz",
    "parse_hold",
]


def parse_band_hz(text: str) -> tuple[float, float]:
    """``"LOW:HIGH"`` (Hz, ``0 <= LOW < HIGH``) -> ``(low, high)``; the type of ``--band-hz``."""
    try:
        lo, hi = (float(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"band must be LOW:HIGH in Hz (e.g. 10:1000), got {text!r}"
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
        raise argparse.ArgumentTypeError(f"band needs 0 <= LOW < HIGH, got {text!r}")
    return lo, hi


def parse_hold(text: str) -> str:
    """``zoh``, ``foh`` or ``cubic``; the type of ``--hold``."""
    if text not in ("zoh", "foh", "cubic"):
        raise argparse.ArgumentTypeError(
            f"hold must be zoh (a DAC's staircase), foh or cubic (smooth), got {text!r}"
        )
    return text


@dataclass(frozen=True)
class MethodOption:
    """A setting of a method that the command line can give, as ``--name-with-dashes``.

    ``name`` is the key the method's ``from_settings`` reads; ``type`` parses the command-line
    text (``float``, :func:`parse_band_hz`); a ``required`` setting has no default, so the method
    cannot be named alone (e.g. in a sweep)."""

    name: str
    help: str
    type: Callable[[str], Any] = float
    required: bool = False
    metavar: str | None = None

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")


@dataclass(frozen=True)
class MethodEntry:
    """One feedforward method: its ``name``, its class as ``"module:Class"`` (in
    ``stickslip._feedforward``), a one-line ``summary`` and its command-line ``options``."""

    name: str
    target: str
    summary: str
    options: tuple[MethodOption, ...] = ()

    @property
    def standalone(self) -> bool:
        """True when the method can be built from its name alone (no required setting)."""
        return not any(o.required for o in self.options)

    def load(self) -> type[FeedforwardMethod]:
        """The method's class (imports its module)."""
        module, _, cls = self.target.partition(":")
        return getattr(importlib.import_module(f"{__package__}.{module}"), cls)


#: The reconstruction between samples, a setting of every method (``--hold``): what each
#: method does with it is in its class docstring (DC-gain and input shaping are hold-agnostic;
#: the inverses invert the held model; ZPETC is a zero-order-hold design).
HOLD_OPTION = MethodOption(
    "hold",
    "the reconstruction between samples the input is computed for: zoh (a DAC's staircase), "
    "foh (linear), cubic (ideal smooth); default: the method's (cubic; zoh for zpetc)",
    parse_hold,
    metavar="zoh|foh|cubic",
)

#: Every feedforward method, in the order the command line lists them.
METHOD_ENTRIES: tuple[MethodEntry, ...] = (
    MethodEntry("dc-gain", "dcgain:DCGain", "u = y_d / K_dc (Eq. 1)", (HOLD_OPTION,)),
    MethodEntry(
        "inverse", "exact:ExactInverse", "causal exact inversion, Eqs. (6)-(9)", (HOLD_OPTION,)
    ),
    MethodEntry(
        "periodic",
        "periodic:PeriodicInverse",
        "U_k = Y_k / G(j w_k) per harmonic",
        (HOLD_OPTION,),
    ),
    MethodEntry(
        "noncausal",
        "stable:NoncausalInverse",
        "stable inversion (Devasia et al. 1996)",
        (HOLD_OPTION,),
    ),
    MethodEntry(
        "preview",
        "stable:PreviewInverse",
        "preview-based stable inversion (Zou and Devasia 1999)",
        (
            MethodOption("preview_s", "preview time in s (default: what 1e-6 accuracy needs)"),
            HOLD_OPTION,
        ),
    ),
    MethodEntry(
        "optimal",
        "optimal:OptimalInverse",
        "optimal inversion, U = conj(G) R / (R |G|^2 + Q) Y_d",
        (
            MethodOption("input_weight", "input weight relative to |G(0)|^2 (0: exact inversion)"),
            HOLD_OPTION,
        ),
    ),
    MethodEntry(
        "band-limited",
        "optimal:BandLimitedInverse",
        "exact inversion inside a band, DC gain outside",
        (
            MethodOption(
                "band_hz",
                "invert within LOW:HIGH, DC-gain outside",
                parse_band_hz,
                required=True,
                metavar="LOW:HIGH",
            ),
            HOLD_OPTION,
        ),
    ),
    MethodEntry(
        "zpetc",
        "zpetc:ZPETC",
        "zero-phase-error tracking control (Tomizuka 1987)",
        (HOLD_OPTION,),
    ),
    MethodEntry(
        "input-shaping",
        "shaping:InputShaping",
        "the DC-gain drive through ZVD shapers",
        (HOLD_OPTION,),
    ),
)

#: The method names, in the order of :data:`METHOD_ENTRIES`.
NAMES: tuple[str, ...] = tuple(e.name for e in METHOD_ENTRIES)
#: The method used when none is named.
DEFAULT_METHOD = "inverse"
#: What ``stickslip compare`` compares by default: the methods users know, and ``"iterative"``
#: (compare's own: model-based iterations from the exact inverse).
COMPARE_METHODS = ("dc-gain", "input-shaping", "zpetc", "inverse", "optimal", "iterative")

_BY_NAME = {e.name: e for e in METHOD_ENTRIES}


def method_entry(name: str) -> MethodEntry:
    """The entry of the method called ``name``; unknown names are refused with the list."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise StickslipError(f"unknown method {name!r}; use one of {', '.join(NAMES)}") from None


def method_class(name: str) -> type[FeedforwardMethod]:
    """The class of the method called ``name`` (imports its module)."""
    return method_entry(name).load()


def method_for(
    name: str, model: ActuatorModel, settings: Mapping[str, Any] | None = None
) -> FeedforwardMethod:
    """The method called ``name`` for ``model``, built from its command-line settings.

    Parameters
    ----------
    name
        A name of :data:`NAMES`.
    model
        The model the method will invert (some defaults depend on it, e.g. the preview time).
    settings
        Values of the entry's options by option name (already parsed; None means not given).

    Returns
    -------
    FeedforwardMethod
        A method instance for :func:`~stickslip._feedforward.core.feedforward`.
    """
    entry = method_entry(name)
    given = {k: v for k, v in (settings or {}).items() if v is not None}
    known = {o.name: o for o in entry.options}
    unknown = sorted(set(given) - set(known))
    if unknown:
        flags = ", ".join("--" + k.replace("_", "-") for k in unknown)
        raise StickslipError(f"{flags} does not apply to --method {name}")
    for o in entry.options:
        if o.required and o.name not in given:
            raise StickslipError(
                f"--method {name} needs {o.flag}" + (f" {o.metavar}" if o.metavar else "")
            )
    return entry.load().from_settings(model, given)
