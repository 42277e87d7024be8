"""The `icpi` command line: tasks, methods, benchmark, report, dataset build/show, render.

    icpi tasks
    icpi methods            # the registered methods; `icpi methods icpi`: its options
    icpi benchmark --preset quickstart
    icpi benchmark --task slide --task slide-gc --instances 10 --iterations 20 \
        --method icpi,knn-5 --model openai:gpt-4o@https://api.openai.com/v1 --out runs/a
    icpi benchmark --out runs/a          # resume an interrupted run with its own settings
    icpi report runs/a
    icpi dataset build --task slide
    icpi render --task slide --instance 0 --theta 0.0,0.3,0.6 --out push.mp4

A thin shell over the package fronts (`icpi.experiments`, `icpi.report`, `icpi.tasks`,
`icpi.data`, `icpi.methods`, `icpi.llm`). Bad input is one message naming the value and what
is accepted, with exit code 1 (2 for malformed options), never a traceback.
"""

from __future__ import annotations

import sys
import time
import warnings
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console
from rich.table import Table

if TYPE_CHECKING:
    from icpi.experiments import BenchmarkSettings, StopNotice, TaskPlan
    from icpi.report import ReportFiles, Summary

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
console = Console()
err_console = Console(stderr=True)


def _flags_show_no_value() -> None:
    """typer prints every option's type in the help, ``<bool>`` for flags too, as though
    ``--dry-run true`` were accepted; a flag takes no value, so its help shows none."""
    from typer.core import TyperOption

    shown = TyperOption.display_type_rich
    if getattr(shown, "icpi_flags", False):
        return

    def display_type_rich(self: TyperOption, ctx: typer.Context) -> str | None:
        return None if self.is_flag else shown(self, ctx)

    display_type_rich.icpi_flags = True  # type: ignore[attr-defined]
    TyperOption.display_type_rich = display_type_rich  # type: ignore[method-assign]


_flags_show_no_value()

# Every option, declared once (its help is what `--help` prints), one or two lines each.
# fmt: off
Opt, Arg = typer.Option, typer.Argument
# shared
RunFolder = Annotated[Path | None, Opt(help="Run folder (default: a new ./runs/<timestamp>); "
    "reuse it to resume.")]
ExecutorTimeout = Annotated[float | None, Opt(help="Seconds an executor command may take per "
    "rollout (default 120).")]
RunResults = Annotated[Path, Arg(help="A run folder or its results.jsonl.")]
CacheDir = Annotated[Path | None, Opt(help="Cache directory (default: $ICPI_CACHE_DIR or the user "
    "cache directory).")]
# tasks
TaskCheck = Annotated[str | None, Opt("--check", metavar="[NAME]", help="Check tasks against the "
    "task interface (NAME, comma-separated, or every task when no NAME is given): every missing "
    "or malformed piece in one report; exit status 1 if a task has an error or is incomplete.")]
# benchmark
Tasks = Annotated[list[str] | None, Opt("--task", "-t", help="Tasks to run, comma-separated or "
    "repeated: a name (built in, or an installed plugin's), or MODULE:NAME for a module on the "
    "path.")]
Instances = Annotated[int | None, Opt(help="Held-out instances N, seeds S..S+N-1 (default 3, or "
    "the preset's).")]
Iterations = Annotated[int | None, Opt(help="Iterations K after theta_0 (default 10, or the "
    "preset's).")]
Methods = Annotated[list[str] | None, Opt("--method", "-m", help="Methods to run, comma-separated "
    "or repeated (default: all).")]
Models = Annotated[list[str] | None, Opt(help="LLM spec: embedded (default) | openai:MODEL "
    "(chat) | openai:MODEL@URL | openai-text:MODEL[@URL] (raw completion). Repeat it to run "
    "every LLM method once per model on the same instances.")]
MethodOptions = Annotated[list[str] | None, Opt(help="Method option NAME=VALUE (every method that "
    "has it) or METHOD:NAME=VALUE, read by the option's type; `icpi methods NAME` lists them "
    "(repeatable).")]
Preset = Annotated[str | None, Opt(help="quickstart | paper | ablations; other options override "
    "it.")]
