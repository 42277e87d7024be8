"""The paper's tables from a benchmark run: Table 1 (Sec. 5.1.2) and Table 2 (Sec. 5.2).

Table 1: rows are methods grouped as the paper groups them (baselines | LLM baselines |
ICPI, from the method registry's ``group``), columns are tasks with their cost unit, and a
cell is the final best cost -- the best cost of iterations 0..K -- as "mean (std)" over
instances at 3 decimals (statistics: :mod:`icpi.report.summary`). The lowest mean of a
column as printed is marked (bold; ``*`` in the terminal), ties included. Below each cell, or
in a second table, the number of instances n and what else happened: failed episodes, those
without any result, incomplete ones and LLM fallbacks (proposals whose every model reply was
unusable).

Table 2, printed when the run holds ablation variants -- an ICPI variant other than
``icpi`` (e.g. ``icpi-state-goal``) or ICPI on several models: columns Inputs (the registry's
``inputs``), LLM Model, then one per task; rows are the ICPI variants x models in the
paper's layout: ``icpi`` on the run's other models, then the other variants, and last the
setting of Table 1 (``icpi`` on the run's first model), each block set off by a rule.

Files written into the run folder (or ``--out``): ``table.md``, ``table.csv`` (every cell,
full precision), ``table.tex``; with Table 2 also ``table2.md`` and ``table2.tex``; the
convergence plots ``convergence.png`` and ``convergence_log.png`` (or ``.pdf`` / ``.svg``);
with LLM methods the usage table ``usage.md`` and ``usage.csv`` (queries, cached replies,
tokens and cost per method and model: :mod:`icpi.report.usage`). The LaTeX tables need
``\\usepackage{booktabs}``; counts are kept beside each row as LaTeX comments.
"""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from icpi.errors import storage_error, write_atomically
from icpi.experiments.prices import Price
from icpi.report.summary import (
    GROUP_TITLES,
    Row,
    Summary,
    load_run,
    method_inputs,
    model_label,
    summarise_run,
)

TABLE_MD = "table.md"
TABLE_CSV = "table.csv"
TABLE_TEX = "table.tex"
TABLE2_MD = "table2.md"
TABLE2_TEX = "table2.tex"
USAGE_MD = "usage.md"
USAGE_CSV = "usage.csv"
PLOT_PNG = "convergence.png"
PLOT_LOG_PNG = "convergence_log.png"

#: the ICPI method that Table 2's other rows are compared against (paper Sec. 5.2)
REFERENCE_METHOD = "icpi"

COUNTS_LEGEND = (
    "n: episodes in the mean; failed: a rollout failed and ended the episode (its best "
    "before the failure is in the mean); without result: not even theta_0 succeeded; "
    "incomplete: not finished, not in the mean; LLM fallbacks: proposals whose every model "
    "reply was unusable (malformed or a repeat) and that fell back to a small perturbation."
)


def _name(summary: Summary, row: Row) -> str:
    return summary.name(row)


def _header(summary: Summary, task: str) -> str:
    return f"{task} [{summary.unit(task)}]"


def _caption(summary: Summary) -> str:
    return (
        f"Final best cost after K = {summary.iterations} iterations, mean (std) over "
        "instances (std: ddof = 0), in each task's unit; lower is better; bold: lowest mean "
        "per task." + _starts(summary)
    )


def _starts(summary: Summary) -> str:
    """The caption's sentence on start policies given to the run (``--theta0``), if any."""
    if not summary.starts:
        return ""
    given = "; ".join(
        f"{task} from ({', '.join(f'{v:.3f}' for v in theta)})"
        for task, theta in summary.starts.items()
    )
    return f" Start policy given (--theta0, not the centre of the bounds): {given}."


# ---------------------------------------------------------------------------------- Table 2


