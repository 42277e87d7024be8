"""What a run says: its summary, the paper's tables, the convergence plots and the qualitative
figure, read from a run folder (``results.jsonl`` and ``config.json``, written by
:mod:`icpi.experiments`).

>>> from icpi.report import write_report
>>> summary, files, notes = write_report("runs/demo")

One module per job: :mod:`~icpi.report.summary` (episodes, cells and the summary of a run, as
plain data: both the tables and the figures read runs through it),
:mod:`~icpi.report.tables` (Table 1 and Table 2 as markdown, CSV, LaTeX and terminal tables,
and `write_report`), :mod:`~icpi.report.usage` (LLM queries, tokens and cost per method and
model), :mod:`~icpi.report.plot` (the convergence plots) and
:mod:`~icpi.report.qualitative` (the paper's Fig. 4 for one episode).
"""

from icpi.report.plot import convergence_plot
from icpi.report.qualitative import FigureError, qualitative_figure
from icpi.report.summary import Run, Summary, load_run, summarise, summarise_run
from icpi.report.tables import ReportFiles, rich_tables, write_report
from icpi.report.usage import UsageRow, usage_rows

__all__ = [
    "FigureError",
    "ReportFiles",
    "Run",
    "Summary",
    "UsageRow",
    "convergence_plot",
    "load_run",
    "qualitative_figure",
    "rich_tables",
    "summarise",
    "summarise_run",
    "usage_rows",
    "write_report",
]
