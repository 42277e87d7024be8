"""Benchmarks of policy-improvement methods: plans, episodes, the run loop, the result store,
reports, plots and presets.

>>> from icpi.experiments import build_plans, run_benchmark, write_report
>>> plans = build_plans(["slide"], ["knn-5"])
>>> results = run_benchmark(plans, instances=range(3), iterations=10, out="runs/demo")
>>> summary, files, notes = write_report(results)

One module per job: :mod:`~icpi.experiments.plans` (what to run, built through the
registries), :mod:`~icpi.experiments.config` (the run's config and resume check),
:mod:`~icpi.experiments.episodes` (one episode's replay and iterations),
:mod:`~icpi.experiments.run` (the run loop), :mod:`~icpi.experiments.progress` (the terminal
display), :mod:`~icpi.experiments.models` (lazily built language models),
:mod:`~icpi.experiments.store` (the run folder's files), and the report side
(:mod:`~icpi.experiments.report`, :mod:`~icpi.experiments.plot`,
:mod:`~icpi.experiments.presets`).
"""

from icpi.experiments.config import make_config
from icpi.experiments.episodes import ResumeError, RunningEpisode
from icpi.experiments.executors import (
    EpisodeJob,
    Executor,
    ProcessExecutor,
    RayExecutor,
    SerialExecutor,
    ThreadExecutor,
    WorkerLostWarning,
    executor_for,
)
from icpi.experiments.models import LazyModel
from icpi.experiments.plans import (
    PlanRequest,
    RunnerError,
    TaskPlan,
    build_plans,
    check_request,
    models_in_use,
    uses_llm,
)
from icpi.experiments.progress import BenchmarkProgress
from icpi.experiments.report import write_report
from icpi.experiments.run import NumericsWarning, run_benchmark
from icpi.experiments.store import StoreError, new_run_folder, read_config, read_results
from icpi.experiments.summary import Summary, load_run, summarise

__all__ = [
    "BenchmarkProgress",
    "EpisodeJob",
    "Executor",
    "PlanRequest",
    "ProcessExecutor",
    "RayExecutor",
    "SerialExecutor",
    "ThreadExecutor",
    "WorkerLostWarning",
    "LazyModel",
    "NumericsWarning",
    "ResumeError",
    "RunnerError",
    "RunningEpisode",
    "StoreError",
    "Summary",
    "TaskPlan",
    "build_plans",
    "executor_for",
    "check_request",
    "load_run",
    "make_config",
    "models_in_use",
    "new_run_folder",
    "read_config",
    "read_results",
    "run_benchmark",
    "summarise",
    "uses_llm",
    "write_report",
]
