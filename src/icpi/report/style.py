"""How every figure draws a method: one colour and one marker per method, the same in every
figure and every run, and the figure file formats.

A method's colour and marker come from its registration (``icpi.methods.register(...,
color=, marker=)``; the built-in methods use the Okabe-Ito colour-blind-safe palette). A
method that gives none, or that this process does not register (a run read elsewhere), gets
them from a hash of its name (CRC-32, not Python's salted ``hash``), so it too is drawn alike
in every run, whatever the other methods of the run are. Several models of one LLM method
share its colour and marker and differ by line style, in the run's model order.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from pathlib import Path

from icpi.errors import InputError
from icpi.report.summary import Row, method_spec

#: colours for methods that name none: matplotlib's tab10 without the grey (random
#: shooting's) and the colours closest to the built-ins'
SPARE_COLORS = ("#1f77b4", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf")
SPARE_MARKERS = ("o", "s", "^", "v", "D", "P", "X", "p", "h")
#: line styles of a method's models, in the run's model order
MODEL_LINESTYLES = ("-", "--", ":", "-.")

#: the file formats figures are written in (matplotlib's backends for each)
FORMATS = ("png", "pdf", "svg")


class FormatError(InputError):
    """A figure format that is not one of `FORMATS`."""


@dataclass(frozen=True)
class LineStyle:
    """What a row's line looks like."""

    color: str
    marker: str
    linestyle: str = "-"


def _pick(name: str, choices: tuple[str, ...]) -> str:
    return choices[zlib.crc32(name.encode("utf-8")) % len(choices)]


def method_style(method: str) -> LineStyle:
    """The registered colour and marker of `method`, else ones picked from its name."""
    entry = method_spec(method)
    color = entry.color if entry is not None and entry.color else _pick(method, SPARE_COLORS)
    marker = entry.marker if entry is not None and entry.marker else _pick(method, SPARE_MARKERS)
    return LineStyle(color=color, marker=marker)


def row_style(row: Row, models: list[str] | tuple[str, ...] = ()) -> LineStyle:
    """The style of a (method, model) row: the method's colour and marker; the line style of
    the model's place in `models` (solid for the first, or for a method without a model)."""
    base = method_style(row[0])
    model = row[1]
    rank = list(models).index(model) if model in models else 0
    return LineStyle(base.color, base.marker, MODEL_LINESTYLES[rank % len(MODEL_LINESTYLES)])


def check_format(fmt: str) -> str:
    """`fmt` ("png", "pdf", "svg", any case, with or without a dot) or FormatError."""
    value = str(fmt).strip().lower().lstrip(".")
    if value not in FORMATS:
        raise FormatError(f"figure format {fmt!r} is not one of {', '.join(FORMATS)}")
    return value


def figure_path(path: str | Path, fmt: str | None = None) -> Path:
    """`path` with the suffix of `fmt`; with `fmt` None, `path` as it is when its suffix is
    a known format (else FormatError naming it)."""
    path = Path(path)
    if fmt is None:
        if path.suffix.lower().lstrip(".") not in FORMATS:
            raise FormatError(
                f"cannot write {str(path)!r}: a figure's file name ends in "
                + ", ".join(f".{f}" for f in FORMATS)
            )
        return path
    return path.with_suffix("." + check_format(fmt))
