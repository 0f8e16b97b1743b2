"""The shared figure furniture: fixed margins and plain-text log tick labels."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from stickslip._figure import _power_label, fixed_layout


def test_power_labels_are_plain_text():
    assert _power_label(1000.0) == "10³"
    assert _power_label(1e-6) == "10⁻⁶"
    assert _power_label(1.0) == "10⁰"
    assert _power_label(0.5) == "0.5"
    assert _power_label(0.0) == "0"


def test_log_axes_get_plain_labels_and_no_mathtext():
    fig, ax = plt.subplots()
    ax.loglog([10, 1000], [1e-3, 1e2])
    fixed_layout(fig)
    fig.canvas.draw()
    labels = [t.get_text() for t in ax.get_xticklabels() if t.get_text()]
    assert "10²" in labels and all("$" not in t for t in labels)
    # an axis under a decade labels its minor ticks as numbers
    ax.set_ylim(2, 8)
    fig.canvas.draw()
    minor = [t.get_text() for t in ax.yaxis.get_minorticklabels() if t.get_text()]
    assert "5" in minor
    plt.close(fig)
