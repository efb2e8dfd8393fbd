"""Curves of a metric over training (or time), one panel per scene, mean over seeds +- 1 std.

    from vista.study.plots import mean_curves
    mean_curves({"sim_default_0": {"vista": (iterations, values[seeds, points]), ...}}, "psnr.png",
                xlabel="training iteration", ylabel="test PSNR (dB)")

Rendered with matplotlib's object API (no pyplot), so a notebook's backend is left alone.
"""

from __future__ import annotations

import math
import pathlib

import numpy as np


def mean_curves(panels: dict[str, dict[str, tuple]], path: str | pathlib.Path, *, xlabel: str, ylabel: str) -> None:
    """panels: {title: {series: (x [P], y [S, P])}}; writes a PNG with one subplot per title."""
    from matplotlib.figure import Figure

    if not panels:
        raise ValueError("panels: nothing to plot")
    titles = list(panels)
    cols = min(3, len(titles))
    rows = math.ceil(len(titles) / cols)
    fig = Figure(figsize=(5 * cols, 3.6 * rows))
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax, title in zip(axes.flat, titles):
        for series, (x, y) in panels[title].items():
            y = np.atleast_2d(np.asarray(y, dtype=np.float64))
            mean, std = y.mean(axis=0), y.std(axis=0)
            ax.plot(x, mean, marker="o", ms=3, label=f"{series} (n={y.shape[0]})")
            if y.shape[0] > 1:
                ax.fill_between(x, mean - std, mean + std, alpha=0.2)
        ax.set_title(title)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(titles):]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(pathlib.Path(path), dpi=120)