@dataclass
class Table2:
    """Table 2's rows in blocks (each block set off by a rule), and their summary."""

    summary: Summary
    blocks: list[list[Row]]

    @property
    def rows(self) -> list[Row]:
        return [row for block in self.blocks for row in block]

    def inputs(self, row: Row) -> str:
        return method_inputs(row[0]) or "-"

    def model(self, row: Row) -> str:
        return model_label(row[1], self.summary.models) if row[1] else "-"

    @property
    def last_row_note(self) -> str:
        """What the last row is: Table 1's setting (``icpi``), or a note that the run has none."""
        if self.rows[-1][0] == REFERENCE_METHOD:
            return "Last row: the setting of Table 1."
        return f"No {REFERENCE_METHOD!r} row in this run: Table 1's setting is not shown."


def table2(summary: Summary) -> Table2 | None:
    """Table 2 of a run, or None when the run holds no ablation variant (only ``icpi`` on
    one model, or no ICPI at all)."""
    rows = [row for group, rows in summary.groups() if group == "icpi" for row in rows]
    if not rows or (len(rows) == 1 and rows[0][0] == REFERENCE_METHOD):
        return None
    primary = summary.primary_model
    reference = [r for r in rows if r[0] == REFERENCE_METHOD]
    setting = [r for r in reference if r[1] == primary] or reference[:1]
    others = [r for r in reference if r not in setting]
    variants = [r for r in rows if r[0] != REFERENCE_METHOD]
    return Table2(summary, [b for b in (others, variants, setting) if b])


# --------------------------------------------------------------------------------- markdown


def _md_row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def _md_cell(summary: Summary, row: Row, task: str, rows: Sequence[Row]) -> str:
    cell = summary.cell(row, task)
    text = cell.text() if cell else "-"
    if cell is not None and row in summary.best_rows(task, rows):
        text = f"**{text}**"
    return text


def _md_counts(summary: Summary, rows: Sequence[Row], labels: Sequence[str]) -> list[str]:
    lines = [_md_row(["", *summary.tasks]), "|" + "---|" * (len(summary.tasks) + 1)]
    for row, label in zip(rows, labels, strict=True):
        counts = [
            summary.cells[(row, t)].counts() if (row, t) in summary.cells else "-"
            for t in summary.tasks
        ]
        lines.append(_md_row([label, *counts]))
    return lines


def markdown_table(summary: Summary) -> str:
    """Table 1 as markdown (group in the first column, best mean of each column in bold),
    then the counts of every cell."""
    header = ["Group", "Method", *(_header(summary, t) for t in summary.tasks)]
    lines = [_md_row(header), "|" + "---|" * len(header)]
    for group, rows in summary.groups():
        for i, row in enumerate(rows):
            cells = [_md_cell(summary, row, t, summary.rows) for t in summary.tasks]
            lines.append(
                _md_row([GROUP_TITLES[group] if i == 0 else "", _name(summary, row), *cells])
            )
    lines += ["", _caption(summary), ""]
    lines += _md_counts(summary, summary.rows, [_name(summary, r) for r in summary.rows])
    lines += ["", COUNTS_LEGEND]
    return "\n".join(lines) + "\n"


def markdown_table2(table: Table2) -> str:
    """Table 2 as markdown: Inputs, LLM Model, one column per task; blocks as in the paper."""
    summary = table.summary
    header = ["Inputs", "LLM Model", *(_header(summary, t) for t in summary.tasks)]
    lines = [_md_row(header), "|" + "---|" * len(header)]
    for row in table.rows:
        cells = [_md_cell(summary, row, t, table.rows) for t in summary.tasks]
        lines.append(_md_row([table.inputs(row), table.model(row), *cells]))
    lines += [
        "",
        f"ICPI ablations: {_caption(summary)} {table.last_row_note}",
        "",
    ]
    lines += _md_counts(summary, table.rows, [_name(summary, r) for r in table.rows])
    lines += ["", COUNTS_LEGEND]
    return "\n".join(lines) + "\n"


# -------------------------------------------------------------------------------------- CSV


