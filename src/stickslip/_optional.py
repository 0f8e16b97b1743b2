"""Optional dependencies: matplotlib draws figures (``stickslip[plot]``), python-control converts
(``stickslip[control]``). The core (models, feedforward, simulation, sweeps, fits, files) needs
neither; each is imported where it is used, and its absence is one line naming the extra.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from types import ModuleType

from ._errors import StickslipError

__all__ = [
    "CONTROL_HINT",
    "PLOT_HINT",
    "have_matplotlib",
    "import_control",
    "require_matplotlib",
    "skip_figure",
]

#: How to get figures.
PLOT_HINT = "pip install 'stickslip[plot]'"
#: How to get python-control conversions.
CONTROL_HINT = "pip install 'stickslip[control]'"


def _importable(name: str) -> bool:
    if name in sys.modules:
        return sys.modules[name] is not None
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def have_matplotlib() -> bool:
    """True when matplotlib can be imported (checked without importing it)."""
    return _importable("matplotlib")


def require_matplotlib(what: str) -> None:
    """Refuse, before any work, ``what`` that needs matplotlib when it is not installed."""
    if not have_matplotlib():
        raise StickslipError(f"{what} needs matplotlib, which is not installed: {PLOT_HINT}")


def skip_figure(name: str, *, prog: str = "stickslip") -> bool:
    """True (after one line on stderr) when the figure ``name`` cannot be drawn: the caller
    writes its data and skips the figure. False when matplotlib is there."""
    if have_matplotlib():
        return False
    print(f"{prog}: {name} not drawn: matplotlib is not installed ({PLOT_HINT})", file=sys.stderr)
    return True


def import_control(what: str) -> ModuleType:
    """python-control, or one line saying that ``what`` needs it and how to install it."""
    try:
        return importlib.import_module("control")
    except ImportError:
        raise StickslipError(
            f"{what} needs python-control, which is not installed: {CONTROL_HINT}"
        ) from None
