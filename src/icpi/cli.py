"""The `icpi` command line: tasks, methods, benchmark, report, dataset build/show, render.

    icpi tasks
    icpi methods            # the registered methods; `icpi methods icpi`: its options
    icpi benchmark --preset quickstart
    icpi benchmark --task slide --task slide-gc --instances 10 --iterations 20 \
        --methods icpi,knn-5 --model openai:gpt-4o@https://api.openai.com/v1 --out runs/a
    icpi benchmark --out runs/a          # resume an interrupted run with its own settings
    icpi report runs/a
    icpi dataset build --task slide
    icpi dataset show --task slide
    icpi render --task slide --seed 0 --theta 0.0,0.3,0.6 --out push.mp4

Bad input (unknown task, method, preset or model; bad N or K; unreadable files) is reported
as one message naming the value and what is accepted, with exit code 1 (2 for malformed
options), never a traceback.
"""

from __future__ import annotations

import sys
import time
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console
from rich.table import Table

if TYPE_CHECKING:
    from icpi.experiments import TaskPlan
    from icpi.report.summary import Summary
    from icpi.report.tables import ReportFiles

app = typer.Typer(
    help="In-context policy improvement (CoRL 2025): tasks, benchmarks, reports, datasets.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
dataset_app = typer.Typer(
    help="Build and inspect policy-improvement datasets.", no_args_is_help=True
)
app.add_typer(dataset_app, name="dataset")
figure_app = typer.Typer(
    help="Figures of recorded runs (the paper's Fig. 4).", no_args_is_help=True
)
app.add_typer(figure_app, name="figure")
cache_app = typer.Typer(
    help="The response cache of the language models (see docs/language-models.md).",
    no_args_is_help=True,
)
app.add_typer(cache_app, name="cache")

console = Console()
err_console = Console(stderr=True)


@app.callback()
def main() -> None:
    """In-context policy improvement (CoRL 2025): tasks, benchmarks, reports, datasets."""
    warnings.showwarning = _show_warning


def _show_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: object = None,
    line: str | None = None,
) -> None:
    """Warnings (a cut-off results line, a MuJoCo warning) as one readable line."""
    say(str(message), prefix="[yellow]warning:[/yellow] ", err=True)


def one_line(text: str) -> str:
    """`text` with every line break (any Unicode one) replaced by a space."""
    return " ".join(part.strip() for part in str(text).splitlines() if part.strip())


def say(message: str, *, prefix: str = "", err: bool = False, style: str | None = None) -> None:
    """Print `message` as one line, never wrapped whatever the terminal width, and never
    read as rich markup (a message may hold "[...]"); `prefix` may hold markup."""
    from rich.markup import escape

    target = err_console if err else console
    target.print(
        prefix + escape(one_line(message)), markup=True, highlight=False, soft_wrap=True,
        style=style,
    )  # fmt: skip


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


def _split(values: list[str] | None) -> list[str] | None:
    """`--methods a,b --methods c` -> [a, b, c] (also `--task`); None stays None."""
    if values is None:
        return None
    return [v.strip() for value in values for v in value.split(",") if v.strip()]


def _check_count(option: str, value: int | None, least: int) -> None:
    if value is not None and value < least:
        raise fail(f"{option} must be an integer >= {least}, got {value}")


# ------------------------------------------------------------------------------------ tasks


@app.command("tasks")
def tasks_command() -> None:
    """List the registered tasks with their policy bounds and units."""
    with user_errors():
        import icpi.tasks
        from icpi.tasks.gym import env_id

        table = Table(title="icpi tasks", caption="theta_0: the start of every method")
        for column in ("task", "goal", "policy theta: bounds, units", "theta_0", "gymnasium id"):
            table.add_column(column)
        versions = []
        for name in icpi.tasks.names():
            task = icpi.tasks.make(name)
            space = task.space
            bounds = "\n".join(
                f"{n} [{lo:g}, {hi:g}] {u}"
                for n, u, lo, hi in zip(
                    space.names, space.units, space.low, space.high, strict=True
                )
            )
            table.add_row(
                name,
                "conditioned" if task.goal_conditioned else "fixed",
                bounds,
                "\n".join(f"{v:g}" for v in task.theta_0),
                env_id(name),
            )
            versions.append(f"{name}: version {task.version}")
        console.print(table)
        for line in versions:
            say(line, style="dim")


# ---------------------------------------------------------------------------------- methods


@app.command("methods")
def methods_command(
    name: Annotated[str | None, typer.Argument(help="A method: list its options in full.")] = None,
) -> None:
    """List the registered methods (Table 1 order) with their options (`--option NAME=VALUE`)."""
    with user_errors():
        import icpi.methods

        if name is not None:
            entry = icpi.methods.spec(name)
            table = Table(title=f"options of {entry.name} ({entry.label})")
            for column in ("option", "type", "default", "help"):
                table.add_column(column)
            for option in entry.options:
                default = repr(option.default)
                if option.choices is not None:
                    default += "\none of " + ", ".join(repr(c) for c in option.choices)
                table.add_row(option.name, option.type.__name__, default, option.help)
            console.print(table if entry.options else f"{entry.name} accepts no options")
            return
        table = Table(title="icpi methods", caption="icpi methods NAME: a method's options")
        for column in ("method", "label", "group", "dataset", "LLM", "tags", "options"):
            table.add_column(column)
        for entry in icpi.methods.specs():
            table.add_row(
                entry.name,
                entry.label,
                entry.group,
                "yes" if entry.needs_dataset else "no",
                "yes" if entry.uses_llm else "no",
                ", ".join(sorted(entry.tags)),
                ", ".join(o.name for o in entry.options),
            )
        console.print(table)