StartPolicies = Annotated[list[str] | None, Opt("--theta0", metavar="[TASK=]V1,V2,V3", help="The "
    "start policy of every episode (iteration 0), for every task of the run or for TASK "
    "(repeatable; default: each task's theta_0, the centre of its bounds; `icpi tasks`). "
    "Recorded in config.json.")]
Datasets = Annotated[list[Path] | None, Opt(help="Dataset file to use for the task it was built "
    "for (repeatable).")]
DryRun = Annotated[bool, Opt("--dry-run", help="Print the rollouts, LLM queries, tokens, cost "
    "and estimated time; run nothing.")]
Workers = Annotated[int, Opt(help="Episodes at once in N worker processes (with --ray: N CPUs of "
    "a local instance, N episodes at once).")]
Ray = Annotated[str | None, Opt(metavar="[ADDRESS]", help="Run episodes as Ray tasks: on the "
    "cluster at ADDRESS (auto, HOST:PORT, ray://HOST:PORT), or on a local Ray instance when no "
    "ADDRESS is given. Needs pip install 'icpi\\[ray]'.")]
Concurrency = Annotated[int, Opt(help="Episodes at once in threads of this process, for endpoint "
    "models (each episode stays sequential).")]
Constrain = Annotated[str | None, Opt(help="Grammar-constrained LLM replies: auto (embedded "
    "model, llama.cpp and vLLM servers; default) | on (refuse a server that cannot) | off.")]
Cache = Annotated[Path | None, Opt(help="Response cache directory (default: $ICPI_CACHE_DIR or "
    "~/.cache/icpi).")]
NoCache = Annotated[bool, Opt("--no-cache", help="Ask the model every time; store no reply.")]
RequestTimeout = Annotated[float | None, Opt(help="Seconds an endpoint request may take before it "
    "is retried (60).")]
RequestRetries = Annotated[int | None, Opt(help="Retries of a failed endpoint request, with "
    "backoff (4).")]
System = Annotated[str | None, Opt(help="System message chat models get before every prompt "
    "(default: none; the prompt is one user message). Recorded in config.json.")]
OmitParams = Annotated[list[str] | None, Opt("--omit-param", help="A request parameter never "
    "sent (temperature, top_p, seed, stop, max_tokens, max_completion_tokens), for models that "
    "refuse it; recorded in config.json (repeatable).")]
Prices = Annotated[list[str] | None, Opt("--price", help="MODEL=IN,OUT: US dollars per million "
    "input and output tokens, e.g. gpt-4o=2.50,10.00, for the cost in the report and the dry "
    "run (repeatable; no price is built in).")]
PricesFile = Annotated[Path | None, Opt("--prices", help="A .toml or .json file of prices: "
    "[MODEL] input = IN, output = OUT (dollars per million tokens).")]
QueryLatency = Annotated[float | None, Opt(help="--dry-run: seconds one endpoint query takes "
    "(default 1.5, a guess).")]
ExecutorCommand = Annotated[str | None, Opt("--executor", help="Real tasks (roll-gc-real, "
    'or your own RealTask): "COMMAND" that executes a rollout, or manual.')]
# the spellings of the first release, kept for one more (hidden; a note names the new one)
OldMethods = Annotated[list[str] | None, Opt("--methods", hidden=True)]
OldSeed = Annotated[int | None, Opt("--seed", hidden=True)]
OldFirstSeed = Annotated[int | None, Opt("--first-seed", hidden=True)]
# report, figure qualitative, show
ReportOut = Annotated[Path | None, Opt(help="Where to save table and plot (default: the run "
    "folder).")]
FigureFormat = Annotated[str, Opt("--format", help="File format of the figures: png | pdf | "
    "svg.")]
Html = Annotated[bool, Opt("--html", help="Also write report.html: tables, plots and "
    "a page per episode with its prompts and replies (self-contained, opens offline).")]
Videos = Annotated[bool, Opt("--videos", help="With --html: render each episode's "
    "best rollout of a simulated task as a video beside report.html (MUJOCO_GL=egl or osmesa).")]