def csv_table(summary: Summary) -> str:
    """One CSV row per (method, model, task) with the statistics and counts."""
    table = table2(summary)
    in_table2 = set(table.rows) if table else set()
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(
        ["method", "display_name", "group", "inputs", "model", "task", "unit", "mean", "std",
         "n", "failed", "no_result", "incomplete", "llm_proposals", "llm_fallbacks",
         "best_in_task", "best_in_table2", "iterations"]
    )  # fmt: skip
    groups = {row: group for group, rows in summary.groups() for row in rows}
    for row in summary.rows:
        for task in summary.tasks:
            cell = summary.cell(row, task)
            if cell is None:
                continue
            writer.writerow(
                [
                    row[0],
                    _name(summary, row),
                    groups[row],
                    method_inputs(row[0]) or "",
                    row[1] or "",
                    task,
                    summary.unit(task),
                    "" if cell.mean is None else f"{cell.mean:.6g}",
                    "" if cell.std is None else f"{cell.std:.6g}",
                    cell.n,
                    cell.failed,
                    cell.no_result,
                    cell.incomplete,
                    cell.llm_proposals,
                    cell.fallbacks,
                    row in summary.best_rows(task),
                    row in in_table2 and row in summary.best_rows(task, table.rows),
                    summary.iterations,
                ]
            )
    return buffer.getvalue()


# ------------------------------------------------------------------------------------ LaTeX

_LATEX_SPECIALS = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
}
_GREEK = {
    "alpha", "beta", "gamma", "delta", "epsilon", "theta", "lambda", "mu", "pi", "rho",
    "sigma", "tau", "phi", "psi", "omega",
}  # fmt: skip
_SYMBOL = re.compile(r"^([A-Za-z]+)(?:_([A-Za-z0-9]+))?$")


def latex_escape(text: str) -> str:
    """`text` with LaTeX's special characters escaped, for use in text mode."""
    return "".join(_LATEX_SPECIALS.get(c, c) for c in text)


def latex_inputs(text: str) -> str:
    """Table 2's Inputs in math mode: "theta, s_t, tau_g" -> "$\\theta, s_t, \\tau_g$";
    anything that is not a list of symbols (name, optional _subscript) is escaped text."""
    symbols = []
    for token in (t.strip() for t in text.split(",")):
        match = _SYMBOL.match(token)
        if match is None:
            return latex_escape(text)
        base, sub = match.groups()
        base = f"\\{base}" if base in _GREEK else base
        if sub is not None:
            sub = f"\\{sub}" if sub in _GREEK else sub
            base += f"_{sub}" if len(sub) == 1 else f"_{{{sub}}}"
        symbols.append(base)
    return "$" + ", ".join(symbols) + "$"


def _tex_name(summary: Summary, row: Row) -> str:
    label, inputs, model = summary.name_parts(row)
    text = latex_escape(label)
    if inputs is not None:
        text += f" [{latex_inputs(inputs)}]"
    return text + (f" ({latex_escape(model)})" if model else "")


def _tex_cell(summary: Summary, row: Row, task: str, rows: Sequence[Row]) -> str:
    cell = summary.cell(row, task)
    text = cell.text() if cell else "-"
    if cell is not None and row in summary.best_rows(task, rows):
        text = rf"\textbf{{{text}}}"
    return text


def _tex_task(summary: Summary, task: str) -> str:
    return rf"\texttt{{{latex_escape(task)}}} ({latex_escape(summary.unit(task))})"


def _tex_counts(summary: Summary, row: Row) -> str:
    counts = [
        f"{t}: {summary.cells[(row, t)].counts()}" if (row, t) in summary.cells else f"{t}: -"
        for t in summary.tasks
    ]
    return "    % " + "; ".join(counts)


def _tex_table(
    summary: Summary,
    columns: str,
    header: Sequence[str],
    blocks: Sequence[Sequence[Row]],
    lead: Any,
    rows: Sequence[Row],
    caption: str,
    label: str,
) -> str:
    lines = [
        "% generated by `icpi report`; needs \\usepackage{booktabs}",
        r"\begin{table}",
        r"  \centering",
        rf"  \begin{{tabular}}{{{columns}}}",
        r"    \toprule",
        "    " + " & ".join(header) + r" \\",
    ]
    for block in blocks:
        lines.append(r"    \midrule")
        for row in block:
            cells = [_tex_cell(summary, row, t, rows) for t in summary.tasks]
            lines.append("    " + " & ".join([*lead(row), *cells]) + r" \\")
            lines.append(_tex_counts(summary, row))
    lines += [
        r"    \bottomrule",
        r"  \end{tabular}",
        rf"  \caption{{{caption}}}",
        rf"  \label{{{label}}}",
        r"\end{table}",
    ]
    return "\n".join(lines) + "\n"


