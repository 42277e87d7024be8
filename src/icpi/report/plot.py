"""Convergence plots in the style of the paper's Fig. 3: best cost so far vs iteration.

One subplot per task; per method a line at the mean over instances of the best cost after
iterations 0..K, and a band of +- one *standard error of the mean* (sample std, ddof = 1,
over sqrt(n); no band when n = 1). The band shows how well the mean is known, which is what
comparing methods needs; Table 1's "(std)" is the spread of the instances themselves.
Complete episodes and failed ones (held at their last best after the failure) are used;
incomplete episodes are left out, and n is given in the legend.

``log=True`` draws the same curves on a logarithmic cost axis: the interesting part of the
curves, where the good methods differ, is below 1 cm (a dotted line marks 1 cm on tasks
whose cost is in metres). There the lower edge of a band that would reach zero or below is
cut at a tenth of its mean (a log axis cannot show it).

Drawn with matplotlib's Agg canvas directly (no pyplot, no display, no global backend).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from icpi.errors import storage_error, write_atomically
from icpi.report.summary import Row, Summary


def convergence_curves(
    summary: Summary, task: str, row: Row
) -> tuple[np.ndarray, np.ndarray, int] | None:
    """(mean, standard error, n) of the best-so-far curve of one method on one task."""
    curves = [
        c
        for e in summary.episodes
        if e.task == task and e.row == row
        for c in [e.curve(summary.iterations)]
        if c is not None
    ]
    if not curves:
        return None
    stacked = np.vstack(curves)
    n = len(curves)
    mean = np.nanmean(stacked, axis=0)
    if n > 1:
        sem = np.nanstd(stacked, axis=0, ddof=1) / np.sqrt(n)
    else:
        sem = np.zeros_like(mean)
    return mean, sem, n


def convergence_plot(summary: Summary, path: str | Path, *, log: bool = False) -> Path:
    """Save the convergence plot of every task of `summary` as a PNG at `path` (`log`: on a
    logarithmic cost axis)."""
    path = Path(path)
    tasks = summary.tasks
    n_axes = max(len(tasks), 1)
    cols = n_axes if n_axes <= 3 else 2
    rows = -(-n_axes // cols)
    fig = Figure(figsize=(4.6 * cols, 3.6 * rows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax in axes[len(tasks) :]:
        ax.set_visible(False)
    iterations = np.arange(summary.iterations + 1)
    for ax, task in zip(axes, tasks, strict=False):
        drawn = 0
        for row in summary.rows:
            stats = convergence_curves(summary, task, row)
            if stats is None:
                continue
            drawn += 1
            mean, sem, n = stats
            label = f"{summary.name(row)} (n={n})"
            (line,) = ax.plot(iterations, mean, label=label)
            low = mean - sem
            if log:
                low = np.where(low > 0, low, mean / 10)
            ax.fill_between(iterations, low, mean + sem, color=line.get_color(), alpha=0.2, lw=0)
        unit = summary.unit(task)
        if log:
            ax.set_yscale("log")
            if drawn and unit == "m":
                ax.axhline(0.01, color="0.5", ls=":", lw=1)
                ax.text(summary.iterations, 0.01, "1 cm ", color="0.4", ha="right", va="bottom",
                        fontsize="small")  # fmt: skip
        ax.set_title(task)
        ax.set_xlabel("iteration")
        ax.set_ylabel(f"best cost so far [{unit}]")
        ax.set_xlim(0, summary.iterations)
        ax.grid(alpha=0.3)
        if drawn:
            ax.legend(fontsize="small")
        else:
            ax.text(0.5, 0.5, "no finished episode yet", ha="center", transform=ax.transAxes)
    scale = " (log scale)" if log else ""
    fig.suptitle(f"Best cost so far{scale}: mean over instances, band = +- 1 standard error")
    return save_figure(fig, path)


def save_figure(fig: Figure, path: Path, kept: str = "the run's records are unchanged") -> Path:
    """Write `fig` as a PNG at `path`, whole or not at all (a full disk or a read-only folder
    is one StorageError line naming the path and that `kept` was kept)."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise storage_error(exc, path, kept) from None
    return write_atomically(path, lambda fh: fig.savefig(fh, format="png", dpi=120), kept=kept)