Mlflow = Annotated[str | None, Opt(metavar="[STORE]", help="Log the run to MLflow: config, best "
    "cost per iteration of every episode, tables and plots, into STORE: a folder (default "
    "./mlruns: a local SQLite store and its artifacts) or a tracking URI. Needs pip install "
    "'icpi\\[mlflow]'.")]
EpisodeModel = Annotated[str | None, Opt(help="Model of an LLM method (default: the run's first).")]
FigureOut = Annotated[Path | None, Opt(help="File to write, .png, .pdf or .svg (default: "
    "RUN/qualitative-TASK-METHOD-INSTANCE.png).")]
FigureFrames = Annotated[int, Opt(help="Rendered key frames of the first and best rollouts (0: "
    "none).")]
# render
Fps = Annotated[float, Opt(help="Frames per second of simulated time (real-time playback).")]
Camera = Annotated[str | None, Opt(help="A named camera of the scene (default: the task's).")]
# dataset build, dataset show
BuildOut = Annotated[Path | None, Opt(help="Output .npz (default: TASK.npz in the user data "
    "directory, $ICPI_DATA_DIR, where benchmarks find it; a shipped dataset is rebuilt only with "
    "its path given here).")]
BuildWorkers = Annotated[int, Opt(help="Training instances (hindsight: guides) at once in N worker "
    "processes; the dataset is the same as a serial build's.")]
TrainingInstances = Annotated[int | None, Opt(help="Training instances (default: the builder's).")]
SamplesPerInstance = Annotated[int | None, Opt(help="Examples per instance (default: the "
    "builder's).")]
Builder = Annotated[str | None, Opt(help="brute-force | hindsight (default: the task's; hindsight "
    "for the roll tasks: --instances guides, --samples-per-instance alternatives each).")]
BuildJournal = Annotated[Path | None, Opt(help="hindsight: record every rollout in this "
    "JSON-lines file (resumable).")]
InGoalRegion = Annotated[bool | None, Opt("--in-goal-region/--any-guide", help="hindsight: keep "
    "only guides that end in the task's goal region (default: the task's choice; roll-gc does).")]
DatasetPath = Annotated[Path | None, Arg(help="A dataset .npz file.")]
ShowTask = Annotated[str | None, Opt("--task", "-t", help="Show the dataset TASK uses by default "
    "(shipped, else the user data directory's).")]
# improve, dataset collect
Goal = Annotated[str | None, Opt(help="Goal, task units: U,V pixels for the roll tasks.")]
ImproveExecutor = Annotated[str | None, Opt(help='Real tasks: "COMMAND" that executes a rollout, '
    "or manual.")]
Model = Annotated[str | None, Opt(help="LLM spec: embedded (default), openai:MODEL[@URL] "
    "(chat) or openai-text:MODEL[@URL] (raw completion).")]
Dataset = Annotated[Path | None, Opt(help="Dataset file (default: the task's shipped one).")]
CollectExecutor = Annotated[str, Opt(help='"COMMAND" that executes a rollout on the robot, or '
    "manual.")]
CollectJournal = Annotated[Path | None, Opt(help="Journal of every execution (default: "
    "OUT.journal.jsonl); resumable.")]
KeepInGoalRegion = Annotated[bool, Opt("--in-goal-region", help="Keep only guides that end in the "
    "task's goals.")]
ReexecuteUnfinished = Annotated[bool, Opt("--reexecute-unfinished", help="Real tasks: execute "
    "again a call whose outcome is unknown (icpi stopped while it ran). Default: ask on a "
    "terminal, else refuse.")]
SkipUnfinished = Annotated[bool, Opt("--skip-unfinished", help="Real tasks: do not execute such "
    "a call again (a run records it as failed, ending its episode; a collection draws anew).")]
# methods, cache
MethodName = Annotated[str | None, Arg(help="A method: list its options in full.")]
ModelReplies = Annotated[str | None, Opt(help="Delete only this model's replies (name as `info` "
    "shows).")]
# fmt: on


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
    warnings.showwarning = _show_warning


def _show_warning(message: Warning | str, *args: object, **kwargs: object) -> None:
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


