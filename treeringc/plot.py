"""The `verify --plot` figure: per output variable, mean +/- 2 sigma and the variance over time from the exact
moments, Monte Carlo and the linearised system (the paper's Section VI figure). matplotlib is the optional
`[plot]` extra and is imported only here, only when a plot is asked for."""
from __future__ import annotations

import io

import numpy as np

INSTALL_HINT = "pip install 'treeringc[plot]'  (or: pip install matplotlib)"

# (label, colour, line style, filled band): the exact band is shaded, the others are drawn as edges.
METHODS = (
    ("exact (treeringc)", "#1f4e9c", "-", True),
    ("Monte Carlo", "#e07b00", "--", False),
    ("linearised", "#2a9d3a", ":", False),
)


def have_matplotlib() -> bool:
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return False
    return True


def figure(report):
    """A matplotlib Figure with two panels per variable: mean +/- 2 sigma, and the variance."""
    from matplotlib.figure import Figure   # the object API: no pyplot state, no GUI backend

    rows = max(len(report.variables), 1)
    fig = Figure(figsize=(10, 0.6 + 3.0 * rows), layout="constrained")   # layout=: matplotlib >= 3.5
    axes = fig.subplots(rows, 2, squeeze=False)
    t = np.arange(report.steps + 1)
    handles = []
    for row, var in enumerate(report.variables):
        series = ((var.exact_mean, var.exact_variance), (var.mc_mean, var.mc_variance),
                  (var.lin_mean, var.lin_variance))
        left, right = axes[row]
        for (label, colour, style, filled), (mean, variance) in zip(METHODS, series):
            sigma = np.sqrt(np.maximum(variance, 0.0))
            low, high = mean - 2 * sigma, mean + 2 * sigma
            (line,) = left.plot(t, mean, style, color=colour, linewidth=1.8, label=label)
            if filled:
                left.fill_between(t, low, high, color=colour, alpha=0.15, linewidth=0)
            else:
                left.plot(t, low, style, color=colour, linewidth=1.0)
                left.plot(t, high, style, color=colour, linewidth=1.0)
            right.plot(t, variance, style, color=colour, linewidth=1.8)
            if row == 0:
                handles.append(line)
        left.set_title(f"E[{var.name}] ± 2σ")
        right.set_title(f"Var[{var.name}]")
        for ax in (left, right):
            ax.set_xlabel("t")
            ax.grid(True, alpha=0.3)
    fig.suptitle(f"{report.spec_name}: exact moments vs Monte Carlo ({report.samples} samples) "
                 f"vs linearisation")
    if handles:   # one legend for the figure, in the variance panel (whose upper left stays empty)
        axes[0][1].legend(handles=handles, loc="upper left", fontsize=8)
    return fig


def png_bytes(report) -> bytes:
    """The figure as PNG bytes, without a software/date stamp so that reruns are byte-identical."""
    buffer = io.BytesIO()
    figure(report).savefig(buffer, format="png", dpi=110, metadata={"Software": None})
    return buffer.getvalue()
