"""The `verify --plot` figure: per output variable, mean +/- 2 sigma and the variance over time from the exact
moments, Monte Carlo and the linearised system (the paper's Section VI figure). matplotlib is the optional
`[plot]` extra and is imported only here, only when a plot is asked for."""
from __future__ import annotations

import io

import numpy as np

INSTALL_HINT = "pip install 'treeringc[plot]'  (or: pip install matplotlib)"

# (label, colour, line style, band alpha)
METHODS = (
    ("exact (treeringc)", "#1f4e9c", "-", 0.18),
    ("Monte Carlo", "#e07b00", "--", 0.0),
    ("linearised", "#2a9d3a", ":", 0.12),
)


def have_matplotlib() -> bool:
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return False
    return True


def figure(report):
    """A matplotlib Figure with two panels per variable (mean +/- 2 sigma; variance)."""
    import matplotlib
    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    rows = len(report.variables)
    fig = Figure(figsize=(10, 3.2 * max(rows, 1)), layout="constrained")
    axes = fig.subplots(max(rows, 1), 2, squeeze=False)
    t = np.arange(report.steps + 1)
    for row, var in enumerate(report.variables):
        series = ((var.exact_mean, var.exact_variance), (var.mc_mean, var.mc_variance),
                  (var.lin_mean, var.lin_variance))
        left, right = axes[row]
        for (label, colour, style, alpha), (mean, variance) in zip(METHODS, series):
            sigma = np.sqrt(np.maximum(variance, 0.0))
            left.plot(t, mean, style, color=colour, label=f"{label} mean", linewidth=1.6)
            if alpha:
                left.fill_between(t, mean - 2 * sigma, mean + 2 * sigma, color=colour, alpha=alpha,
                                  linewidth=0, label=f"{label} ±2σ")
            else:
                left.plot(t, mean - 2 * sigma, style, color=colour, linewidth=1.0, label=f"{label} ±2σ")
                left.plot(t, mean + 2 * sigma, style, color=colour, linewidth=1.0)
            right.plot(t, variance, style, color=colour, label=label, linewidth=1.6)
        left.set_title(f"E[{var.name}] ± 2σ")
        right.set_title(f"Var[{var.name}]")
        for ax in (left, right):
            ax.set_xlabel("t")
            ax.grid(True, alpha=0.3)
        left.legend(fontsize=7, loc="best")
        right.legend(fontsize=7, loc="best")
    fig.suptitle(f"{report.spec_name}: exact moments vs Monte Carlo ({report.samples} samples) vs linearisation")
    return fig


def png_bytes(report) -> bytes:
    """The figure as PNG bytes, without a software/date stamp so that reruns are byte-identical."""
    buffer = io.BytesIO()
    figure(report).savefig(buffer, format="png", dpi=110, metadata={"Software": None})
    return buffer.getvalue()