# -------------------------------------------------------------------------------- benchmark


@app.command("benchmark")
def benchmark_command(
    task: Annotated[
        list[str] | None,
        typer.Option("--task", "-t", help="Tasks to run, comma-separated or repeated."),
    ] = None,
    instances: Annotated[
        int | None,
        typer.Option(help="Held-out instances N, seeds S..S+N-1 (default 3, or the preset's)."),
    ] = None,
    first_instance: Annotated[int, typer.Option(help="Seed S of the first held-out instance.")] = 0,
    iterations: Annotated[
        int | None, typer.Option(help="Iterations K after theta_0 (default 10, or the preset's).")
    ] = None,
    methods: Annotated[
        list[str] | None,
        typer.Option("--methods", "-m", help="Methods, comma-separated (default: all)."),
    ] = None,
    model: Annotated[
        list[str] | None,
        typer.Option(
            help="LLM spec: embedded (default) | openai:MODEL | openai:MODEL@URL. Repeat it to "
            "run every LLM method once per model on the same instances."
        ),
    ] = None,
    option: Annotated[
        list[str] | None,
        typer.Option(
            help="Method option NAME=VALUE (every method that has it) or METHOD:NAME=VALUE, "
            "read by the option's type; `icpi methods NAME` lists them (repeatable)."
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(help="Run folder (default: a new ./runs/<timestamp>); reuse it to resume."),
    ] = None,
    preset: Annotated[
        str | None,
        typer.Option(help="quickstart | paper | ablations; other options override it."),
    ] = None,
    dataset: Annotated[
        list[Path] | None,
        typer.Option(help="Dataset file to use for the task it was built for (repeatable)."),
    ] = None,
    dry_run: Annotated[
        bool,
        typer.Option(
            "--dry-run", help="Print the rollouts, LLM queries and estimated time; run nothing."
        ),
    ] = False,
    workers: Annotated[
        int,
        typer.Option(
            help="Episodes at once in N worker processes (with --ray: N CPUs of a local "
            "instance, N episodes at once)."
        ),
    ] = 1,
    ray: Annotated[
        str | None,
        typer.Option(
            metavar="[ADDRESS]",
            help="Run episodes as Ray tasks: on the cluster at ADDRESS (auto, HOST:PORT, "
            "ray://HOST:PORT), or on a local Ray instance when no ADDRESS is given. Needs "
            "pip install 'icpi\\[ray]'.",
        ),
    ] = None,
    concurrency: Annotated[
        int,
        typer.Option(
            help="Episodes at once in threads of this process, for endpoint models (each "
            "episode stays sequential)."
        ),
    ] = 1,
    constrain: Annotated[
        str | None,
        typer.Option(
            help="Grammar-constrained LLM replies: auto (embedded model, llama.cpp and vLLM "
            "servers; default) | on (refuse a server that cannot) | off."
        ),
    ] = None,
    cache: Annotated[
        Path | None,
        typer.Option(help="Response cache directory (default: $ICPI_CACHE_DIR or ~/.cache/icpi)."),
    ] = None,
    no_cache: Annotated[
        bool, typer.Option("--no-cache", help="Ask the model every time; store no reply.")
    ] = False,
    request_timeout: Annotated[
        float | None,
        typer.Option(help="Seconds an endpoint request may take before it is retried (60)."),
    ] = None,
    request_retries: Annotated[
        int | None,
        typer.Option(help="Retries of a failed endpoint request, with backoff (4)."),
    ] = None,
    executor_command: Annotated[
        str | None,
        typer.Option(
            "--executor",
            help='Real tasks (roll-gc-real): "COMMAND" that executes a rollout, or manual.',
        ),
    ] = None,
    executor_timeout: Annotated[
        float | None,
        typer.Option(help="Seconds an executor command may take per rollout (default 120)."),
    ] = None,
) -> None:
    """Run methods on held-out task instances for K iterations; resumable (see --out)."""
    from icpi.experiments import (
        BenchmarkProgress,
        PlanRequest,
        SerialPool,
        ThreadPool,
        models_in_use,
        new_run_folder,
        pool_for,
        presets,
        read_config,
        run_benchmark,
    )
    from icpi.llm.base import LLMError
    from icpi.methods.base import MethodError
    from icpi.report.tables import write_report
    from icpi.tasks.base import TaskError
    from icpi.tasks.real.executor import ExecutorError, OperatorStopped

    with user_errors():
        _check_count("--instances", instances, 1)
        _check_count("--iterations", iterations, 1)
        _check_count("--first-instance", first_instance, 0)
        method_names = _split(methods)
        task_names = _split(task) or None
        datasets = list(dataset or [])
        models = list(model or [])
        options: dict | None = None
        seeds: list[int] | None = None
        if task_names is None and preset is None:
            previous = read_config(out) if out is not None and out.is_dir() else None
            if previous is None:
                import icpi.tasks

                raise fail(
                    "give --task TASK (known: " + ", ".join(icpi.tasks.names()) + ") or "
                    f"--preset ({' | '.join(presets.names())}), or --out DIR of a run to resume"
                )
            # resume with the folder's own settings; any option given must match them
            task_names = list(previous["tasks"])
            method_names = method_names or list(previous["methods"])
            seeds = [int(s) for s in previous["instances"]]
            iterations = iterations or int(previous["iterations"])
            models = models or list(previous["models"])
            options = previous["options"] if not option else None
            constrain = constrain or previous["constrain"]
            files = previous["dataset_files"]
            datasets = datasets or [Path(p) for p in files.values() if p]
            if instances is not None and instances != len(seeds):
                raise fail(f"--instances {instances} differs from the run's {len(seeds)}")
            say(f"resuming {out} with its settings")
        elif preset is not None:
            import icpi.tasks

            chosen = presets.get(preset)
            task_names = task_names or chosen.resolve_tasks()
            instances = instances or chosen.instances
            iterations = iterations or chosen.iterations
            method_names = method_names or chosen.resolve_methods()
            models = models or list(getattr(chosen, "models", None) or [chosen.model])
        instances = instances or 3
        iterations = iterations or 10
        models = models or ["embedded"]
        if seeds is None:
            seeds = list(range(first_instance, first_instance + instances))
        if options is None:
            import icpi.methods

            run_methods = method_names if method_names is not None else icpi.methods.names()
            options = icpi.methods.parse_options(option or [], run_methods)

        model_options = _model_options(constrain, cache, no_cache, request_timeout, request_retries)
        executor = pool_for(workers=workers, concurrency=concurrency, ray=ray)
        request = PlanRequest(
            tasks=tuple(task_names),
            methods=tuple(method_names) if method_names is not None else None,
            models=tuple(models),
            dataset_files=tuple(str(p) for p in datasets),
            options=options,
            model_options=model_options,
        )
        plans = request()
        # a real system's executor lives in this process: its episodes run here, one at a time
        attach_executors([plan.task for plan in plans], executor_command, executor_timeout)
        if executor_command is not None and not isinstance(executor, SerialPool):
            raise fail(
                "a real task (--executor) runs one episode at a time in this process, on one "
                "robot: drop --workers, --concurrency and --ray"
            )
        if dry_run:
            print_estimate(plans, seeds, iterations, models, out)
            return
        if isinstance(executor, SerialPool | ThreadPool):
            # the models answer in this process: load them now, not in the first episode
            for lazy in models_in_use(plans):
                with console.status(f"loading model {lazy.spec} ..."):
                    lazy.load()
        folder = out if out is not None else new_run_folder()
        say(
            f"benchmark: tasks {', '.join(task_names)}; methods "
            f"{', '.join(plans[0].method_names)}; instances {seeds[0]}..{seeds[-1]}; "
            f"K={iterations}; models {', '.join(models)}; {executor.describe()}; folder {folder}"
        )
        started = time.perf_counter()
        progress = BenchmarkProgress(console)
        try:
            with progress:
                run_benchmark(
                    request,
                    instances=seeds,
                    iterations=iterations,
                    out=folder,
                    progress=progress,
                    pool=executor,
                )
        except KeyboardInterrupt:
            say(
                f"interrupted after {time.perf_counter() - started:.0f} s; everything done so "
                f"far is in {folder / 'results.jsonl'}; resume with: icpi benchmark --out "
                f"{folder}",
                err=True,
            )
            raise typer.Exit(130) from None
        except OperatorStopped as exc:
            say(
                f"stopped: {exc}; everything done so far is in {folder / 'results.jsonl'}; "
                f"resume with: icpi benchmark --out {folder} --executor ..."
            )
            raise typer.Exit(0) from None
        except (LLMError, MethodError, TaskError, ExecutorError) as exc:
            # the run stopped part-way: what was done is kept and a rerun resumes from there
            raise fail(
                f"{exc}; the run stopped; everything done so far is in "
                f"{folder / 'results.jsonl'}; once fixed, resume with: icpi benchmark --out "
                f"{folder}"
            ) from None
        say(f"done in {time.perf_counter() - started:.0f} s")
        say(f"results: {folder / 'results.jsonl'}")
        print_report(*write_report(folder))


def _model_options(
    constrain: str | None,
    cache: Path | None,
    no_cache: bool,
    timeout: float | None,
    retries: int | None,
) -> dict:
    """`icpi.llm.make_model`'s keywords from the benchmark's model options."""
    from icpi.llm import CONSTRAIN_MODES, DEFAULT_CONSTRAIN

    constrain = constrain if constrain is not None else DEFAULT_CONSTRAIN
    if constrain not in CONSTRAIN_MODES:
        raise fail(f"--constrain must be one of {', '.join(CONSTRAIN_MODES)}, got {constrain!r}")
    if no_cache and cache is not None:
        raise fail("give --cache DIR or --no-cache, not both")
    if timeout is not None and not timeout > 0:
        raise fail(f"--request-timeout must be a positive number of seconds, got {timeout}")
    _check_count("--request-retries", retries, 0)
    options: dict = {"constrain": constrain, "cache": False if no_cache else (cache or True)}
    if timeout is not None:
        options["timeout"] = timeout
    if retries is not None:
        options["retries"] = retries
    return options


def print_estimate(
    plans: list[TaskPlan], seeds: list[int], iterations: int, models: list[str], out: Path | None
) -> None:
    """`--dry-run`: the work a benchmark would do (after what `out` holds) and its time."""
    from icpi.experiments.estimate import estimate, format_seconds, rich_estimate, sources
    from icpi.experiments.store import read_results

    existing = read_results(out) if out is not None and (out / "results.jsonl").is_file() else []
    with console.status("timing a rollout of each task ..."):
        result = estimate(
            plans, instances=seeds, iterations=iterations, models=models, existing=existing
        )
    console.print(rich_estimate(result))
    for line in sources(result):
        say(line)
    for note in result.notes:
        say(note, prefix="note: ", err=True)
    say(
        f"dry run: {result.rollouts} rollouts, {result.llm_proposals} LLM proposals (about "
        f"{result.queries:.0f} queries), about {format_seconds(result.seconds)} on this machine "
        "when it runs nothing else; nothing was run"
    )


# ----------------------------------------------------------------------------------- report


@app.command("report")
def report_command(
    results: Annotated[Path, typer.Argument(help="A run folder or its results.jsonl.")],
    out: Annotated[
        Path | None, typer.Option(help="Where to save table and plot (default: the run folder).")
    ] = None,
) -> None:
    """Print Table 1 (final best cost, mean (std)), and Table 2 when the run holds ICPI
    ablations; save them (markdown, CSV, LaTeX) with the convergence plots."""
    from icpi.report.tables import write_report

    with user_errors():
        print_report(*write_report(results, out))


def print_report(summary: Summary, files: ReportFiles, notes: list[str]) -> None:
    """Print the tables of a written report, its notes and the files it saved."""
    from icpi.report.tables import rich_tables

    for table in rich_tables(summary):
        console.print(table)
    for note in notes:
        say(note, prefix="note: ", err=True)
    say("saved: " + ", ".join(str(f) for f in files.all()))


# ----------------------------------------------------------------------------------- figure


@figure_app.command("qualitative")
def figure_qualitative_command(
    results: Annotated[Path, typer.Argument(help="A run folder or its results.jsonl.")],
    task: Annotated[str, typer.Option("--task", "-t", help="Task of the episode.")],
    instance: Annotated[int, typer.Option(help="Instance (seed) of the episode.")],
    method: Annotated[str, typer.Option("--method", "-m", help="Method of the episode.")] = "icpi",
    model: Annotated[
        str | None, typer.Option(help="Model of an LLM method (default: the run's first).")
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(help="PNG to write (default: RUN/qualitative-TASK-METHOD-INSTANCE.png)."),
    ] = None,
    frames: Annotated[
        int, typer.Option(help="Rendered key frames of the first and best rollouts (0: none).")
    ] = 4,
) -> None:
    """Every iteration of one episode in one picture (state paths coloured by iteration, the
    goal, the best marked) beside rendered frames of its first and best rollouts."""
    from icpi.report.qualitative import qualitative_figure

    with user_errors():
        _check_count("--frames", frames, 0)
        _check_count("--instance", instance, 0)
        kwargs = {"frames": None} if frames == 0 else {"n_frames": frames}
        with console.status(f"re-executing {method} on {task}, instance {instance} ..."):
            path = qualitative_figure(
                results, task=task, instance=instance, method=method, model=model, out=out,
                **kwargs,
            )  # fmt: skip
    say(f"figure: {path}")


# ----------------------------------------------------------------------------------- render


def parse_theta(text: str) -> list[float]:
    """ "0.1,0.3,0.6" -> [0.1, 0.3, 0.6]; InputError naming the bad value otherwise."""
    from icpi.errors import InputError

    values = []
    for part in text.split(","):
        try:
            values.append(float(part))
        except ValueError:
            raise InputError(
                f"--theta must be comma-separated numbers such as 0.0,0.3,0.6; "
                f"{part.strip()!r} in {text!r} is not a number"
            ) from None
    return values


@app.command("render")
def render_command(
    task: Annotated[str, typer.Option("--task", "-t", help="Task to render.")],
    theta: Annotated[str, typer.Option(help="The policy, comma-separated: V1,V2,V3.")],
    out: Annotated[Path, typer.Option(help="File to write: .mp4, .gif or .png (key frames).")],
    seed: Annotated[int, typer.Option(help="Instance seed (the task's hidden parameters).")] = 0,
    width: Annotated[int, typer.Option(help="Frame width, pixels.")] = 640,
    height: Annotated[int, typer.Option(help="Frame height, pixels.")] = 480,
    fps: Annotated[
        float, typer.Option(help="Frames per second of simulated time (real-time playback).")
    ] = 30.0,
    camera: Annotated[
        str | None, typer.Option(help="A named camera of the scene (default: the task's).")
    ] = None,
    frames: Annotated[int, typer.Option(help="Key frames of a .png strip.")] = 6,
) -> None:
    """Execute one policy on one instance and render it offscreen (MuJoCo's renderer; set
    MUJOCO_GL=egl or osmesa on a headless machine): a video, or a .png strip of key frames."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    import icpi.tasks
    from icpi.tasks.video import output_format, render_rollout

    with user_errors():
        _check_count("--seed", seed, 0)
        _check_count("--frames", frames, 1)
        output_format(out)
        values = parse_theta(theta)
        the_task = icpi.tasks.make(task)
        instance = the_task.sample(seed)
        with Progress(
            "{task.description}", BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
            console=console,
        ) as progress:  # fmt: skip
            bar = progress.add_task(f"{task}: simulating", total=None)

            def report(done: int, total: int) -> None:
                progress.update(bar, description=f"{task}: rendering", completed=done, total=total)

            rendered = render_rollout(
                instance, values, out, width=width, height=height, fps=fps, camera=camera,
                key_frames=frames, progress=report,
            )  # fmt: skip
    rollout = rendered.rollout
    clipped = f" (clipped from {values})" if rollout.clipped else ""
    say(
        f"{rendered.path}: {rendered.frames} frames of {rendered.size[0]}x{rendered.size[1]} px, "
        f"{rendered.times[-1]:.2f} s simulated; theta {rollout.theta.tolist()}{clipped}, "
        f"cost {rollout.cost:.4f} {the_task.cost_unit}"
    )


# ---------------------------------------------------------------------------------- dataset


@dataset_app.command("build")
def dataset_build_command(
    task: Annotated[str, typer.Option("--task", "-t", help="Task to build the dataset for.")],
    out: Annotated[
        Path | None, typer.Option(help="Output .npz (default: the package's shipped path).")
    ] = None,
    instances: Annotated[
        int | None, typer.Option(help="Training instances (default: the builder's).")
    ] = None,
    samples_per_instance: Annotated[
        int | None, typer.Option(help="Examples per instance (default: the builder's).")
    ] = None,
    first_seed: Annotated[
        int | None, typer.Option(help="Seed of the first training instance.")
    ] = None,
    builder: Annotated[
        str | None,
        typer.Option(
            help="brute-force | hindsight (default: the task's; hindsight for the roll tasks: "
            "--instances guides, --samples-per-instance alternatives each)."
        ),
    ] = None,
    journal: Annotated[
        Path | None,
        typer.Option(help="hindsight: record every rollout in this JSON-lines file (resumable)."),
    ] = None,
    in_goal_region: Annotated[
        bool | None,
        typer.Option(
            "--in-goal-region/--any-guide",
            help="hindsight: keep only guides that end in the task's goal region (default: "
            "the task's choice; roll-gc does).",
        ),
    ] = None,
) -> None:
    """Build and save a policy-improvement dataset (brute force, or hindsight relabelling)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    import icpi.tasks
    from icpi.data import shipped_path

    with user_errors():
        _check_count("--instances", instances, 1)
        _check_count("--samples-per-instance", samples_per_instance, 1)
        _check_count("--first-seed", first_seed, 0)
        the_task = icpi.tasks.make(task)
        from icpi.data.build import build_dataset

        chosen = builder or getattr(the_task, "dataset_builder", "brute-force")
        if chosen not in ("brute-force", "hindsight"):
            raise fail(f"--builder {chosen!r} is not one of: brute-force, hindsight")
        if in_goal_region is None:
            in_goal_region = bool(getattr(the_task, "hindsight_in_goal_region", False))
        elif chosen != "hindsight":
            raise fail("--in-goal-region / --any-guide are for the hindsight builder")
        if journal is not None and chosen != "hindsight":
            raise fail("--journal is for the hindsight builder (--builder hindsight)")
        if chosen == "hindsight":
            build_hindsight_dataset(
                the_task,
                out,
                instances,
                samples_per_instance,
                first_seed,
                journal,
                _goal_region(the_task) if in_goal_region else None,
            )
            return
        kwargs: dict = {}
        if instances is not None:
            kwargs["n_instances"] = instances
        if samples_per_instance is not None:
            kwargs["samples_per_instance"] = samples_per_instance
        if first_seed is not None:
            kwargs["first_seed"] = first_seed
        path = out if out is not None else shipped_path(task)
        started = time.perf_counter()
        with Progress(
            "{task.description}", BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
            console=console,
        ) as progress:  # fmt: skip
            bar = progress.add_task(f"{task}: instances", total=None)

            def report(done: int, total: int) -> None:
                progress.update(bar, completed=done, total=total)

            built = build_dataset(the_task, progress=report, **kwargs)
        saved = built.save(path)
        say(
            f"{len(built)} examples from {len(built.training_seeds)} instances in "
            f"{time.perf_counter() - started:.1f} s -> {saved}"
        )


@dataset_app.command("show")
def dataset_show_command(
    path: Annotated[Path | None, typer.Argument(help="A dataset .npz file.")] = None,
    task: Annotated[
        str | None, typer.Option("--task", "-t", help="Show the shipped dataset of TASK.")
    ] = None,
) -> None:
    """Summarise a dataset: task, size, training seeds, cost and label ranges."""
    import numpy as np

    from icpi.data import FORMAT_VERSION, load, shipped_path

    with user_errors():
        if (path is None) == (task is None):
            raise fail("give either a dataset PATH or --task TASK (one of them)")
        if task is not None:
            import icpi.tasks

            if task not in icpi.tasks.names():
                raise fail(f"unknown task {task!r}; known tasks: {', '.join(icpi.tasks.names())}")
            path = shipped_path(task)
        data = load(path)
        seeds = sorted(data.training_seeds)
        table = Table(title=f"dataset {path}", show_header=False)
        table.add_row("task", f"{data.task} (version {data.task_version})")
        table.add_row("examples", str(len(data)))
        table.add_row("training instances", f"{len(seeds)} (seeds {seeds[0]}..{seeds[-1]})")
        for label, values in (("theta", data.theta), ("delta theta", data.delta),
                              ("error", data.error)):  # fmt: skip
            lo, hi = np.min(values, axis=0), np.max(values, axis=0)
            table.add_row(
                f"{label} range",
                ", ".join(f"[{a:.3g}, {b:.3g}]" for a, b in zip(lo, hi, strict=True)),
            )
        table.add_row(
            "cost", f"min {data.cost.min():.4f}, median {np.median(data.cost):.4f}, "
            f"max {data.cost.max():.4f}"
        )  # fmt: skip
        table.add_row("format", f"version {FORMAT_VERSION}, content sha256 verified")
        for key, value in _flat_items(data.meta):
            table.add_row(key, str(value))
        console.print(table)


# ------------------------------------------------- real systems: improve, dataset collect


def attach_executors(tasks: list, spec: str | None, timeout_s: float | None) -> None:
    """Give every real task (``deterministic = False``) the executor named by ``--executor``;
    refuse an executor without a real task, and a real task without an executor."""
    real = [t for t in tasks if not getattr(t, "deterministic", True)]
    if spec is None:
        if real:
            raise fail(
                f'task {real[0].name!r} runs on a real system: give --executor "COMMAND" '
                "(the command that executes a rollout, see `icpi.tasks.real.executor`) or "
                "--executor manual"
            )
        if timeout_s is not None:
            raise fail("--executor-timeout needs --executor")
        return
    if not real:
        raise fail(
            f"--executor is for real tasks (roll-gc-real); {', '.join(t.name for t in tasks)} "
            "are simulated"
        )
    for task in real:
        if not hasattr(task, "attach"):
            raise fail(f"task {task.name!r} cannot take an executor")
        task.attach(spec, timeout_s=timeout_s)


def _policy_text(space: object, theta: object) -> str:
    return ", ".join(
        f"{float(v):.4f} {u}"
        for v, u in zip(theta, space.units, strict=True)  # type: ignore
    )


@app.command("improve")
def improve_command(
    task: Annotated[str, typer.Option("--task", "-t", help="Task (e.g. roll-gc-real).")],
    method: Annotated[str, typer.Option("--method", "-m", help="Method (e.g. lin-knn-20).")],
    goal: Annotated[
        str | None, typer.Option(help="Goal, task units: U,V pixels for the roll tasks.")
    ] = None,
    iterations: Annotated[int, typer.Option(help="Iterations K after theta_0.")] = 10,
    out: Annotated[
        Path | None,
        typer.Option(help="Run folder (default: a new ./runs/<timestamp>); reuse it to resume."),
    ] = None,
    executor: Annotated[
        str | None,
        typer.Option(help='Real tasks: "COMMAND" that executes a rollout, or manual.'),
    ] = None,
    executor_timeout: Annotated[
        float | None,
        typer.Option(help="Seconds an executor command may take per rollout (default 120)."),
    ] = None,
    model: Annotated[
        str | None,
        typer.Option(help="LLM spec: embedded (default), openai:MODEL or openai:MODEL@URL."),
    ] = None,
    dataset: Annotated[
        Path | None, typer.Option(help="Dataset file (default: the task's shipped one).")
    ] = None,
    seed: Annotated[
        int, typer.Option(help="Instance seed (the goal's, if --goal is not given).")
    ] = 0,
) -> None:
    """One live episode on a real (or simulated) system, printed as it happens; resumable."""
    import numpy as np

    import icpi.tasks
    from icpi.experiments import new_run_folder, run_benchmark
    from icpi.experiments.improve import LiveEpisode, improve_plan, parse_goal
    from icpi.experiments.plans import models_in_use
    from icpi.llm.base import LLMError
    from icpi.methods.base import MethodError
    from icpi.report.tables import write_report
    from icpi.tasks.base import TaskError
    from icpi.tasks.real.executor import ExecutorError, OperatorStopped

    with user_errors():
        _check_count("--iterations", iterations, 1)
        _check_count("--seed", seed, 0)
        attach_executors([icpi.tasks.make(task)], executor, executor_timeout)  # checks only
        plan = improve_plan(
            task,
            method,
            goal=None if goal is None else parse_goal(goal),
            model=model if model is not None else "embedded",
            dataset_file=dataset,
            executor=executor,
            executor_timeout=executor_timeout,
        )
        for lazy in models_in_use([plan]):
            with console.status(f"loading model {lazy.spec} ..."):
                lazy.load()
        folder = out if out is not None else new_run_folder()
        the_task = plan.task
        instance = the_task.sample(seed)
        say(
            f"improve: task {task}, goal {np.round(instance.goal, 3).tolist()} "
            f"{the_task.cost_unit}, method {method}, K={iterations}, folder {folder}"
        )
        rerun = f"rerun the same command (--out {folder}) to resume"
        try:
            with LiveEpisode(the_task) as live:
                run_benchmark(
                    [plan], instances=[seed], iterations=iterations, out=folder, progress=live
                )
        except OperatorStopped as exc:
            say(f"stopped: {exc}; everything recorded is in {folder / 'results.jsonl'}; {rerun}")
            raise typer.Exit(0) from None
        except KeyboardInterrupt:
            say(
                f"interrupted; everything recorded is in {folder / 'results.jsonl'}; {rerun}",
                err=True,
            )
            raise typer.Exit(130) from None
        except (ExecutorError, LLMError, MethodError, TaskError) as exc:
            raise fail(
                f"{exc}; the episode stopped; everything recorded is in "
                f"{folder / 'results.jsonl'}; once fixed, {rerun}"
            ) from None
        say(f"results: {folder / 'results.jsonl'}")
        print_report(*write_report(folder))


def build_hindsight_dataset(
    task: object,
    out: Path | None,
    guides: int | None,
    alternatives: int | None,
    first_seed: int | None,
    journal: Path | None,
    goal_region: tuple | None = None,
) -> None:
    """`icpi dataset build --builder hindsight`: simulated guides and alternatives."""
    from icpi.data import shipped_path
    from icpi.data.hindsight import HindsightSettings, build_hindsight

    kwargs: dict = {}
    if guides is not None:
        kwargs["guides"] = guides
    if alternatives is not None:
        kwargs["alternatives"] = alternatives
    if first_seed is not None:
        kwargs["first_seed"] = first_seed
    settings = HindsightSettings(goal_region=goal_region, **kwargs)
    path = out if out is not None else shipped_path(task.name)  # type: ignore[attr-defined]
    started = time.perf_counter()
    with _progress_bar(f"{task.name}: guides") as report:  # type: ignore[attr-defined]
        built = build_hindsight(task, settings, journal=journal, progress=report)  # type: ignore
    saved = built.save(path)
    say(
        f"{len(built)} examples from {settings.guides} guides (hindsight) in "
        f"{time.perf_counter() - started:.1f} s -> {saved}"
    )


def _goal_region(task: object) -> tuple:
    """The box a task draws its goals from (``task.goal_region``); refused if it has none."""
    region = getattr(task, "goal_region", None)
    if region is None:
        raise fail(
            f"task {task.name!r} does not declare a goal region; --in-goal-region needs one"  # type: ignore[attr-defined]
        )
    return region


@contextmanager
def _progress_bar(label: str) -> Iterator:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    with Progress(
        "{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
    ) as progress:
        bar = progress.add_task(label, total=None)

        def report(done: int, total: int) -> None:
            progress.update(bar, completed=done, total=total)

        yield report


@dataset_app.command("collect")
def dataset_collect_command(
    task: Annotated[str, typer.Option("--task", "-t", help="A real task (roll-gc-real).")],
    executor: Annotated[
        str, typer.Option(help='"COMMAND" that executes a rollout on the robot, or manual.')
    ],
    out: Annotated[Path, typer.Option(help="The dataset file (.npz) to write at the end.")],
    guides: Annotated[int, typer.Option(help="Guiding executions G.")] = 30,
    alternatives: Annotated[int, typer.Option(help="Alternatives A near each guide.")] = 10,
    journal: Annotated[
        Path | None,
        typer.Option(help="Journal of every execution (default: OUT.journal.jsonl); resumable."),
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed of the guides' and alternatives' draws.")] = 0,
    executor_timeout: Annotated[
        float | None,
        typer.Option(help="Seconds an executor command may take per rollout (default 120)."),
    ] = None,
    in_goal_region: Annotated[
        bool,
        typer.Option("--in-goal-region", help="Keep only guides that end in the task's goals."),
    ] = False,
) -> None:
    """Gather a hindsight dataset on the hardware, journaled as it happens; resumable."""
    import icpi.tasks
    from icpi.data.hindsight import HindsightSettings, build_hindsight
    from icpi.tasks.real.executor import ExecutorError, OperatorStopped

    with user_errors():
        _check_count("--guides", guides, 1)
        _check_count("--alternatives", alternatives, 1)
        _check_count("--seed", seed, 0)
        the_task = icpi.tasks.make(task)
        if getattr(the_task, "deterministic", True):
            raise fail(
                f"task {task!r} is simulated: build its dataset with `icpi dataset build "
                f"--task {task}`; `collect` is for real tasks (roll-gc-real)"
            )
        attach_executors([the_task], executor, executor_timeout)
        settings = HindsightSettings(
            guides=guides,
            alternatives=alternatives,
            seed=seed,
            goal_region=_goal_region(the_task) if in_goal_region else None,
        )
        journal = journal if journal is not None else out.with_name(out.name + ".journal.jsonl")
        unit = getattr(the_task, "cost_unit", "")

        def show(kind: str, guide: int, k: int | None, rollout: object) -> None:
            which = f"guide {guide}" + ("" if k is None else f", alternative {k}")
            if kind.endswith("-outside"):
                which += " (outside the goal region: drawn again)"
            final = ", ".join(f"{v:.2f}" for v in rollout.states[-1])  # type: ignore[attr-defined]
            text = f"{which}: theta ({_policy_text(the_task.space, rollout.theta)}) -> ({final})"
            if k is not None:
                err = ", ".join(f"{v:.2f}" for v in rollout.error)  # type: ignore[attr-defined]
                text += f", error ({err}) {unit}"
            say(text)

        say(
            f"collect: task {task}, {guides} guides x {alternatives} alternatives = "
            f"{guides * (alternatives + 1)} executions; journal {journal}"
        )
        rerun = "rerun the same command to resume"
        try:
            built = build_hindsight(the_task, settings, journal=journal, on_rollout=show)
        except OperatorStopped as exc:
            say(f"stopped: {exc}; every execution so far is in {journal}; {rerun}")
            raise typer.Exit(0) from None
        except KeyboardInterrupt:
            say(f"interrupted; every execution so far is in {journal}; {rerun}", err=True)
            raise typer.Exit(130) from None
        except ExecutorError as exc:
            raise fail(
                f"{exc}; collection stopped; every execution so far is in {journal}; once "
                f"fixed, {rerun}"
            ) from None
        saved = built.save(out)
        say(
            f"{len(built)} examples ({built.meta['stats']['executions']} executed now, "
            f"{built.meta['stats']['reused_from_journal']} from the journal) -> {saved}"
        )


def _flat_items(mapping: dict, prefix: str = "") -> list[tuple[str, object]]:
    """("settings.search.tol", 0.005)-style rows of a nested dict, keys sorted."""
    rows: list[tuple[str, object]] = []
    for key, value in sorted(mapping.items()):
        if isinstance(value, dict) and value:
            rows += _flat_items(value, f"{prefix}{key}.")
        else:
            rows.append((f"{prefix}{key}", value))
    return rows


# ------------------------------------------------------------------------------------ cache

CacheDirOption = Annotated[
    Path | None,
    typer.Option(help="Cache directory (default: $ICPI_CACHE_DIR or the user cache directory)."),
]


@cache_app.command("info")
def cache_info_command(cache: CacheDirOption = None) -> None:
    """Where the response cache is, how big, and how many replies of which model it holds."""
    from icpi.llm.cache import cache_info

    with user_errors():
        info = cache_info(cache)
    if not info.exists:
        say(f"no response cache at {info.path} (it is made on the first cached reply)")
        return
    table = Table(title=f"response cache {info.path}", show_header=False)
    table.add_row("replies", str(info.entries))
    table.add_row("size", f"{info.size_bytes / 1e6:.2f} MB")
    table.add_row("stored", f"{info.oldest} .. {info.newest}" if info.entries else "-")
    for name, count in info.by_model.items():
        table.add_row(f"model {name}", str(count))
    console.print(table)


@cache_app.command("clear")
def cache_clear_command(
    cache: CacheDirOption = None,
    model: Annotated[
        str | None, typer.Option(help="Delete only this model's replies (name as `info` shows).")
    ] = None,
) -> None:
    """Delete the cached replies (all, or one model's); the next run asks the model again."""
    from icpi.llm.cache import CACHE_FILE, clear_cache, default_cache_dir

    with user_errors():
        removed = clear_cache(cache, model=model)
    where = (cache if cache is not None else default_cache_dir()) / CACHE_FILE
    which = f" of model {model}" if model else ""
    say(f"deleted {removed} cached repl{'y' if removed == 1 else 'ies'}{which} from {where}")


#: options whose value may be left out on the command line, and what they then mean
OPTIONAL_VALUES = {"--ray": "local"}


def with_optional_values(args: list[str]) -> list[str]:
    """`args` with the value of each option of `OPTIONAL_VALUES` that lacks one filled in
    (``--ray`` alone, or followed by another option, is ``--ray local``)."""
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
