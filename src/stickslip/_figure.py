"""Figure layout without a layout pass.

``fig.tight_layout()`` draws the figure once to measure its labels, then ``savefig`` draws it
again, which nearly doubles the cost of a figure. The project's figures all
have the same furniture (a title on top, tick labels and a label on the left and below), so
fixed margins in inches place them as well, without the measuring draw.

The tick labels of log axes are plain text (``10³``, ``10⁻⁶``): matplotlib's own are
mathtext, whose parser is a large part of drawing a small log-scaled figure.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ["fixed_layout", "plain_log_ticks"]

_SUPERSCRIPT = str.maketrans(
    "-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079"
)


def _power_label(value: float) -> str:
    """``10ᵏ`` for a power of ten, else the number as ``%g``."""
    if value > 0 and math.isfinite(value):
        k = round(math.log10(value))
        if math.isclose(value, 10.0**k, rel_tol=1e-9):
            return "10" + str(k).translate(_SUPERSCRIPT)
    return f"{value:g}"


def plain_log_ticks(*axes: Any) -> None:
    """Label the log-scaled axes of ``axes`` in plain text: the decades as ``10ᵏ``, and the
    minor ticks (as numbers) only where an axis spans less than a decade and so shows fewer
    than two decades' ticks."""
    from matplotlib.ticker import Formatter

    class _Major(Formatter):
        def __call__(self, x: float, pos: int | None = None) -> str:
            return _power_label(x)

    class _Minor(Formatter):
        def __call__(self, x: float, pos: int | None = None) -> str:
            if self.axis is None:
                return ""
            lo, hi = sorted(self.axis.get_view_interval())
            if lo > 0 and hi / lo < 10.0:
                return f"{x:g}"
            return ""

    for ax in axes:
        for axis in (ax.xaxis, ax.yaxis):
            if axis.get_scale() == "log":
                axis.set_major_formatter(_Major())
                axis.set_minor_formatter(_Minor())


def fixed_layout(
    fig: Any,
    *,
    left_in: float = 0.9,
    right_in: float = 0.2,
    top_in: float = 0.4,
    bottom_in: float = 0.55,
    gap_in: float = 0.25,
) -> None:
    """Place the figure's grid of axes with fixed margins (inches) and a fixed vertical gap
    between rows (inches; raise it for rows with their own titles or x labels); the log axes'
    tick labels in plain text (:func:`plain_log_ticks`)."""
    width, height = fig.get_size_inches()
    axes = fig.get_axes()
    plain_log_ticks(*axes)
    rows = 1
    if axes and hasattr(axes[0], "get_subplotspec") and axes[0].get_subplotspec() is not None:
        rows = axes[0].get_subplotspec().get_gridspec().nrows
    inner = height - top_in - bottom_in
    axis_h = (inner - gap_in * (rows - 1)) / rows
    fig.subplots_adjust(
        left=left_in / width,
        right=1.0 - right_in / width,
        bottom=bottom_in / height,
        top=1.0 - top_in / height,
        hspace=gap_in / axis_h if rows > 1 else 0.2,
    )
