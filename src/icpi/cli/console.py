"""How the `icpi` command speaks: one-line messages and errors, tables, status lines, icpi's
own errors as exit code 1 (never a traceback), and a run's stops as their message and exit
status."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

import typer
from rich.console import Console
from rich.table import Table

if TYPE_CHECKING:
    from icpi.experiments import StopNotice, TaskPlan, UnfinishedPolicy

console = Console()
err_console = Console(stderr=True)


def show_warning(message: Warning | str, *args: object, **kwargs: object) -> None:
    """Warnings (a cut-off results line, a MuJoCo warning) as one readable line."""
    say(str(message), prefix="[yellow]warning:[/yellow] ", err=True)


def say(message: str, *, prefix: str = "", err: bool = False, style: str | None = None) -> None:
    """Print `message` as one line (every line break, any Unicode one, becomes a space), never
    wrapped whatever the terminal width, and never read as rich markup (a message may hold
    "[...]"); `prefix` may hold markup."""
    from rich.markup import escape

    one_line = " ".join(part.strip() for part in str(message).splitlines() if part.strip())
    target = err_console if err else console
    target.print(prefix + escape(one_line), markup=True, highlight=False, soft_wrap=True,
                 style=style)  # fmt: skip


def fail(message: str, code: int = 1) -> typer.Exit:
    """Print `message` as one error line (never wrapped, whatever the terminal width)."""
    say(message, prefix="[bold red]error:[/bold red] ", err=True)
    return typer.Exit(code)


@contextmanager
def user_errors() -> Iterator[None]:
    """Turn icpi's own errors (`IcpiError`) into one message and exit code 1; anything else
    is a bug and keeps its traceback."""
    from icpi.errors import IcpiError

    try:
        yield
    except IcpiError as exc:
        raise fail(str(exc)) from None


@contextmanager
def reported_stops(notice: StopNotice, started: float | None = None) -> Iterator[None]:
    """A run that stops part-way (`icpi.experiments.stops`): its message and exit status.
    SIGINT, SIGTERM and SIGHUP stop it alike (`icpi.tasks.handle_signals`)."""
    from icpi.tasks import handle_signals

    try:
        with handle_signals():
            yield
    except BaseException as exc:
        stop = notice.stopped(exc, None if started is None else time.perf_counter() - started)
        if stop is None:
            raise
        try:
            if stop.is_error:
                raise fail(stop.message) from None
            say(stop.message, err=stop.to_stderr)
        except OSError:  # the terminal is gone (SIGHUP): the exit status says it
            pass
        raise typer.Exit(stop.exit_code) from None


def renamed(old: str, new: str, old_value: object, value: object) -> object:
    """The value of option `new`, or of its first-release spelling `old` (with a note that
    names the new one); both at once are refused."""
    if old_value is None:
        return value
    if value not in (None, 0) and value != old_value:
        raise fail(f"{old} is the old spelling of {new}: give only {new}", code=2)
    say(f"{old} is now {new}; the old spelling goes in the next release", prefix="note: ",
        err=True)  # fmt: skip
    return old_value


def unfinished_choice(reexecute: bool, skip: bool) -> UnfinishedPolicy:
    """What to do with a real system's unfinished calls: the flags, else ask on a terminal,
    else refuse (naming the flags)."""
    from icpi.experiments import unfinished_policy

    ask = _ask_unfinished if sys.stdin.isatty() and sys.stdout.isatty() else None
    return unfinished_policy(reexecute, skip, ask)


def _ask_unfinished(question: str) -> str:
    import click

    say(question, prefix="[bold yellow]unfinished call:[/bold yellow] ")
    return typer.prompt("r / s / q", type=click.Choice(["r", "s", "q"]), show_choices=False)


def split_values(values: list[str] | None) -> list[str] | None:
    """`--method a,b --method c` -> [a, b, c] (also `--task`); None stays None."""
    if values is None:
        return None
    return [v.strip() for value in values for v in value.split(",") if v.strip()]


def print_table(title: str, columns: Iterable[str], rows: Iterable[Iterable[str]], **kw) -> None:
    """A rich table of `rows` under `columns` (`kw`: `rich.table.Table`'s options). Nothing is
    cut short in a narrow terminal: the first column (the names one types) stays on one line,
    the others wrap."""
    table = Table(title=title, **kw)
    for i, column in enumerate(columns):
        table.add_column(column, no_wrap=i == 0, overflow="fold")
    for row in rows:
        table.add_row(*row)
    console.print(table)


def load_models(plans: list[TaskPlan]) -> None:
    """Load the models the plans' methods query in this process now, each under a status."""
    from icpi.experiments import models_in_use

    for lazy in models_in_use(plans):
        with console.status(f"loading model {lazy.spec} ..."):
            lazy.load()


@contextmanager
def progress_status(label: str) -> Iterator[Callable[[str], None]]:
    """A status line that `update(text)` rewrites (videos take a while)."""
    with console.status(label + " ...") as status:
        yield lambda text: status.update(f"{label}: {text}")