def unfinished_choice(reexecute: bool, skip: bool):  # noqa: ANN201 - an UnfinishedPolicy
    """What to do with a real system's unfinished calls: the flags, else ask on a terminal,
    else refuse (naming the flags)."""
    from icpi.experiments import unfinished_policy

    ask = _ask_unfinished if sys.stdin.isatty() and sys.stdout.isatty() else None
    return unfinished_policy(reexecute, skip, ask)


def _ask_unfinished(question: str) -> str:
    import click

    say(question, prefix="[bold yellow]unfinished call:[/bold yellow] ")
    return typer.prompt("r / s / q", type=click.Choice(["r", "s", "q"]), show_choices=False)


def _split(values: list[str] | None) -> list[str] | None:
    """`--method a,b --method c` -> [a, b, c] (also `--task`); None stays None."""
    if values is None:
        return None
    return [v.strip() for value in values for v in value.split(",") if v.strip()]


def print_table(title: str, columns: Iterable[str], rows: Iterable[Iterable[str]], **kw) -> None:
    """A rich table of `rows` under `columns` (`kw`: `rich.table.Table`'s options)."""
    table = Table(title=title, **kw)
    for column in columns:
        table.add_column(column)
    for row in rows:
        table.add_row(*row)
    console.print(table)


def load_models(plans: list[TaskPlan]) -> None:
    """Load the models the plans' methods query in this process now, each under a status."""
    from icpi.experiments import models_in_use

    for lazy in models_in_use(plans):
        with console.status(f"loading model {lazy.spec} ..."):
            lazy.load()


@app.command("tasks")
def tasks_command(check: TaskCheck = None) -> None:
    """List the registered tasks (built-in and plugins) with their policy bounds, units and
    source; --check checks tasks against the task interface."""
    import icpi.tasks

    with user_errors():
        if check is not None:
            check_tasks(_split([check]) or ["all"])
            return
        rows, versions = [], []
        for name in icpi.tasks.names():
            entry = icpi.tasks.spec(name)
            try:
                task = entry.build()
                eid = icpi.tasks.env_id(task)
            except Exception as exc:  # a plugin's task that cannot be built: say so, go on
                say(f"task {name!r} ({entry.source.describe()}) cannot be built: "
                    f"{type(exc).__name__}: {exc}", prefix="[yellow]warning:[/yellow] ",
                    err=True)  # fmt: skip
                continue
            s = task.space
            bounds = [f"{n} [{lo:g}, {hi:g}] {u}" for n, u, lo, hi in zip(s.names, s.units,
                      s.low, s.high, strict=True)]  # fmt: skip
            goal = "conditioned" if task.goal_conditioned else "fixed"
            theta_0 = "\n".join(f"{v:g}" for v in task.theta_0)
            state = f"{task.state_dim} {task.cost_unit}"
            rows.append((name, goal, "\n".join(bounds), theta_0, state, eid))
            versions.append(f"{name}: version {task.version}; from {entry.source.describe()}")
        columns = ("task", "goal", "policy theta: bounds, units", "theta_0", "state",
                   "gymnasium id")  # fmt: skip
        print_table(
            "icpi tasks",
            columns,
            rows,
            caption="theta_0: the start of every method; "
            "state: dimension and unit; icpi tasks --check NAME: the task interface",
        )
        for line in versions:
            say(line, style="dim")


def check_tasks(references: list[str]) -> None:
    """`icpi tasks --check`: each task's report (`icpi.tasks.check`), one line per kind of
    finding; exit status 1 when a task has an error or is incomplete. The warnings of loading
    a plugin's incomplete task are not shown: its report says the same."""
    import icpi.tasks

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", icpi.tasks.PluginWarning)
        chosen = icpi.tasks.names() if references == ["all"] else references
        failures = icpi.tasks.plugin_failures()
    failed = False
    for failure in failures:
        say(failure.message, prefix="[bold red]error:[/bold red] ")
        failed = True
    for reference in chosen:
        with console.status(f"checking {reference} ..."), warnings.catch_warnings():
            warnings.simplefilter("ignore", icpi.tasks.PluginWarning)
            try:
                task = icpi.tasks.make(reference)
            except icpi.tasks.TaskError:
                raise
            except Exception as exc:
                report = icpi.tasks.TaskReport(reference, errors=[
                    f"cannot be built: {type(exc).__name__}: {exc}"])  # fmt: skip
            else:
                report = icpi.tasks.check(task)
        for line in report.lines():
            say(line)
        failed = failed or not report.ok
    if failed:
        raise typer.Exit(1)