def _tex_caption(summary: Summary, rows: Sequence[Row]) -> str:
    ns = sorted({c.n for (row, _), c in summary.cells.items() if row in rows})
    n = str(ns[0]) if len(ns) == 1 else f"{ns[0]}--{ns[-1]}"
    return (
        rf"Final best-policy cost $C_\tau$ after $K = {summary.iterations}$ iterations, mean "
        rf"(std) over {n} instance{'' if n == '1' else 's'} ($\downarrow$); bold: lowest mean "
        "per task." + _starts(summary).replace("--theta0", "\\texttt{-{}-theta0}")
    )


def latex_table(summary: Summary) -> str:
    """Table 1 as a booktabs LaTeX table in the paper's layout: one rule between groups."""
    header = ["Method", *(_tex_task(summary, t) for t in summary.tasks)]
    return _tex_table(
        summary,
        columns="l" + "c" * len(summary.tasks),
        header=header,
        blocks=[rows for _, rows in summary.groups()],
        lead=lambda row: [_tex_name(summary, row)],
        rows=summary.rows,
        caption=_tex_caption(summary, summary.rows),
        label="tab:icpi-final-cost",
    )


def latex_table2(table: Table2) -> str:
    """Table 2 as a booktabs LaTeX table: Inputs, LLM Model, one column per task."""
    summary = table.summary
    header = ["Inputs", "LLM Model", *(_tex_task(summary, t) for t in summary.tasks)]
    return _tex_table(
        summary,
        columns="ll" + "c" * len(summary.tasks),
        header=header,
        blocks=table.blocks,
        lead=lambda row: [
            latex_inputs(table.inputs(row)),
            rf"\texttt{{{latex_escape(table.model(row))}}}",
        ],
        rows=table.rows,
        caption="ICPI ablations. "
        + _tex_caption(summary, table.rows)
        + " "
        + latex_escape(table.last_row_note),
        label="tab:icpi-ablations",
    )


# --------------------------------------------------------------------------------- terminal


def _rich_cell(summary: Summary, row: Row, task: str, rows: Sequence[Row]) -> str:
    cell = summary.cell(row, task)
    if cell is None:
        return "-"
    text = cell.text()
    if row in summary.best_rows(task, rows):
        text = f"[bold]{text} *[/bold]"
    return f"{text}\n[dim]{cell.counts()}[/dim]"


def rich_table(summary: Summary) -> Any:
    """Table 1 for the terminal: groups set off by rules, best mean per task in bold with a
    '*', counts below each cell."""
    from rich.markup import escape
    from rich.table import Table

    table = Table(
        title=f"Table 1: final best cost after {summary.iterations} iterations, mean (std) "
        "(lower is better)"
    )
    table.add_column("Method", no_wrap=True)
    for task in summary.tasks:
        table.add_column(escape(_header(summary, task)), justify="right")
    for _, rows in summary.groups():
        for i, row in enumerate(rows):
            cells = [_rich_cell(summary, row, t, summary.rows) for t in summary.tasks]
            table.add_row(escape(_name(summary, row)), *cells, end_section=i == len(rows) - 1)
    return table


def rich_table2(table2_: Table2) -> Any:
    """Table 2 for the terminal."""
    from rich.markup import escape
    from rich.table import Table

    summary = table2_.summary
    table = Table(title=f"Table 2: ICPI ablations. {table2_.last_row_note}")
    table.add_column("Inputs", no_wrap=True)
    table.add_column("LLM Model")
    for task in summary.tasks:
        table.add_column(escape(_header(summary, task)), justify="right")
    for block in table2_.blocks:
        for i, row in enumerate(block):
            cells = [_rich_cell(summary, row, t, table2_.rows) for t in summary.tasks]
            lead = [escape(table2_.inputs(row)), escape(table2_.model(row))]
            table.add_row(*lead, *cells, end_section=i == len(block) - 1)
    return table


