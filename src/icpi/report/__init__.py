"""What a run says: its summary, the paper's tables, the convergence plots and the qualitative
figure, read from a run folder (``results.jsonl`` and ``config.json``, written by
:mod:`icpi.experiments`).

>>> from icpi.report import write_report
>>> summary, files, notes = write_report("runs/demo")

One module per job: :mod:`~icpi.report.summary` (episodes, cells and the summary of a run, as
plain data: both the tables and the figures read runs through it),
:mod:`~icpi.report.tables` (Table 1 and Table 2 as markdown, CSV, LaTeX and terminal tables,
and `write_report`), :mod:`~icpi.report.usage` (LLM queries, tokens and cost per method and
model), :mod:`~icpi.report.plot` (the convergence plots), :mod:`~icpi.report.style` (each
method's colour and marker, the figure formats), :mod:`~icpi.report.qualitative` (the paper's
Fig. 4 for one episode), :mod:`~icpi.report.show` (an episode or one proposal as plain text:
``icpi show``), :mod:`~icpi.report.html` (the run as one self-contained web page) and
:mod:`~icpi.report.tracking` (the run logged to MLflow).
"""

from icpi.report.html import write_html
from icpi.report.plot import convergence_plot
from icpi.report.qualitative import FigureError, qualitative_figure
from icpi.report.show import ShowError, show_text
from icpi.report.style import FORMATS, FormatError, check_format, method_style
from icpi.report.summary import (
    LlmUsage,
    Run,
    Summary,
    llm_usage,
    load_run,
    summarise,
    summarise_run,
)
from icpi.report.tables import ReportFiles, rich_tables, write_report
from icpi.report.tracking import Logged, TrackingError, log_to_mlflow
from icpi.report.usage import UsageRow, usage_rows

__all__ = [
    "FORMATS",
    "FigureError",
    "FormatError",
    "LlmUsage",
    "Logged",
    "ReportFiles",
    "Run",
    "ShowError",
    "Summary",
    "TrackingError",
    "UsageRow",
    "check_format",
    "convergence_plot",
    "llm_usage",
    "load_run",
    "log_to_mlflow",
    "method_style",
    "qualitative_figure",
    "rich_tables",
    "show_text",
    "summarise",
    "summarise_run",
    "usage_rows",
    "write_html",
    "write_report",
]
