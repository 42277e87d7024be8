"""Commands that run episodes: ``icpi benchmark`` (held-out instances, resumable, ``--dry-run``
for its cost), ``icpi improve`` (one live episode on a real or simulated system) and
``icpi repair`` (a folder two runs wrote at once)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

from icpi.cli.console import (
    console,
    load_models,
    renamed,
    reported_stops,
    say,
    split_values,
    unfinished_choice,
    user_errors,
)
from icpi.cli.options import (
    Arg,
    Cache,
    Concurrency,
    Constrain,
    Dataset,
    Datasets,
    DryRun,
    ExecutorCommand,
    ExecutorTimeout,
    Goal,
    Html,
    ImproveExecutor,
    Instances,
    Iterations,
    MethodOptions,
    Methods,
    Mlflow,
    Model,
    Models,
    NoCache,
    OldMethods,
    OldSeed,
    OmitParams,
    Opt,
    Preset,
    Prices,
    PricesFile,
    QueryLatency,
    Ray,
    ReexecuteUnfinished,
    RequestRetries,
    RequestTimeout,
    RunFolder,
    SkipUnfinished,
    StartPolicies,
    System,
    Tasks,
    Workers,
)
from icpi.cli.reports import extras, print_results

if TYPE_CHECKING:
    from icpi.experiments import (
        BenchmarkSettings,
        PlanRequest,
        Pool,
        TaskPlan,
        UnfinishedPolicy,
    )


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

    methods = renamed("--methods", "--method", old_methods, method)
    with user_errors():
        settings = ex.resolve_benchmark(
            tasks=split_values(task), methods=split_values(methods), instances=instances,
            first_instance=first_instance, iterations=iterations, models=model or (),
            options=option or (), out=out, preset=preset, datasets=dataset or (),
            constrain=constrain, cache=cache, no_cache=no_cache, request_timeout=request_timeout,
            request_retries=request_retries, system=system, omit_params=omit_param or (),
            theta_0=theta0 or (), notify=say,
        )  # fmt: skip
        costs = ex.gather_prices(price or (), prices)
        check_latency(query_latency)
        pool = ex.pool_for(workers=workers, concurrency=concurrency, ray=ray)
        request, plans = checked_plans(settings, pool, executor_command, executor_timeout)
        if dry_run:
            print_estimate(plans, settings, out, costs, query_latency, concurrency)
            return
        again = ["--cache", str(cache)] if cache is not None else ["--no-cache"] if no_cache else []
        unfinished = unfinished_choice(reexecute_unfinished, skip_unfinished)
        folder = run_plans(request, plans, settings, pool, out, again, unfinished)
        print_results(folder, costs)
        extras(folder, None, html=html, videos=False, mlflow=mlflow)


def check_latency(query_latency: float | None) -> None:
    """Refuse a ``--query-latency`` that is not a positive number of seconds."""
    from icpi.errors import InputError

    if query_latency is not None and not query_latency > 0:
        raise InputError(f"--query-latency must be a positive number of seconds, got "
                         f"{query_latency}")  # fmt: skip


def checked_plans(
    settings: BenchmarkSettings, pool: Pool, executor_command: str | None,
    executor_timeout: float | None,
) -> tuple[PlanRequest, list[TaskPlan]]:  # fmt: skip
    """The request and plans of a resolved benchmark, a real system's executor attached,
    refused before anything runs if the plans cannot run as asked (the dry run's refusals
    too)."""
    from icpi import experiments as ex

    request = settings.plan_request()
    plans = request()
    # a real system's executor lives in this process: its episodes run here, one at a time
    ex.attach_executors([plan.task for plan in plans], executor_command, executor_timeout, pool)
    ex.check_request(plans, settings.seeds, settings.iterations)
    return request, plans


def run_plans(
    request: PlanRequest, plans: list[TaskPlan], settings: BenchmarkSettings, pool: Pool,
    out: Path | None, again: list[str], unfinished: UnfinishedPolicy,
) -> Path:  # fmt: skip
    """Run a resolved benchmark under its progress bar and stop handling (`again`: the options
    its resume hint repeats); the run folder."""
    from icpi import experiments as ex

    if isinstance(pool, ex.SerialPool | ex.ThreadPool):
        load_models(plans)  # the models answer in this process
    folder = out if out is not None else ex.new_run_folder()
    say(settings.describe(plans[0].method_names, pool, folder))
    for plan in plans:
        if plan.dataset_file is not None:
            say(f"dataset of {plan.task.name}: {plan.dataset_file}", style="dim")
    started = time.perf_counter()
    stops = ex.benchmark_stops(folder, again)
    recorded = ex.count_records(folder)
    with reported_stops(stops, started), ex.BenchmarkProgress(console) as progress:
        ex.run_benchmark(request, instances=settings.seeds, out=folder, pool=pool,
                         iterations=settings.iterations, progress=progress,
                         unfinished=unfinished, notify=say)  # fmt: skip
    say(f"done in {time.perf_counter() - started:.0f} s" + this_session(folder, recorded))
    return folder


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


def repair_command(results: Annotated[Path, Arg(help="A run folder.")]) -> None:
    """Make a run folder that two runs wrote at once resumable: keep the first record of each
    iteration, move the others aside into a file it names (nothing is deleted)."""
    from icpi.experiments import repair_run

    with user_errors():
        say(repair_run(results).summary)