@app.command("methods")
def methods_command(name: MethodName = None) -> None:
    """List the registered methods (Table 1 order) with their options (`--option NAME=VALUE`)."""
    with user_errors():
        import icpi.methods

        if name is not None:
            entry = icpi.methods.spec(name)
            if not entry.options:
                console.print(f"{entry.name} accepts no options")
                return
            rows = []
            for option in entry.options:
                default = repr(option.default)
                if option.choices is not None:
                    default += "\none of " + ", ".join(repr(c) for c in option.choices)
                rows.append((option.name, option.type.__name__, default, option.help))
            title = f"options of {entry.name} ({entry.label})"
            print_table(title, ("option", "type", "default", "help"), rows)
            return
        yes = {True: "yes", False: "no"}
        rows = [(e.name, e.label, e.group, yes[e.needs_dataset], yes[e.uses_llm],
                 ", ".join(sorted(e.tags)), ", ".join(o.name for o in e.options), e.source)
                for e in icpi.methods.specs()]  # fmt: skip
        columns = ("method", "label", "group", "dataset", "LLM", "tags", "options", "from")
        print_table("icpi methods", columns, rows, caption="icpi methods NAME: a method's options")


@app.command("benchmark")
def benchmark_command(
    task: Tasks = None,
    instances: Instances = None,
    first_instance: Annotated[int, Opt(help="Seed S of the first held-out instance.")] = 0,
    iterations: Iterations = None,
    method: Methods = None,
    model: Models = None,
    option: MethodOptions = None,
    out: RunFolder = None,
    preset: Preset = None,
    dataset: Datasets = None,
    theta0: StartPolicies = None,
    dry_run: DryRun = False,
    workers: Workers = 1,
    ray: Ray = None,
    concurrency: Concurrency = 1,
    constrain: Constrain = None,
    cache: Cache = None,
    no_cache: NoCache = False,
    request_timeout: RequestTimeout = None,
    request_retries: RequestRetries = None,
    system: System = None,
    omit_param: OmitParams = None,
    price: Prices = None,
    prices: PricesFile = None,
    query_latency: QueryLatency = None,
    executor_command: ExecutorCommand = None,
    executor_timeout: ExecutorTimeout = None,
    html: Html = False,
    mlflow: Mlflow = None,
    old_methods: OldMethods = None,
    reexecute_unfinished: ReexecuteUnfinished = False,
    skip_unfinished: SkipUnfinished = False,
) -> None:
    """Run methods on held-out task instances for K iterations; resumable (see --out)."""
    from icpi import experiments as ex
    from icpi.errors import InputError

    methods = renamed("--methods", "--method", old_methods, method)
    with user_errors():
        settings = ex.resolve_benchmark(
            tasks=_split(task), methods=_split(methods), instances=instances,
            first_instance=first_instance, iterations=iterations, models=model or (),
            options=option or (), out=out, preset=preset, datasets=dataset or (),
            constrain=constrain, cache=cache, no_cache=no_cache, request_timeout=request_timeout,
            request_retries=request_retries, system=system, omit_params=omit_param or (),
            theta_0=theta0 or (), notify=say,
        )  # fmt: skip
        costs = ex.gather_prices(price or (), prices)
        if query_latency is not None and not query_latency > 0:
            raise InputError(f"--query-latency must be a positive number of seconds, got "
                             f"{query_latency}")  # fmt: skip
        pool = ex.pool_for(workers=workers, concurrency=concurrency, ray=ray)
        request = settings.plan_request()
        plans = request()
        # a real system's executor lives in this process: its episodes run here, one at a time
        ex.attach_executors([plan.task for plan in plans], executor_command, executor_timeout, pool)
        ex.check_request(plans, settings.seeds, settings.iterations)  # the dry run's refusals too
        if dry_run:
            print_estimate(plans, settings, out, costs, query_latency, concurrency)
            return
        if isinstance(pool, ex.SerialPool | ex.ThreadPool):
            load_models(plans)  # the models answer in this process
        folder = out if out is not None else ex.new_run_folder()
        say(settings.describe(plans[0].method_names, pool, folder))
        for plan in plans:
            if plan.dataset_file is not None:
                say(f"dataset of {plan.task.name}: {plan.dataset_file}", style="dim")
        started = time.perf_counter()
        again = ["--cache", str(cache)] if cache is not None else ["--no-cache"] if no_cache else []
        stops = ex.benchmark_stops(folder, again)
        unfinished = unfinished_choice(reexecute_unfinished, skip_unfinished)
        recorded = ex.count_records(folder)
        with reported_stops(stops, started), ex.BenchmarkProgress(console) as progress:
            ex.run_benchmark(request, instances=settings.seeds, out=folder, pool=pool,
                             iterations=settings.iterations, progress=progress,
                             unfinished=unfinished, notify=say)  # fmt: skip
        say(f"done in {time.perf_counter() - started:.0f} s" + this_session(folder, recorded))
        print_results(folder, costs)
        extras(folder, None, html=html, videos=False, mlflow=mlflow)


