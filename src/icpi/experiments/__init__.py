"""Benchmarks of policy-improvement methods: plans, episodes, the run loop and where its
episodes run, progress, the result store, presets, the dry-run estimate and live episodes.

>>> from icpi.experiments import build_plans, run_benchmark
>>> plans = build_plans(["slide"], ["knn-5"])
>>> results = run_benchmark(plans, instances=range(3), iterations=10, out="runs/demo")

One module per job: :mod:`~icpi.experiments.plans` (what to run, built through the
registries), :mod:`~icpi.experiments.config` (the run's config and resume check),
:mod:`~icpi.experiments.episodes` (one episode's replay and iterations),
:mod:`~icpi.experiments.run` (the run loop), :mod:`~icpi.experiments.pools` (where episodes
run: serially, in threads, worker processes or Ray tasks), :mod:`~icpi.experiments.progress`
(the terminal display), :mod:`~icpi.experiments.store` (the run folder's files),
:mod:`~icpi.experiments.presets` (named settings), :mod:`~icpi.experiments.settings` (a
benchmark's settings from the command line's values: presets, defaults, resume),
:mod:`~icpi.experiments.stops` (how a run that stops part-way is reported),
:mod:`~icpi.experiments.estimate` and :mod:`~icpi.experiments.dry_run` (what a run will
cost), :mod:`~icpi.experiments.improve` (one live episode) and
:mod:`~icpi.experiments.datasets` (building or collecting a task's dataset) and
:mod:`~icpi.experiments.frames` (a run's records as pandas DataFrames: `load`,
`load_attempts`). Reading a run
back (tables, plots, figures) is :mod:`icpi.report`.
"""

from icpi.experiments.config import make_config
from icpi.experiments.datasets import (
    BuiltDataset,
    build_task_dataset,
    collect_dataset,
    collection_printer,
    goal_region,
    prepare_collection,
)
from icpi.experiments.dry_run import DryRun, estimate_run
from icpi.experiments.episodes import ResumeError, RunningEpisode
from icpi.experiments.executions import UnfinishedCallError, UnfinishedPolicy, unfinished_policy
from icpi.experiments.frames import PandasMissing, load, load_attempts
from icpi.experiments.improve import FixedGoalTask, LiveEpisode, improve_plan, parse_goal
from icpi.experiments.locks import LockedError
from icpi.experiments.plans import (
    PlanRequest,
    RunnerError,
    TaskPlan,
    build_plans,
    check_request,
    models_in_use,
    uses_llm,
)
from icpi.experiments.pools import (
    EpisodeJob,
    Pool,
    ProcessPool,
    RayPool,
    SerialPool,
    ThreadPool,
    WorkerLostWarning,
    pool_for,
)
from icpi.experiments.prices import Price, PriceError, gather_prices
from icpi.experiments.progress import BenchmarkProgress, progress_bar
from icpi.experiments.repair import Repaired, repair_run
from icpi.experiments.run import NumericsWarning, run_benchmark
from icpi.experiments.settings import (
    BenchmarkSettings,
    attach_executors,
    check_count,
    model_options,
    parse_theta,
    resolve_benchmark,
)
from icpi.experiments.stops import (
    StopNotice,
    Stopped,
    benchmark_stops,
    build_stops,
    collection_stops,
    episode_stops,
)
from icpi.experiments.store import (
    StoreError,
    count_records,
    new_run_folder,
    read_config,
    read_results,
)

__all__ = [
    "BenchmarkProgress",
    "BenchmarkSettings",
    "BuiltDataset",
    "DryRun",
    "EpisodeJob",
    "FixedGoalTask",
    "LiveEpisode",
    "PandasMissing",
    "LockedError",
    "PlanRequest",
    "Pool",
    "Price",
    "PriceError",
    "ProcessPool",
    "RayPool",
    "NumericsWarning",
    "Repaired",
    "ResumeError",
    "RunnerError",
    "RunningEpisode",
    "SerialPool",
    "StopNotice",
    "Stopped",
    "StoreError",
    "TaskPlan",
    "ThreadPool",
    "UnfinishedCallError",
    "UnfinishedPolicy",
    "WorkerLostWarning",
    "attach_executors",
    "benchmark_stops",
    "build_plans",
    "build_stops",
    "build_task_dataset",
    "check_count",
    "check_request",
    "collect_dataset",
    "collection_printer",
    "collection_stops",
    "count_records",
    "episode_stops",
    "estimate_run",
    "gather_prices",
    "goal_region",
    "improve_plan",
    "load",
    "load_attempts",
    "make_config",
    "model_options",
    "models_in_use",
    "new_run_folder",
    "parse_goal",
    "parse_theta",
    "pool_for",
    "prepare_collection",
    "progress_bar",
    "read_config",
    "read_results",
    "repair_run",
    "resolve_benchmark",
    "run_benchmark",
    "unfinished_policy",
    "uses_llm",
]
