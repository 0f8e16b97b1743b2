"""Figure layout without a layout pass.

``fig.tight_layout()`` draws the figure once to measure its labels, then ``savefig`` draws it
again: about 0.3 s a figure, 40 % of each of the report's figures. The project's figures all
have the same furniture (a title on top, tick labels and a label on the left and below), so
fixed margins in inches place them as well, without the measuring draw.
"""

from __future__ import annotations

from typing import Any

__all__ = ["fixed_layout"]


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
    between rows (inches; raise it for rows with their own titles or x labels)."""
    width, height = fig.get_size_inches()
    axes = fig.get_axes()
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