def this_session(folder: Path, recorded: int) -> str:
    """ "; LLM: ... (this session)" for the records a run wrote after the first `recorded`."""
    from icpi.experiments import read_results
    from icpi.report import llm_usage

    usage = llm_usage(read_results(folder)[recorded:])
    return f"; {usage.text()} (this session)" if usage.proposals else ""


def print_estimate(
    plans: list[TaskPlan], settings: BenchmarkSettings, out: Path | None,
    prices: dict | None = None, query_latency: float | None = None, concurrency: int = 1,
) -> None:  # fmt: skip
    """`--dry-run`: the work a benchmark would do (after what `out` holds), its tokens, cost
    and time."""
    from icpi.experiments import estimate_run

    with console.status("timing a rollout of each task, counting the prompts' tokens ..."):
        dry = estimate_run(plans, instances=settings.seeds, iterations=settings.iterations,
                           models=list(settings.models), out=out, prices=prices,
                           query_latency=query_latency, concurrency=concurrency)  # fmt: skip
    console.print(dry.table)
    if dry.method_table is not None:
        console.print(dry.method_table)
    for line in dry.sources:
        say(line)
    for note in dry.notes:
        say(note, prefix="note: ", err=True)
    say(dry.summary)


@app.command("report")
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


@contextmanager
def progress_status(label: str) -> Iterator[Callable[[str], None]]:
    """A status line that `update(text)` rewrites (videos take a while)."""
    with console.status(label + " ...") as status:
        yield lambda text: status.update(f"{label}: {text}")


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


@app.command("repair")
def repair_command(results: Annotated[Path, Arg(help="A run folder.")]) -> None:
    """Make a run folder that two runs wrote at once resumable: keep the first record of each
    iteration, move the others aside into a file it names (nothing is deleted)."""
    from icpi.experiments import repair_run

    with user_errors():
        say(repair_run(results).summary)


@figure_app.command("qualitative")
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


@app.command("show")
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


@app.command("render")
def render_command(
    task: Annotated[str, Opt("--task", "-t", help="Task to render.")],
    theta: Annotated[str, Opt(help="The policy, comma-separated: V1,V2,V3.")],
    out: Annotated[Path, Opt(help="File to write: .mp4, .gif or .png (key frames).")],
    instance: Annotated[int, Opt(help="Instance (seed) whose hidden parameters to use.")] = 0,
    width: Annotated[int, Opt(help="Frame width, pixels.")] = 640,
    height: Annotated[int, Opt(help="Frame height, pixels.")] = 480,
    fps: Fps = 30.0,
    camera: Camera = None,
    frames: Annotated[int, Opt(help="Key frames of a .png strip.")] = 6,
    old_seed: OldSeed = None,
) -> None:
    """Execute one policy on one instance and render it offscreen (MuJoCo's renderer; set
    MUJOCO_GL=egl or osmesa on a headless machine): a video, or a .png strip of key frames."""
    import icpi.tasks
    from icpi.experiments import check_count, parse_theta, progress_bar

    seed = renamed("--seed", "--instance", old_seed, instance)
    with user_errors():
        check_count("--instance", seed, 0)
        check_count("--frames", frames, 1)
        icpi.tasks.output_format(out)
        values = parse_theta(theta)
        the_task = icpi.tasks.make(task)
        sampled = the_task.sample(seed)
        with progress_bar(f"{task}: simulating", console, working=f"{task}: rendering") as report:
            rendered = icpi.tasks.render_rollout(
                sampled, values, out, width=width, height=height, fps=fps, camera=camera,
                key_frames=frames, progress=report,
            )  # fmt: skip
    say(rendered.summary(the_task.cost_unit, the_task.space))


