"""Convergence plots in the style of the paper's Fig. 3: best cost so far vs iteration.

One subplot per task; per method a line at the mean over instances of the best cost after
iterations 0..K, and a band of +- one *standard error of the mean* (sample std, ddof = 1,
over sqrt(n); no band when n = 1). The band shows how well the mean is known, which is what
comparing methods needs; Table 1's "(std)" is the spread of the instances themselves.
Complete episodes and failed ones (held at their last best after the failure) are used;
incomplete episodes are left out, and each panel's title gives n (instances per method).

Every method is drawn with its own colour and marker (`icpi.report.style`: from the method
registry, the same in every figure and run); a method run on several models keeps its
colour, one line style per model. One legend below the panels names the rows with the
tables' labels; iteration ticks are integers. Formats: PNG (150 dpi), PDF or SVG (vector).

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
from matplotlib.ticker import MaxNLocator

from icpi.errors import storage_error, write_atomically
from icpi.report.style import figure_path, row_style
from icpi.report.summary import Row, Summary

#: resolution of PNG figures, dots per inch
DPI = 150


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


def _axis_title(summary: Summary, task: str, ns: list[int]) -> str:
    """The task and its instances per method: "slide (n = 3)", "slide (n = 2-3)"."""
    if not ns:
        return task
    low, high = min(ns), max(ns)
    return f"{task} (n = {low})" if low == high else f"{task} (n = {low}-{high})"


def convergence_plot(
    summary: Summary, path: str | Path, *, log: bool = False, fmt: str | None = None
) -> Path:
    """Save the convergence plot of every task of `summary` at `path` (`log`: on a
    logarithmic cost axis); `fmt` ("png", "pdf", "svg") replaces the suffix of `path`, else
    the suffix says the format. Returns the path written."""
    return save_figure(convergence_figure(summary, log=log), figure_path(path, fmt))


def convergence_figure(summary: Summary, *, log: bool = False) -> Figure:
    """The convergence plot of every task of `summary` as a matplotlib Figure (Agg canvas)."""
    tasks = summary.tasks
    n_axes = max(len(tasks), 1)
    cols = n_axes if n_axes <= 3 else 2
    rows = -(-n_axes // cols)
    # one task still gets a figure wide enough for its title and legend
    fig = Figure(figsize=(max(4.8 * cols, 6.4), 3.4 * rows + 0.9), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax in axes[len(tasks) :]:
        ax.set_visible(False)
    iterations = np.arange(summary.iterations + 1)
    handles: dict[Row, object] = {}
    markevery = max(1, summary.iterations // 10)
    for ax, task in zip(axes, tasks, strict=False):
        ns = []
        for row in summary.rows:
            stats = convergence_curves(summary, task, row)
            if stats is None:
                continue
            mean, sem, n = stats
            ns.append(n)
            style = row_style(row, summary.models)
            (line,) = ax.plot(
                iterations, mean, color=style.color, marker=style.marker, ls=style.linestyle,
                ms=4.5, lw=1.6, markevery=markevery, label=summary.name(row),
            )  # fmt: skip
            handles.setdefault(row, line)
            low = mean - sem
            if log:
                low = np.where(low > 0, low, mean / 10)
            ax.fill_between(iterations, low, mean + sem, color=style.color, alpha=0.18, lw=0)
        unit = summary.unit(task)
        if log:
            ax.set_yscale("log")
            if ns and unit == "m":
                ax.axhline(0.01, color="0.5", ls=":", lw=1)
                ax.text(summary.iterations, 0.01, "1 cm ", color="0.4", ha="right", va="bottom",
                        fontsize="small")  # fmt: skip
        ax.set_title(_axis_title(summary, task, ns))
        ax.set_xlabel("iteration")
        ax.set_ylabel(f"best cost so far [{unit}]")
        ax.set_xlim(0, summary.iterations)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True, nbins="auto"))
        ax.grid(alpha=0.3)
        if not ns:
            ax.text(0.5, 0.5, "no finished episode yet", ha="center", transform=ax.transAxes)
    if handles:
        ordered = [row for row in summary.rows if row in handles]
        fig.legend(
            [handles[row] for row in ordered], [summary.name(row) for row in ordered],
            loc="outside lower center", ncols=min(len(ordered), 4), fontsize="small",
            frameon=False,
        )  # fmt: skip
    scale = ", log scale" if log else ""
    fig.suptitle(f"Best cost so far (mean over instances, band: ±1 s.e.{scale})")
    return fig


def save_figure(fig: Figure, path: Path, kept: str = "the run's records are unchanged") -> Path:
    """Write `fig` at `path` in the format its suffix names (PNG at `DPI`, PDF, SVG), whole or
    not at all (a full disk or a read-only folder is one StorageError line naming the path and
    that `kept` was kept)."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise storage_error(exc, path, kept) from None
    fmt = path.suffix.lstrip(".").lower() or "png"
    return write_atomically(path, lambda fh: fig.savefig(fh, format=fmt, dpi=DPI), kept=kept)
