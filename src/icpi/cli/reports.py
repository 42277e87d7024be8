"""Commands that read a run: ``icpi report`` (Tables 1 and 2, LLM usage, plots, report.html,
MLflow), ``icpi show`` (one episode as text) and ``icpi figure qualitative`` (the paper's
Fig. 4)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from icpi.cli.console import (
    console,
    fail,
    progress_status,
    say,
    user_errors,
)
from icpi.cli.options import (
    EpisodeModel,
    FigureFormat,
    FigureFrames,
    FigureOut,
    Html,
    Mlflow,
    Opt,
    Prices,
    PricesFile,
    ReportOut,
    RunResults,
    Videos,
)

if TYPE_CHECKING:
    from icpi.report import ReportFiles, Summary


def report_command(
    results: RunResults,
    out: ReportOut = None,
    price: Prices = None,
    prices: PricesFile = None,
    fmt: FigureFormat = "png",
    html: Html = False,
    videos: Videos = False,
    mlflow: Mlflow = None,
) -> None:
    """Print Table 1 (final best cost, mean (std)), Table 2 when the run holds ICPI
    ablations, and the LLM queries, tokens and cost per method and model; save them
    (markdown, CSV, LaTeX) with the convergence plots; with --html a browsable report.html,
    with --mlflow a tracked MLflow run."""
    from icpi.experiments import gather_prices
    from icpi.report import check_format, write_report

    with user_errors():
        check_format(fmt)
        if videos and not html:
            raise fail("--videos renders the videos of report.html: give --html too")
        costs = gather_prices(price or (), prices)
        summary, files, notes = write_report(results, out, costs, fmt=fmt)
        print_report(summary, files, notes)
        extras(results, out, html=html, videos=videos, mlflow=mlflow)


def extras(results: Path, out: Path | None, *, html: bool, videos: bool,
           mlflow: str | None) -> None:  # fmt: skip
    """report.html and the MLflow run of a report, when asked for."""
    from icpi import report

    if html:
        with progress_status("writing report.html") as status:
            page = report.write_html(results, out, videos=videos, progress=status)
        say(f"report: {page}")
    if mlflow is not None:
        with console.status("logging to MLflow ..."):
            logged = report.log_to_mlflow(results, mlflow, out=out)
        say(logged.summary)


def print_report(summary: Summary, files: ReportFiles, notes: list[str]) -> None:
    """Print the tables of a written report, its notes, how the LLM was answered and the
    files it saved."""
    from icpi.report import rich_tables

    for table in rich_tables(summary):
        console.print(table)
    for note in notes:
        say(note, prefix="note: ", err=True)
    if summary.llm.proposals:
        say(summary.llm.text())
    say("saved: " + ", ".join(str(f) for f in files.all()))


def print_results(folder: Path, prices: dict | None = None) -> None:
    """Where a finished run's records are, and its report (costs at `prices`)."""
    from icpi.report import write_report

    say(f"results: {folder / 'results.jsonl'}")
    print_report(*write_report(folder, prices=prices))


def show_command(
    results: RunResults,
    task: Annotated[
        str | None, Opt("--task", "-t", help="Task of the episode (default: the run's only one).")
    ] = None,
    method: Annotated[
        str | None,
        Opt(
            "--method",
            "-m",
            help="Method of the episode (default: the run's only one on the task).",
        ),
    ] = None,
    instance: Annotated[
        int | None, Opt(help="Instance (seed) of the episode (default: the only one).")
    ] = None,
    iteration: Annotated[
        int | None,
        Opt(
            help="Show this proposal in full: prompt, every "
            "reply, parse result, outcome (default: the episode's iteration table)."
        ),
    ] = None,
    model: EpisodeModel = None,
) -> None:
    """What one episode did, as plain text: its iterations, or one proposal in full (the
    exact prompt with ICPI's examples and their distances, every reply, the outcome)."""
    from icpi.experiments import check_count
    from icpi.report import show_text

    with user_errors():
        if instance is not None:
            check_count("--instance", instance, 0)
        if iteration is not None:
            check_count("--iteration", iteration, 0)
        text = show_text(results, task=task, method=method, instance=instance, model=model,
                    iteration=iteration, emphasis=lambda s: typer.style(s, bold=True))  # fmt: skip
    typer.echo(text, nl=False)  # plain text; styles only on a terminal (click strips them)


def figure_qualitative_command(
    results: RunResults,
    task: Annotated[str, Opt("--task", "-t", help="Task of the episode.")],
    instance: Annotated[int, Opt(help="Instance (seed) of the episode.")],
    method: Annotated[str, Opt("--method", "-m", help="Method of the episode.")] = "icpi",
    model: EpisodeModel = None,
    out: FigureOut = None,
    frames: FigureFrames = 4,
    fmt: Annotated[
        str | None,
        Opt("--format", help="png | pdf | svg (default: the suffix of --out, else png)."),
    ] = None,
) -> None:
    """Every iteration of one episode in one picture (state paths coloured by iteration, the
    goal, the best marked) beside rendered frames of its first and best rollouts."""
    from icpi.experiments import check_count
    from icpi.report import qualitative_figure

    with user_errors():
        check_count("--frames", frames, 0)
        check_count("--instance", instance, 0)
        kwargs = {"frames": None} if frames == 0 else {"n_frames": frames}
        with console.status(f"re-executing {method} on {task}, instance {instance} ..."):
            path = qualitative_figure(
                results, task=task, instance=instance, method=method, model=model, out=out,
                fmt=fmt, **kwargs,
            )  # fmt: skip
    say(f"figure: {path}")