@dataset_app.command("build")
def dataset_build_command(
    task: Annotated[str, Opt("--task", "-t", help="Task to build the dataset for.")],
    out: BuildOut = None,
    instances: TrainingInstances = None,
    samples_per_instance: SamplesPerInstance = None,
    first_instance: Annotated[int | None, Opt(help="Seed of the first training instance.")] = None,
    builder: Builder = None,
    journal: BuildJournal = None,
    in_goal_region: InGoalRegion = None,
    workers: BuildWorkers = 1,
    old_first_seed: OldFirstSeed = None,
) -> None:
    """Build and save a policy-improvement dataset (brute force, or hindsight relabelling)."""
    from icpi.experiments import build_stops, build_task_dataset, progress_bar

    first_seed = renamed("--first-seed", "--first-instance", old_first_seed, first_instance)
    with user_errors(), reported_stops(build_stops(journal)):
        built = build_task_dataset(
            task, progress=lambda label: progress_bar(label, console), builder=builder, out=out,
            instances=instances,
            samples_per_instance=samples_per_instance, first_seed=first_seed,
            journal=journal, in_goal_region=in_goal_region, workers=workers,
        )  # fmt: skip
        say(built.summary)


@dataset_app.command("show")
def dataset_show_command(path: DatasetPath = None, task: ShowTask = None) -> None:
    """Summarise a dataset: task, size, training seeds, cost and label ranges."""
    import icpi.tasks
    from icpi.data import default_path, load, user_path

    with user_errors():
        if (path is None) == (task is None):
            raise fail("give either a dataset PATH or --task TASK (one of them)")
        if task is not None:
            name = icpi.tasks.spec(task).name  # refuses an unknown task by name
            path = default_path(name)
            if path is None:
                raise fail(f"task {name!r} has no dataset: none is shipped, none is in "
                           f"{user_path(name)}; build one with `icpi dataset build --task "
                           f"{task}`")  # fmt: skip
        print_table(f"dataset {path}", ("", ""), load(path).summary(), show_header=False)


@app.command("improve")
def improve_command(
    task: Annotated[str, Opt("--task", "-t", help="Task (e.g. roll-gc-real, or MODULE:NAME).")],
    method: Annotated[str, Opt("--method", "-m", help="Method (e.g. lin-knn-20).")],
    goal: Goal = None,
    iterations: Annotated[int, Opt(help="Iterations K after theta_0.")] = 10,
    out: RunFolder = None,
    executor: ImproveExecutor = None,
    executor_timeout: ExecutorTimeout = None,
    model: Model = None,
    dataset: Dataset = None,
    instance: Annotated[int, Opt(help="Instance (seed): the goal's, if --goal is not given.")] = 0,
    old_seed: OldSeed = None,
    reexecute_unfinished: ReexecuteUnfinished = False,
    skip_unfinished: SkipUnfinished = False,
) -> None:
    """One live episode on a real (or simulated) system, printed as it happens; resumable."""
    import numpy as np

    from icpi import experiments as ex

    seed = renamed("--seed", "--instance", old_seed, instance)
    with user_errors():
        ex.check_count("--iterations", iterations, 1)
        ex.check_count("--instance", seed, 0)
        plan = ex.improve_plan(task, method, goal=goal, model=model, dataset_file=dataset,
                               executor=executor, executor_timeout=executor_timeout)  # fmt: skip
        load_models([plan])
        folder = out if out is not None else ex.new_run_folder()
        goal_now = np.round(plan.task.sample(seed).goal, 3).tolist()
        say(
            f"improve: task {task}, goal {goal_now} {plan.task.cost_unit}, method {method}, "
            f"K={iterations}, folder {folder}"
        )
        unfinished = unfinished_choice(reexecute_unfinished, skip_unfinished)
        with reported_stops(ex.episode_stops(folder)), ex.LiveEpisode(plan.task) as live:
            ex.run_benchmark([plan], instances=[seed], iterations=iterations, out=folder,
                             progress=live, unfinished=unfinished, notify=say)  # fmt: skip
        print_results(folder)


