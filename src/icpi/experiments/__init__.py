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
:mod:`~icpi.experiments.presets` (named settings), :mod:`~icpi.experiments.estimate` (what a
run will cost) and :mod:`~icpi.experiments.improve` (one live episode). Reading a run back
(tables, plots, figures) is :mod:`icpi.report`.
"""

from icpi.experiments.config import make_config
from icpi.experiments.episodes import ResumeError, RunningEpisode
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
from icpi.experiments.progress import BenchmarkProgress
from icpi.experiments.run import run_benchmark
from icpi.experiments.store import StoreError, new_run_folder, read_config, read_results

__all__ = [
    "BenchmarkProgress",
    "EpisodeJob",
    "Pool",
    "PlanRequest",
    "ProcessPool",
    "RayPool",
    "SerialPool",
    "ThreadPool",
    "WorkerLostWarning",
    "ResumeError",
    "RunnerError",
    "RunningEpisode",
    "StoreError",
    "TaskPlan",
    "build_plans",
    "pool_for",
    "check_request",
    "make_config",
    "models_in_use",
    "new_run_folder",
    "read_config",
    "read_results",
    "run_benchmark",
    "uses_llm",
]