def rich_tables(summary: Summary) -> list[Any]:
    """Table 1, Table 2 when the run holds ablation variants, and the LLM usage table when it
    holds LLM methods (`write_report` fills ``summary.usage``)."""
    from icpi.report.usage import rich_usage

    tables = [rich_table(summary)]
    second = table2(summary)
    if second is not None:
        tables.append(rich_table2(second))
    if summary.usage:
        tables.append(rich_usage(summary.usage))
    return tables


# ---------------------------------------------------------------------------------- writing


@dataclass
class ReportFiles:
    markdown: Path
    csv: Path
    latex: Path
    plot: Path
    plot_log: Path
    markdown2: Path | None = None
    latex2: Path | None = None
    usage_markdown: Path | None = None
    usage_csv: Path | None = None

    def all(self) -> list[Path]:
        files = [self.markdown, self.csv, self.latex, self.markdown2, self.latex2]
        files += [self.usage_markdown, self.usage_csv]
        return [f for f in [*files, self.plot, self.plot_log] if f is not None]


def write_report(
    results: str | Path,
    out: str | Path | None = None,
    prices: Mapping[str, Price] | None = None,
    *,
    fmt: str = "png",
) -> tuple[Summary, ReportFiles, list[str]]:
    """Summarise a run and save its tables and convergence plots into its folder (or `out`);
    `fmt` is the plots' format ("png", "pdf" or "svg"); with LLM methods also the usage table
    (`icpi.report.usage`: queries, tokens and the cost at `prices`, dollars per million tokens
    by model).

    Returns the summary, the file paths and notes (warnings) for the user.
    """
    from icpi.report.plot import convergence_plot
    from icpi.report.style import check_format

    fmt = check_format(fmt)
    from icpi.report.usage import usage_csv, usage_markdown, usage_notes, usage_rows

    run = load_run(results)
    summary = summarise_run(run)
    summary.usage = usage_rows(run.records, prices)
    notes = run.notes + usage_notes(summary.usage)
    target = Path(out) if out is not None else run.folder
    kept = "the run's records are unchanged; the report's other files may be from before"
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise storage_error(exc, target, kept) from None
    files = ReportFiles(
        markdown=target / TABLE_MD,
        csv=target / TABLE_CSV,
        latex=target / TABLE_TEX,
        plot=(target / PLOT_PNG).with_suffix("." + fmt),
        plot_log=(target / PLOT_LOG_PNG).with_suffix("." + fmt),
    )
    write_atomically(files.markdown, markdown_table(summary), kept=kept)
    write_atomically(files.csv, csv_table(summary), kept=kept)
    write_atomically(files.latex, latex_table(summary), kept=kept)
    second = table2(summary)
    if second is not None:
        files.markdown2, files.latex2 = target / TABLE2_MD, target / TABLE2_TEX
        write_atomically(files.markdown2, markdown_table2(second), kept=kept)
        write_atomically(files.latex2, latex_table2(second), kept=kept)
    else:  # a report of the same folder from before must not leave a stale Table 2 behind
        for stale in (target / TABLE2_MD, target / TABLE2_TEX):
            try:
                stale.unlink(missing_ok=True)
            except OSError as exc:
                raise storage_error(exc, stale, kept) from None
    if summary.usage:
        files.usage_markdown, files.usage_csv = target / USAGE_MD, target / USAGE_CSV
        write_atomically(files.usage_markdown, usage_markdown(summary.usage), kept=kept)
        write_atomically(files.usage_csv, usage_csv(summary.usage), kept=kept)
    convergence_plot(summary, files.plot)
    convergence_plot(summary, files.plot_log, log=True)
    incomplete = sum(e.status == "incomplete" for e in summary.episodes)
    if incomplete:
        notes.append(
            f"{incomplete} episode(s) are incomplete (the run has not finished): they are "
            "counted, not averaged; resume the run to complete them"
        )
    return summary, files, notes
