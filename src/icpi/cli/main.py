"""The `icpi` application: its command groups, ``--version``, and the console script."""

from __future__ import annotations

import sys
import warnings
from typing import Annotated

import typer

from icpi.cli import cache, catalog, datasets, reports, runs
from icpi.cli.console import show_warning
from icpi.cli.options import Opt

app = typer.Typer(
    help="In-context policy improvement (CoRL 2025): tasks, benchmarks, reports, datasets.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
dataset_app = typer.Typer(help="Build and inspect policy-improvement datasets.")
figure_app = typer.Typer(help="Figures of recorded runs (the paper's Fig. 4).")
cache_app = typer.Typer(
    help="The response cache of the language models (see docs/language-models.md)."
)
for name, group in (("dataset", dataset_app), ("figure", figure_app), ("cache", cache_app)):
    app.add_typer(group, name=name, no_args_is_help=True)
#: every command, in the order `icpi --help` lists them
COMMANDS = (
    (app, "tasks", catalog.tasks_command),
    (app, "methods", catalog.methods_command),
    (app, "benchmark", runs.benchmark_command),
    (app, "report", reports.report_command),
    (app, "repair", runs.repair_command),
    (figure_app, "qualitative", reports.figure_qualitative_command),
    (app, "show", reports.show_command),
    (app, "render", catalog.render_command),
    (dataset_app, "build", datasets.dataset_build_command),
    (dataset_app, "show", datasets.dataset_show_command),
    (app, "improve", runs.improve_command),
    (dataset_app, "collect", datasets.dataset_collect_command),
    (cache_app, "info", cache.cache_info_command),
    (cache_app, "clear", cache.cache_clear_command),
)
for group, name, command in COMMANDS:
    group.command(name)(command)


def _print_version(value: bool) -> None:
    if value:
        from importlib.metadata import version

        typer.echo(f"icpi {version('icpi')}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[bool, Opt("--version", is_eager=True, callback=_print_version,
                                 help="Print icpi's version and exit.")] = False,
) -> None:  # fmt: skip
    """In-context policy improvement (CoRL 2025): tasks, benchmarks, reports, datasets."""
    warnings.showwarning = show_warning


#: options whose value may be left out on the command line, and what they then mean
OPTIONAL_VALUES = {"--ray": "local", "--check": "all", "--mlflow": "mlruns"}


def with_optional_values(args: list[str]) -> list[str]:
    """`args` with the value of each option of `OPTIONAL_VALUES` that lacks one filled in
    (``--ray`` alone, or followed by another option, is ``--ray local``; ``--mlflow`` alone is
    ``--mlflow mlruns``)."""
    filled: list[str] = []
    for i, arg in enumerate(args):
        filled.append(arg)
        if arg == "--":
            return filled + args[i + 1 :]
        if arg in OPTIONAL_VALUES and (i + 1 == len(args) or args[i + 1].startswith("-")):
            filled.append(OPTIONAL_VALUES[arg])
    return filled


def entry_point() -> None:
    """The `icpi` console script."""
    app(args=with_optional_values(sys.argv[1:]), prog_name="icpi")