@dataset_app.command("collect")
def dataset_collect_command(
    task: Annotated[
        str, Opt("--task", "-t", help="A real task (roll-gc-real, or your own RealTask).")
    ],
    executor: CollectExecutor,
    out: Annotated[Path, Opt(help="The dataset file (.npz) to write at the end.")],
    guides: Annotated[int, Opt(help="Guiding executions G.")] = 30,
    alternatives: Annotated[int, Opt(help="Alternatives A near each guide.")] = 10,
    journal: CollectJournal = None,
    seed: Annotated[int, Opt(help="Seed of the guides' and alternatives' draws.")] = 0,
    executor_timeout: ExecutorTimeout = None,
    in_goal_region: KeepInGoalRegion = False,
    reexecute_unfinished: ReexecuteUnfinished = False,
    skip_unfinished: SkipUnfinished = False,
) -> None:
    """Gather a hindsight dataset on the hardware, journaled as it happens; resumable."""
    from icpi import experiments as ex

    with user_errors():
        the_task, settings = ex.prepare_collection(
            task, executor, executor_timeout, guides=guides, alternatives=alternatives,
            seed=seed, in_goal_region=in_goal_region,
        )  # fmt: skip
        journal = journal if journal is not None else out.with_name(out.name + ".journal.jsonl")
        say(
            f"collect: task {task}, {guides} guides x {alternatives} alternatives = "
            f"{guides * (alternatives + 1)} executions; journal {journal}"
        )
        unfinished = unfinished_choice(reexecute_unfinished, skip_unfinished)
        with reported_stops(ex.collection_stops(journal)):
            built, saved = ex.collect_dataset(
                the_task, settings, journal=journal, out=out, notify=say,
                on_rollout=ex.collection_printer(the_task, say), on_unfinished=unfinished,
            )  # fmt: skip
        stats = built.meta["stats"]
        say(
            f"{len(built)} examples ({stats['executions']} executed now, "
            f"{stats['reused_from_journal']} from the journal) -> {saved}"
        )


@cache_app.command("info")
def cache_info_command(cache: CacheDir = None) -> None:
    """Where the response cache is, how big, and how many replies of which model it holds."""
    from icpi.llm import cache_info

    with user_errors():
        info = cache_info(cache)
    if not info.exists:
        say(f"no response cache at {info.path} (it is made on the first cached reply)")
        return
    rows = [("replies", str(info.entries)), ("size", f"{info.size_bytes / 1e6:.2f} MB"),
            ("stored", f"{info.oldest} .. {info.newest}" if info.entries else "-")]  # fmt: skip
    rows += [(f"model {name}", str(count)) for name, count in info.by_model.items()]
    print_table(f"response cache {info.path}", ("", ""), rows, show_header=False)


@cache_app.command("clear")
def cache_clear_command(cache: CacheDir = None, model: ModelReplies = None) -> None:
    """Delete the cached replies (all, or one model's); the next run asks the model again."""
    from icpi.llm import CACHE_FILE, clear_cache, default_cache_dir

    with user_errors():
        removed = clear_cache(cache, model=model)
    where = (cache if cache is not None else default_cache_dir()) / CACHE_FILE
    which = f" of model {model}" if model else ""
    say(f"deleted {removed} cached repl{'y' if removed == 1 else 'ies'}{which} from {where}")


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


if __name__ == "__main__":  # pragma: no cover
    entry_point()
